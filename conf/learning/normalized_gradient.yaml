# Law (23). include_gamma: add Gamma_i to the residual (22) (DESIGN §7.4).
# regressor: auto (analytic where the critic has it, else autograd) | analytic | autograd.
_target_: drcc_torch.models.learning.NormalizedGradient
alpha: 1.0
include_gamma: true
regressor: auto
