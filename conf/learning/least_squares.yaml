# Least squares with a gain matrix Gamma_i per follower (docs/learning.md): theta' = -eta Gamma Phi e / rho,
# rho = 1 + nu Phi' Gamma Phi, Gamma' = beta Gamma - eta Gamma Phi Phi' Gamma / rho^2 (beta off while trace Gamma > gain_bound);
# Gamma is integrated as a factor L L', symmetric positive definite at any horizon.
_target_: drcc_torch.models.learning.LeastSquares
eta: 1.0
nu: 0.005
beta: 1.0             # forgetting: VL2010 with the probe exact to 1e-4 in 60 s (0.005 off with beta = 0.1)
gain_init: 1.0
gain_bound: 10.0
include_gamma: true
regressor: auto
projection: null      # eps: keep a quadratic critic P(theta_i) >= eps I after every step
weight_bound: null    # keep |theta_i| <= weight_bound after every step
sigma: null          # sigma-modification: theta' -= sigma theta (docs/learning.md, "Robust to disturbances")
e_sigma: null        # e-modification: theta' -= e_sigma |e_i| theta
dead_zone: null      # no adaptation while every residual the law fits is below this
