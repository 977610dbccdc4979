_target_: drcc_torch.uncertainty.NoUncertainty
