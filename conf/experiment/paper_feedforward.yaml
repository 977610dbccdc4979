# @package _global_
# The paper's arms, graph, uncertainty and cost in the feedforward formulation (docs/learning.md): each
# follower applies u_i = G(x0)^+ (dx0 - F(x0)) + mu_i with the leader's state known to it, and its critic
# learns the feedback mu_i from weights 1 by Bellman-error extrapolation. The safeguards are on: without
# them every critic grows without limit and turns indefinite (docs/learning.md, "The paper's arms").
defaults:
  - paper
  - override /learning: extrapolation

cost:
  feedforward: known
learning:
  projection: 0.01
  weight_bound: 20.0
init:
  weights: 1.0
