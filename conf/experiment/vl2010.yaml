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
  t_final: 150.0
  dt: 0.01
metrics:
  settle_time: 100.0
init:
  weights: 1.0
  state: [[1.0, 1.0]]
