# @package _global_
# The paper's arms, graph, uncertainty and cost in the feedforward formulation (docs/learning.md): each
# follower applies u_i = G(x0)^+ (dx0 - F(x0)) + mu_i with the leader's state known to it, and its critic
# learns the feedback mu_i from weights 1 by Bellman-error extrapolation. The safeguards are on: without
# them every critic grows without limit and turns indefinite (docs/learning.md, "The paper's arms").
defaults:
  - paper
  - override /learning: extrapolation

cost:
  feedforward: known  # u_i = G(x0)^+ (dx0 - F(x0)) + mu_i, the leader's state known to every follower
learning:
  projection: 0.01    # a safeguard: keep P(theta_i) >= 0.01 I after every step
  weight_bound: 20.0  # a safeguard: keep |theta_i| <= 20 after every step
init:
  weights: 1.0        # the critics learn from weights 1, not the paper preset's 100
