# A discrete alternative to (23) for networks: one torch.optim.Adam-style step on 1/2 e^2 per integrator
# step (the plant is integrated with the critic held over the step).
_target_: drcc_torch.models.learning.Adam
lr: 1.0e-3            # the step size of each Adam step (one per integrator step)
betas: [0.9, 0.999]   # the decay rates of the first and second moment estimates, each in [0, 1)
eps: 1.0e-8           # > 0, added to the root of the second moment in the step's denominator
include_gamma: true   # add Gamma_i to the residual (22): the robust problem; false: (22) as printed (DESIGN §7.4)
regressor: auto       # the residual's gradient in theta: auto (analytic where the critic has it) | analytic | autograd
projection: null      # eps: keep a quadratic critic P(theta_i) >= eps I after every step
weight_bound: null    # keep |theta_i| <= weight_bound after every step
