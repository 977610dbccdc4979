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

seed: 0
device: cpu
torch_threads: 1        # one thread: the tensors of one run are small; parallel jobs do not oversubscribe
progress: true
resume: null

batch:
  size: 1

sim:
  t_final: 20.0
  dt: 0.005
  log_every: 10
  divergence_bound: 1.0e6
  compile: false        # one compiled graph per chunk of steps: 20-40 s to compile, then ~25x eager at B = 1 (docs/performance.md)
  dtype: float64        # or float32
  sparse: auto          # neighbour sums by edge lists (true) or dense matmul (false); auto: sparse from 64 followers

metrics:
  settle_time: 10.0

ablation:
  frozen: auto          # also run each scenario with the critic frozen at its initial weights (metrics_frozen); auto: B <= 64

init:
  weights: 1.0          # scalar, list of length p, or (N, p) nested list
  state: null           # an (N, n) or (B, N, n) list, or a range [low, high] drawn per element

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.override_dirname}
  job:
    name: train       # train.log and the launchers' job name, from every entry point (drcc-train, scripts/train.py)
    chdir: false
    config:
      override_dirname:
        exclude_keys: [progress, logger, torch_threads, hydra.sweep.dir, hydra.run.dir]
    env_set:          # each job, also under joblib and submitit, uses one BLAS/OpenMP thread
      OMP_NUM_THREADS: "1"
      MKL_NUM_THREADS: "1"
