# drcc_torch: the paper's experiment by default (experiment=paper). Every key: docs/reference/configuration.md.
defaults:
  - system: single_link_arm          # the followers' dynamics x' = F(x) + G(x)(u + Pi(x)) (1)
  - topology: paper                  # the communication graph: weights a_ij and pinning gains c_i (Sec. II-A)
  - leader: paper                    # the leader's trajectory x0(t) that every follower tracks (2)
  - uncertainty: paper               # the matched uncertainty Pi_i of the plant and its bound (Assumption 1)
  - critic: quadratic                # the value-function approximator V_i(E_i), one per follower (18)
  - cost: paper                      # the utility (7) and its formulation: discount, feedforward, coupling gain
  - learning: normalized_gradient    # the critics' learning law: (23) or an alternative to it
  - excitation: none                 # a probing signal added to every input (persistence of excitation)
  - integrator: rk4                  # the fixed-step scheme that integrates plants, leader and weights together
  - logger: tensorboard              # what the run logs while it runs (scalars, then figures and hparams)
  - _self_
  - experiment: paper                # a preset of groups and keys applied over those above (paper: Sec. IV)
  - hparams_search: none             # none: the package's sweeper, hydra/sweeper=batched; optuna: an optimising search
  - override hydra/help: drcc   # --help: description, groups, examples (conf/hydra/help/drcc.yaml)

seed: 0                 # 0 to 2**64 - 1: torch's global seed, init.state's draws, each network's (seed, i)
device: cpu             # where the run's tensors live: cpu, cuda, cuda:INDEX or mps
torch_threads: 1        # torch's CPU threads; one: the tensors of one run are small, parallel jobs do not oversubscribe
progress: true          # a progress bar while the run steps (log lines where stderr is no terminal)
figures: auto           # the run's figures: auto = for a single run of at most 64 followers (drawing thousands
                        # takes minutes), not a multirun's jobs (drcc-plot FOLDER draws them later); true; false
resume: null            # a run folder to continue from its checkpoint; auto: this folder's own unfinished run, if any
overwrite: false        # true: write into a folder that already holds a run (it is refused otherwise)
trust: []               # modules whose classes a run folder's config may name (resume=, evaluate, load_run)
# what the run returns to Hydra, for an optimising sweeper (conf/hparams_search/optuna.yaml): one of the final
# scalars of HPARAMS (drcc_torch/workflow/settings.py OPTIMIZABLE); this one is the worst follower's largest
# tracking error after metrics.settle_time, over every batch element (nan where the run ends before it); null: nothing
optimized_metric: final/tracking_error_max_after_settle_worst

checkpoint:
  every: 10.0           # simulated seconds between checkpoints written during the run (null: only at the end)

batch:
  size: 1               # B, the scenarios run at once as one batch (an init.state range draws one per element)

sim:
  t_final: 20.0         # the simulated horizon, in seconds
  dt: 0.005             # the integrator's step, in simulated seconds; t_final / dt must be a whole number
  log_every: 10         # a recorded point (trajectory, logger) every log_every integrator steps, and the last
  divergence_bound: 1.0e6   # a batch element whose states or weights exceed this (inf-norm) or turn non-finite
                            # stops there, flagged as diverged
  compile: auto         # torch.compile the hot path: auto: where predicted to pay
                        # (drcc_torch/sim/engine/autocompile.py), true, or false (eager)
  dtype: float64        # the floating-point type of the run's states and weights: float64 or float32
  sparse: auto          # neighbour sums by edge lists (true) or dense matmul (false); auto: sparse from 400
                        # followers on a graph of at most 0.1 N^2 edges (fewer: the dense product is faster)
  slice_bytes: auto     # a compiled CPU batch whose loop state exceeds this many bytes runs in batch slices;
                        # auto: 1.25 MiB (docs/decisions/2026-12-22-batch-slices.md), null: the whole batch in one call
  trace: true           # an eager run replays its step from a trace made once (faster at small batches);
                        # false: every step from Python (debuggers)

metrics:
  settle_time: 10.0     # seconds: the window of tracking_error_max_after_settle and running_cost starts here

ablation:
  frozen: auto          # also run each scenario with the critic frozen at its initial weights (metrics_frozen);
                        # auto: B <= 64
  baselines: auto       # after the run, the same scenarios under zld, care and learned_mean (metrics_baseline);
                        # auto: B <= 64, []: none

init:
  weights: 1.0          # the critics' initial weights: a scalar, a list of length p, or an (N, p) nested list
  state: null           # the followers' initial states: an (N, n) or (B, N, n) list, or a range [low, high] drawn
                        # per element and follower

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}   # microseconds: runs started together get their own folders
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
    # a job's folder: its number and the swept keys, shell-safe, at most 80 characters (0_learning.alpha=0.3_seed=1;
    # drcc_torch/workflow/sweep_names.py); ${hydra.job.override_dirname} names it by every override instead
    subdir: ${drcc.job_dir:${hydra.job.num},${hydra.overrides.task},${hydra.job.config.override_dirname.exclude_keys}}
  hydra_logging:
    filters:          # the basic and joblib launchers' "#N : overrides" line per job stays off the console
      no_job_lines:
        (): drcc_torch.workflow.console.NoJobLines
    handlers:
      console:
        filters: [no_job_lines]
  job_logging:
    filters:
      no_job_lines:
        (): drcc_torch.workflow.console.NoJobLines
    handlers:
      console:
        filters: [no_job_lines]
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
        exclude_keys: [progress, logger, torch_threads, hydra.sweep.dir, hydra.run.dir, overwrite, trust, checkpoint.every, resume, optimized_metric, plots.width, plots.titles, plots.background]
    env_set:          # each job, also under joblib and submitit, uses one BLAS/OpenMP thread
      OMP_NUM_THREADS: "1"
      MKL_NUM_THREADS: "1"

plots:                  # how a run's figures are drawn (figures/*.png, *.pdf and TensorBoard's images)
  width: 7.0            # printed width in inches, 2 to 20: 7 for a page, 3.5 for a journal's single column;
                        # fonts scale with it (at least 7 pt at that width), so the figure is not shrunk later
  titles: true          # a title above each figure naming what it shows; false: none (a paper's captions)
  background: auto      # a single run draws its figures in a process of its own once its results are written, so
                        # the command returns at once (figures/ follows a few seconds later); auto: when it prints
                        # to a terminal (a script or a cluster job waits for them); true; false
