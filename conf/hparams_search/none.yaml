# @package _global_
# hparams_search=none (the default): sweeps list their values (seed=0,1,2), through the package's sweeper
# (conf/hydra/sweeper/batched.yaml). It is selected here, not in config.yaml, so that hparams_search=optuna can
# select another.
defaults:
  - override /hydra/sweeper: batched
