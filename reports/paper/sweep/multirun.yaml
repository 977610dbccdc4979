hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
  sweep:
    dir: /work/main/reports/paper/sweep
    subdir: ${hydra.job.override_dirname}
  launcher:
    _target_: hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher
    n_jobs: 2
    backend: null
    prefer: processes
    require: null
    verbose: 0
    timeout: null
    pre_dispatch: 2*n_jobs
    batch_size: auto
    temp_folder: null
    max_nbytes: null
    mmap_mode: r
  sweeper:
    _target_: hydra._internal.core_plugins.basic_sweeper.BasicSweeper
    max_batch_size: null
    params: null
  help:
    app_name: ${hydra.job.name}
    header: '${hydra.help.app_name} is powered by Hydra.

      '
    footer: 'Powered by Hydra (https://hydra.cc)

      Use --hydra-help to view Hydra specific help

      '
    template: '${hydra.help.header}

      == Configuration groups ==

      Compose your configuration from those groups (group=option)


      $APP_CONFIG_GROUPS


      == Config ==

      Override anything in the config (foo.bar=value)


      $CONFIG


      ${hydra.help.footer}

      '
  hydra_help:
    template: 'Hydra (${hydra.runtime.version})

      See https://hydra.cc for more info.


      == Flags ==

      $FLAGS_HELP


      == Configuration groups ==

      Compose your configuration from those groups (For example, append hydra/job_logging=disabled
      to command line)


      $HYDRA_CONFIG_GROUPS


      Use ''--cfg hydra'' to Show the Hydra config.

      '
    hydra_help: ???
  hydra_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][HYDRA] %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
    root:
      level: INFO
      handlers:
      - console
    loggers:
      logging_example:
        level: DEBUG
    disable_existing_loggers: false
  job_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][%(name)s][%(levelname)s] - %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
      file:
        class: logging.FileHandler
        formatter: simple
        filename: ${hydra.runtime.output_dir}/${hydra.job.name}.log
    root:
      level: INFO
      handlers:
      - console
      - file
    disable_existing_loggers: false
  env: {}
  mode: MULTIRUN
  searchpath: []
  callbacks:
    sweep_report:
      _target_: drcc_torch.workflow.sweep.SweepReport
  output_subdir: .hydra
  overrides:
    hydra:
    - hydra/launcher=joblib
    - hydra.launcher.n_jobs=2
    - hydra.sweep.dir=/work/main/reports/paper/sweep
    - hydra.mode=MULTIRUN
    task:
    - init.weights=1,5,10,30,50,100,[[27.32,67.09,5.73],[48.94,55.55,48.54],[16.4,64.21,47.03]]
    - learning.alpha=0.1,1,10
    - batch.size=4
    - init.state=[-1,1]
    - seed=0,1
    - logger=none
    - progress=false
    - sim.t_final=15.0
    - metrics.settle_time=10.0
  job:
    name: train
    chdir: false
    override_dirname: batch.size=4,init.state=[-1,1],init.weights=1,5,10,30,50,100,[[27.32,67.09,5.73],[48.94,55.55,48.54],[16.4,64.21,47.03]],learning.alpha=0.1,1,10,metrics.settle_time=10.0,seed=0,1,sim.t_final=15.0
    id: ???
    num: ???
    config_name: config
    env_set:
      OMP_NUM_THREADS: '1'
      MKL_NUM_THREADS: '1'
    env_copy: []
    config:
      override_dirname:
        kv_sep: '='
        item_sep: ','
        exclude_keys:
        - progress
        - logger
        - torch_threads
        - hydra.sweep.dir
        - hydra.run.dir
        - overwrite
        - trust
        - checkpoint.every
        - resume
  runtime:
    version: 1.3.8
    version_base: '1.3'
    cwd: /work/main
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: /work/main/conf
      schema: file
      provider: main
    - path: ''
      schema: structured
      provider: schema
    output_dir: ???
    choices:
      experiment: paper
      logger: none
      integrator: rk4
      excitation: none
      learning: normalized_gradient
      cost: paper
      critic: quadratic
      uncertainty: paper
      leader: paper
      topology: paper
      system: single_link_arm
      hydra/env: default
      hydra/callbacks: null
      hydra/job_logging: default
      hydra/hydra_logging: default
      hydra/hydra_help: default
      hydra/help: default
      hydra/sweeper: basic
      hydra/launcher: joblib
      hydra/output: default
  verbose: false
system:
  _target_: drcc_torch.models.systems.SingleLinkArm
  gravity: 4.905
  damping: 0.2
  gain: 0.1
topology:
  _target_: drcc_torch.models.topology.Topology
  adjacency:
  - - 0.0
    - 0.1
    - 0.1
  - - 0.5
    - 0.0
    - 0.5
  - - 0.4
    - 0.4
    - 0.0
  pinning:
  - 1.0
  - 0.0
  - 0.0
leader:
  _target_: drcc_torch.models.leaders.PaperLeader
  variant: consistent
uncertainty:
  _target_: drcc_torch.models.uncertainty.PaperUncertainty
  scale: 1.0
  bound_scale: 1.0
critic:
  _target_: drcc_torch.models.critics.QuadraticCritic
  state_dim: ???
  init_weights: ${init.weights}
cost:
  _target_: drcc_torch.models.cost.Cost.from_spec
  Q: 10.0
  R_self: 0.01
  R_neighbor: 0.05
  discount: 0.0
  feedforward: none
  coupling_gain: 1.0
  state_dim: ???
  input_dim: ???
learning:
  _target_: drcc_torch.models.learning.NormalizedGradient
  alpha: 1.0
  include_gamma: true
  regressor: auto
  projection: null
  weight_bound: null
excitation:
  _target_: drcc_torch.models.excitation.NoExcitation
integrator:
  _target_: drcc_torch.sim.integrators.RK4
logger:
  _target_: drcc_torch.workflow.loggers.NullLogger
  _partial_: true
seed: 0
device: cpu
torch_threads: 1
progress: false
resume: null
overwrite: false
trust: []
checkpoint:
  every: 10.0
batch:
  size: 4
sim:
  t_final: 15.0
  dt: 0.005
  log_every: 10
  divergence_bound: 1000000.0
  compile: false
  dtype: float64
  sparse: auto
metrics:
  settle_time: 10.0
ablation:
  frozen: auto
init:
  weights: 100.0
  state:
  - -1
  - 1
