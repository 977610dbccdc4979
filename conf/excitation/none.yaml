# No probing signal: the paper adds none (the leader's motion excites the critics).
_target_: drcc_torch.models.excitation.NoExcitation
