# Bellman-error extrapolation (docs/learning.md): least squares on the trajectory's residual plus the residuals
# at M fixed points of the joint follower state (a Sobol set in [-radius, radius]^(N n) around the leader or
# the current state), evaluated under the current policies: no probing signal needed.
_target_: drcc_torch.models.learning.Extrapolation
points: 25            # M, the number of fixed points: the first M of an unscrambled Sobol sequence
radius: 1.0           # the half-width of the box of the points' offsets from the center
center: leader        # leader: around the leader's state (x_j = x0 + delta_j) | state: around the followers' states
eta_points: 5.0       # the gain on the points' residuals (eta_points / M each); why 5: docs/learning.md, "The laws"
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
