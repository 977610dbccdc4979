# @package _global_
# hparams_search=optuna: an optimising search instead of a grid (pip install -e ".[optuna]": Hydra's optuna
# sweeper). Optuna asks for n_jobs trials at a time, each a job of the launcher (hydra/launcher=batched runs
# them as one batched run), and minimises what each job returns: optimized_metric, one of the final scalars
# of HPARAMS. The sweep folder gets the jobs' folders (0_learning.alpha=0.4127...) and
# optimization_results.yaml (best_params, best_value).
#   python scripts/train.py -m hparams_search=optuna
#   python scripts/train.py -m hparams_search=optuna hydra/launcher=batched hydra.sweeper.n_trials=40
#   python scripts/train.py -m hparams_search=optuna 'init.weights=choice(1,10,100)'   # one more key searched
defaults:
  - override /hydra/sweeper: optuna

optimized_metric: final/tracking_error_max_after_settle_worst   # the worst tracking error after settling

hydra:
  sweeper:
    direction: minimize
    n_trials: 20
    n_jobs: 4              # trials asked for at a time: one batch of jobs for the launcher
    study_name: drcc
    storage: null          # in memory: optuna 2.x (the sweeper's) cannot open SQL storages under SQLAlchemy 2
    sampler:
      seed: 0
      n_startup_trials: 8  # random trials before TPE models the objective
    params:                # the search space: Hydra's override grammar (interval, choice, range, tag(log, ...))
      learning.alpha: tag(log, interval(0.1, 3))
