_target_: drcc_torch.models.excitation.NoExcitation
