# Unit weights: Q = I, R_ii = R_ij = 1, the known-solution check's Q = I, R = 1 (experiment=vl2010, DESIGN §8).
_target_: drcc_torch.models.cost.Cost.from_spec
Q: 1.0              # Q of (7), the weight on the consensus error E_i: (n, n), positive definite
R_self: 1.0         # R_ii of (7), the weight on the follower's own input u_i: (m, m), positive definite
R_neighbor: 1.0     # R_ij of (7), the weight on each neighbour's input u_j: (m, m), semidefinite (0: none)
discount: 0.0       # gamma >= 0: the discounted value (its Bellman equation adds -gamma V to the residual)
feedforward: none   # none (the paper) | known: u = G(x0)^+ (dx0 - F(x0)) + learned feedback, cost on the feedback
                    # | observer: the same with x0 estimated by a distributed leader observer (exosystem leaders)
observer_gain: 5.0  # kappa > 0 of the leader observer (feedforward=observer only)
coupling_gain: 1.0  # c > 0: the plant receives c times the learned feedback (1: the paper's);
                    # drcc_torch.sim.baselines.network_threshold gives the linearised network's threshold
                    # (docs/learning.md)
state_dim: ???      # n, filled in from the system (the size of Q)
input_dim: ???      # m, filled in from the system (the size of R_self and R_neighbor)
