# One MLP phi_i per follower, V(E) = ||phi(E) - phi(0)||^2 + eps ||E||^2 (positive definite);
# learning.regressor=auto uses autograd.
# n = 2 with these defaults: p = 2*16+16 + 16*16+16 + 8*16 = 448 weights per follower.
_target_: drcc_torch.models.critics.MLPCritic
state_dim: ???        # n, filled in from the system
structure: mlp_pd     # mlp_pd: V = ||phi(E) - phi(0)||^2 + eps ||E||^2 | mlp: critic=mlp's form
hidden: [16, 16]      # hidden-layer widths of phi ([]: phi linear)
output_dim: 8         # the width of phi's output, whose squared norm V sums
eps: 0.25             # floor eps||E||^2 under V and the policy's fallback where tanh saturates (docs/defaults.md)
activation: tanh      # the hidden layers' activation: tanh | sigmoid | softplus | silu
init_scale: 1.0       # times the Glorot-uniform bound; biases start at zero
seed: ${seed}         # follower i's initial network is drawn from (seed, i)
