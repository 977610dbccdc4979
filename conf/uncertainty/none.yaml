_target_: drcc_torch.models.uncertainty.NoUncertainty
