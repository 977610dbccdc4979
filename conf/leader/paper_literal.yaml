# (31) as printed: x0_2 = 2 cos 2t - 0.5 sin 0.5t, which is not the derivative of x0_1 (DESIGN §7.2).
_target_: drcc_torch.models.leaders.PaperLeader
variant: literal   # literal: the printed x0_2 | consistent: the derivative of x0_1 (leader=paper)
