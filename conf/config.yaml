# drcc_torch: the paper's experiment by default (experiment=paper). See README "Configuration".
defaults:
  - system: single_link_arm
  - topology: paper
  - leader: paper
  - uncertainty: paper
  - critic: quadratic
  - cost: paper
  - learning: normalized_gradient
  - excitation: none
  - integrator: rk4
  - logger: tensorboard
  - _self_
  - experiment: paper
  - hparams_search: none        # none: the package's sweeper, hydra/sweeper=batched; optuna: an optimising search
  - override hydra/help: drcc   # --help: description, groups, examples (conf/hydra/help/drcc.yaml)

seed: 0
device: cpu
torch_threads: 1        # one thread: the tensors of one run are small; parallel jobs do not oversubscribe
progress: true
figures: auto          # the run's figures: auto = for at most 64 followers (drawing thousands takes minutes), true, false
resume: null
overwrite: false        # true: write into a folder that already holds a run (it is refused otherwise)
trust: []               # modules whose classes a run folder's config may name (resume=, evaluate, load_run)
# what the run returns to Hydra, for an optimising sweeper (conf/hparams_search/optuna.yaml): one of the final
# scalars of HPARAMS (drcc_torch/workflow/settings.py OPTIMIZABLE); this one is the worst follower's largest
# tracking error after metrics.settle_time, over every batch element (nan where the run ends before it); null: nothing
optimized_metric: final/tracking_error_max_after_settle_worst

checkpoint:
  every: 10.0           # simulated seconds between checkpoints written during the run (null: only at the end)

batch:
  size: 1

sim:
  t_final: 20.0
  dt: 0.005
  log_every: 10
  divergence_bound: 1.0e6
  compile: auto         # auto: compiled where predicted to pay (drcc_torch/sim/engine/autocompile.py), true, or false (eager)
  dtype: float64        # or float32
  sparse: auto          # neighbour sums by edge lists (true) or dense matmul (false); auto: sparse from 64 followers
  slice_bytes: auto     # a compiled CPU batch whose loop state exceeds this runs in batch slices; auto: 1.25 MiB (docs/design.md §9), null: whole
  trace: true           # an eager run replays its step traced once (2-3x faster at small batches); false: every step from Python (debuggers)

metrics:
  settle_time: 10.0

ablation:
  frozen: auto          # also run each scenario with the critic frozen at its initial weights (metrics_frozen); auto: B <= 64
  baselines: auto       # after the run, the same scenarios under zld, care and learned_mean (metrics_baseline); auto: B <= 64, []: none

init:
  weights: 1.0          # scalar, list of length p, or (N, p) nested list
  state: null           # an (N, n) or (B, N, n) list, or a range [low, high] drawn per element

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}   # microseconds: runs started together get their own folders
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
    # a job's folder: its number and the swept keys, shell-safe, at most 80 characters (0_learning.alpha=0.3_seed=1;
    # drcc_torch/workflow/sweep_names.py); ${hydra.job.override_dirname} names it by every override instead
    subdir: ${drcc.job_dir:${hydra.job.num},${hydra.overrides.task},${hydra.job.config.override_dirname.exclude_keys}}
  job_logging:
    loggers:
      fontTools:      # matplotlib's PDF writer subsets fonts through fontTools, which logs each step at INFO
        level: WARNING
  callbacks:
    sweep_names:      # the keys a multirun holds constant are left out of its jobs' folder names
      _target_: drcc_torch.workflow.sweep_names.SweepNames
    sweep_report:     # a multirun lists its failed jobs and exits 1
      _target_: drcc_torch.workflow.sweep.SweepReport
  job:
    name: train       # train.log and the launchers' job name, from every entry point (drcc-train, scripts/train.py)
    chdir: false
    config:
      override_dirname:
        exclude_keys: [progress, logger, torch_threads, hydra.sweep.dir, hydra.run.dir, overwrite, trust, checkpoint.every, resume, optimized_metric]
    env_set:          # each job, also under joblib and submitit, uses one BLAS/OpenMP thread
      OMP_NUM_THREADS: "1"
      MKL_NUM_THREADS: "1"
