# An input-convex network (Amos et al., ICML 2017) under the convex wrapper:
# V = f(E) - f(0) - grad f(0).E + eps ||E||^2, convex and positive definite by construction.
_target_: drcc_torch.models.critics.ModuleCritic
state_dim: ???     # n, filled in from the system
net:
  _target_: drcc_torch.models.critics.nets.ICNN
  _partial_: true  # a factory: ModuleCritic builds one network per follower (state_dim = n)
  hidden: [16, 16] # hidden-layer widths (at least one layer)
structure: convex  # V as in the description: convex and positive definite for any weights
eps: 0.25          # the eps ||E||^2 floor under V (> 0: positive definite)
seed: ${seed}      # follower i's network is built under torch.manual_seed of (seed, i)
