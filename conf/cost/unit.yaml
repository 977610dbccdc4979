_target_: drcc_torch.models.cost.Cost.from_spec
Q: 1.0
R_self: 1.0
R_neighbor: 1.0
state_dim: ???
input_dim: ???
