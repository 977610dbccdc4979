# Any nn.Module as the critic (docs/custom_critic.md): one independent copy per follower, built by calling
# critic.net (a factory: _partial_: true) under the seed (seed, i); a factory argument state_dim gets n.
# Swap the network with critic.net._target_=my_nets.Net (its own arguments with +critic.net.KEY=VALUE).
# The default network: drcc_torch.models.critics.nets.MLP, hidden [16, 16], 8 outputs, tanh.
_target_: drcc_torch.models.critics.ModuleCritic
state_dim: ???       # n, filled in from the system
net:
  _target_: drcc_torch.models.critics.nets.MLP
  _partial_: true    # a factory: ModuleCritic builds one network per follower (state_dim = n)
structure: pd        # shift: f(E) - f(0) | pd: ||f(E) - f(0)||^2 + eps ||E||^2
                     # | convex: f - f(0) - grad f(0).E + eps ||E||^2
eps: 0.25            # the eps ||E||^2 floor of pd and convex (as critic=mlp_pd's)
seed: ${seed}        # follower i's network is built under torch.manual_seed of (seed, i)
