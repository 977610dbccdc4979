# Law (23). include_gamma: add Gamma_i to the residual (22) (DESIGN §7.4).
# regressor: auto (analytic where the critic has it, else autograd) | analytic | autograd.
_target_: drcc_torch.models.learning.NormalizedGradient
alpha: 1.0            # alpha_c, the learning rate of (23) (the paper's 1)
include_gamma: true   # add Gamma_i to the residual (22): the robust problem; false: (22) as printed (DESIGN §7.4)
regressor: auto       # the residual's gradient in theta: auto (analytic where the critic has it) | analytic | autograd
projection: null      # eps: keep a quadratic critic P(theta_i) >= eps I after every step
weight_bound: null    # keep |theta_i| <= weight_bound after every step
sigma: null          # sigma-modification: theta' -= sigma theta (docs/learning.md, "Robust to disturbances")
e_sigma: null        # e-modification: theta' -= e_sigma |e_i| theta
dead_zone: null      # no adaptation while every residual the law fits is below this
