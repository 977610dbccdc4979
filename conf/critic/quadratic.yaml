# The paper's basis: squares E_k^2 in order, then cross terms E_k E_l (k < l); n = 2: [E1^2, E2^2, E1E2].
_target_: drcc_torch.models.critics.QuadraticCritic
state_dim: ???                 # n, filled in from the system; p = n (n + 1) / 2 weights
init_weights: ${init.weights}  # the initial W of V = W' sigma(E) (18): set it with init.weights
