# An input-convex network (Amos et al., ICML 2017) under the convex wrapper:
# V = f(E) - f(0) - grad f(0).E + eps ||E||^2, convex and positive definite by construction.
_target_: drcc_torch.models.critics.ModuleCritic
state_dim: ???
net:
  _target_: drcc_torch.models.critics.nets.ICNN
  _partial_: true
  hidden: [16, 16]
structure: convex
eps: 0.25
seed: ${seed}
