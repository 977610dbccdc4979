"""Hydra plugin of drcc_torch: ``hydra/launcher=batched`` (:mod:`drcc_torch.workflow.batched`)."""
