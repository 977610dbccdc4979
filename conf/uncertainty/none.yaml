# No uncertainty: Pi = 0 and its bound 0, the nominal plant (5); Gamma_i of (22) vanishes.
_target_: drcc_torch.models.uncertainty.NoUncertainty
