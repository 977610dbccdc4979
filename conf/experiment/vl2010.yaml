# @package _global_
# Known-solution check (DESIGN §8): one VL2010 follower pinned to a leader at the origin;
# the quadratic weights converge to V* = [0.5, 1.0, 0.0].
defaults:
  - override /system: vl2010
  - override /topology: single
  - override /leader: origin
  - override /uncertainty: none
  - override /cost: unit
  - override /excitation: sum_of_sinusoids
  - override /learning: vl2010
sim:
  t_final: 150.0      # 100-200 s of simulated time (DESIGN §8); the probe stops at 80 s
  dt: 0.01            # the integrator's step, in simulated seconds
metrics:
  settle_time: 100.0  # the metrics' window starts after the probe (excitation.t_end = 80 s) has stopped
init:
  weights: 1.0        # initial weights of 1 (DESIGN §8)
  state: [[1.0, 1.0]]  # x(0) = (1, 1), the one follower's
