# Regulation to the origin.
_target_: drcc_torch.models.leaders.OriginLeader
state_dim: ???    # n, filled in from the system
