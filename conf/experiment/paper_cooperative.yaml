# @package _global_
# The paper's arms, graph and uncertainty in a formulation whose critics converge with no safeguard
# (docs/learning.md, "A formulation that converges unguarded"): the feedforward of paper_feedforward, the
# neighbours' control penalty dropped (a critic of E_i alone cannot represent it: with it every critic grows
# without limit), Bellman-error extrapolation at the points only (the trajectory's own residual, far from
# the points, pulls the weights to an indefinite solution), and a coupling gain 2 (at 1 the arms slip a
# revolution from these initial errors; the linearised network is stable at 1, docs/learning.md).
defaults:
  - paper
  - override /learning: extrapolation

cost:
  feedforward: known  # u_i = G(x0)^+ (dx0 - F(x0)) + mu_i, the leader's state known to every follower
  R_neighbor: 0.0     # the neighbours' control penalty dropped: a critic of E_i alone cannot represent it
  coupling_gain: 2.0  # at 1 the arms slip a revolution from these initial errors
learning:
  eta: 0.0            # the residual at the points only
init:
  weights: 1.0        # the critics learn from weights 1, not the paper preset's 100
