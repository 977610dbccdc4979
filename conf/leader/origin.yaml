# Regulation to the origin.
_target_: drcc_torch.leaders.OriginLeader
state_dim: ???
