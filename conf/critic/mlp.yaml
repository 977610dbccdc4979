# One MLP phi_i per follower, V(E) = phi(E) - phi(0); not linear in its parameters, so
# learning.regressor=auto uses autograd.
# n = 2 with these defaults: p = 2*16+16 + 16*16+16 + 16 = 336 weights per follower.
_target_: drcc_torch.models.critics.MLPCritic
state_dim: ???        # n, filled in from the system
structure: mlp        # mlp: one output, V = phi(E) - phi(0) | mlp_pd: critic=mlp_pd's form
hidden: [16, 16]      # hidden-layer widths of phi ([]: phi linear)
activation: tanh      # the hidden layers' activation: tanh | sigmoid | softplus | silu
init_scale: 1.0       # times the Glorot-uniform bound; biases start at zero
seed: ${seed}         # follower i's initial network is drawn from (seed, i)
