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
  t_final: 30.0
  dt: 0.005
init:
  weights: 100.0
  state: [[0.5, 0.0], [-0.5, 0.5], [1.0, -0.5]]
