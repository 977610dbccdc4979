# @package _global_
# The paper's simulation (Sec. IV): three arms, Fig. 1 topology, leader (31), matched uncertainty on.
# Initial states, weights, horizon and step size are not in the paper: see docs/defaults.md.
defaults:
  - override /system: single_link_arm
  - override /topology: paper
  - override /leader: paper
  - override /uncertainty: paper
  - override /cost: paper
  - override /excitation: none

sim:
  t_final: 30.0       # not in the paper: its claims are about t >= 10 s; 30 s shows 20 s of steady tracking
  dt: 0.005           # not in the paper: well inside RK4's stable step with weights 100 (docs/defaults.md)
init:
  weights: 100.0      # not in the paper: V = 100 (E1^2 + E2^2 + E1E2), the choice that matters (docs/defaults.md)
  state: [[0.5, 0.0], [-0.5, 0.5], [1.0, -0.5]]   # not in the paper: away from the leader's x0(0) = (-1, 2)
