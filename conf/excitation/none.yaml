_target_: drcc_torch.excitation.NoExcitation
