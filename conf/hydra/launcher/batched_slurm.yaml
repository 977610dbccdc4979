# hydra/launcher=batched_slurm: one SLURM job per batched group instead of one per scenario (the settings of
# hydra/launcher=slurm: edit or override hydra.launcher.groups_on.partition, timeout_min, ...).
defaults:
  - batched
  - slurm@groups_on
