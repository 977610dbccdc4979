_target_: drcc_torch.models.cost.Cost.from_spec
Q: 1.0
R_self: 1.0
R_neighbor: 1.0
discount: 0.0       # gamma >= 0: the discounted value (its Bellman equation adds -gamma V to the residual)
feedforward: none   # none (the paper) | known: u = G(x0)^+ (dx0 - F(x0)) + learned feedback, cost on the feedback
                    # | observer: the same with x0 estimated by a distributed leader observer (exosystem leaders)
observer_gain: 5.0  # kappa > 0 of the leader observer (feedforward=observer only)
coupling_gain: 1.0  # c > 0: the plant receives c times the learned feedback; drcc_torch.sim.baselines.network_threshold gives the linearised network's threshold (docs/learning.md)
state_dim: ???
input_dim: ???
