# (31) with a consistent second component (the exact derivative of the first), DESIGN §7.2.
_target_: drcc_torch.models.leaders.PaperLeader
variant: consistent
