# Least squares with a gain matrix Gamma_i per follower (docs/learning.md): theta' = -eta Gamma Phi e / rho,
# rho = 1 + nu Phi' Gamma Phi, Gamma' = beta Gamma - eta Gamma Phi Phi' Gamma / rho^2 (beta off while
# trace Gamma > gain_bound);
# Gamma is integrated as a factor L L', symmetric positive definite at any horizon.
_target_: drcc_torch.models.learning.LeastSquares
eta: 1.0              # eta, the gain on the trajectory's own residual
nu: 0.005             # nu, the normalisation rho = 1 + nu Phi' Gamma Phi
beta: 1.0             # forgetting: keeps the gain from decaying, so that learning does not slow (docs/learning.md)
gain_init: 1.0        # Gamma0: the gain starts at Gamma0 I
gain_bound: 10.0      # forgetting is off while trace Gamma exceeds this, so every eigenvalue stays below it
include_gamma: true   # add Gamma_i to the residual (22): the robust problem; false: (22) as printed (DESIGN §7.4)
regressor: auto       # the residual's gradient in theta: auto (analytic where the critic has it) | analytic | autograd
projection: null      # eps: keep a quadratic critic P(theta_i) >= eps I after every step
weight_bound: null    # keep |theta_i| <= weight_bound after every step
sigma: null          # sigma-modification: theta' -= sigma theta (docs/learning.md, "Robust to disturbances")
e_sigma: null        # e-modification: theta' -= e_sigma |e_i| theta
dead_zone: null      # no adaptation while every residual the law fits is below this
