# (31) with a consistent second component (the exact derivative of the first), DESIGN §7.2.
_target_: drcc_torch.models.leaders.PaperLeader
variant: consistent   # consistent: x0_2 = 2 cos 2t + 0.5 sin 0.5t, the derivative of x0_1 | literal: as printed
