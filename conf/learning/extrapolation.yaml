# Bellman-error extrapolation (docs/learning.md): least squares on the trajectory's residual plus the residuals
# at M fixed points of the joint follower state (a Sobol set in [-radius, radius]^(N n) around the leader or
# the current state), evaluated under the current policies: no probing signal needed.
_target_: drcc_torch.models.learning.Extrapolation
points: 25
radius: 1.0
center: leader        # leader | state
eta_points: 5.0        # docs/learning.md: within 1 % of the Riccati solution in < 8 s (n = 3, 4), 0.01 of VL2010's in 4 s
eta: 1.0
nu: 0.005
beta: 1.0             # forgetting: keeps the gain from decaying (beta = 0.1: 55 s to 1 % on the same problems)
gain_init: 1.0
gain_bound: 10.0
include_gamma: true
regressor: auto
projection: null      # eps: keep a quadratic critic P(theta_i) >= eps I after every step
weight_bound: null    # keep |theta_i| <= weight_bound after every step
sigma: null          # sigma-modification: theta' -= sigma theta (docs/learning.md, "Robust to disturbances")
e_sigma: null        # e-modification: theta' -= e_sigma |e_i| theta
dead_zone: null      # no adaptation while every residual the law fits is below this
