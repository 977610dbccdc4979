# A discrete alternative to (23) for networks: one torch.optim.Adam-style step on 1/2 e^2 per integrator
# step (the plant is integrated with the critic held over the step).
_target_: drcc_torch.models.learning.Adam
lr: 1.0e-3
betas: [0.9, 0.999]
eps: 1.0e-8
include_gamma: true
regressor: auto
projection: null      # eps: keep a quadratic critic P(theta_i) >= eps I after every step
weight_bound: null    # keep |theta_i| <= weight_bound after every step
