hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
  sweep:
    dir: /work/main/reports/paper/sweep
    subdir: ${drcc.job_dir:${hydra.job.num},${hydra.overrides.task},${hydra.job.config.override_dirname.exclude_keys}}
  launcher:
    _target_: hydra_plugins.drcc_torch_launcher.batched_launcher.BatchedLauncher
    groups_on: null
    _recursive_: false
  sweeper:
    _target_: hydra_plugins.drcc_torch_launcher.batched_sweeper.BatchedSweeper
    max_batch_size: null
    params: null
  help:
    app_name: drcc-train
    header: 'usage: ${hydra.help.app_name} [-m] [GROUP=OPTION ...] [KEY=VALUE ...]


      Learn distributed robust consensus controllers for nonlinear multi-agent

      systems by online adaptive dynamic programming: the critics learn while the

      plant runs. Writes results.json, the trajectory (trajectory/), checkpoint.pt,

      figures and TensorBoard events to the run''s folder (outputs/DATE/TIME by

      default).

      Without overrides it runs the paper''s experiment (Sec. IV): three single-link

      arms on the paper''s graph following the leader (31).

      '
    footer: 'Docs: the README on the project page (configuration, sweeps, resume,
      your own

      critic). Hydra''s own flags (--cfg, --config-dir, -sc ...): --hydra-help.

      '
    template: "${hydra.help.header}\n== Common keys == (KEY=VALUE, with this command's\
      \ values)\n  experiment=${hydra.runtime.choices.experiment}        the preset\
      \ of groups and keys (a group: below)\n  sim.t_final=${sim.t_final}        simulated\
      \ seconds of the run\n  sim.dt=${sim.dt}            the integrator's step, in\
      \ simulated seconds\n  batch.size=${batch.size}            independent scenarios,\
      \ run as one batch\n  seed=${seed}                  seeds torch: random initial\
      \ states, networks\n  checkpoint.every=${checkpoint.every}   seconds between\
      \ checkpoints (null: only at the end)\n  resume=DIR              continue the\
      \ run in DIR (auto: the run folder's own)\n  figures=${figures}            auto:\
      \ for at most 64 followers; true; false\n  device=${device}              where\
      \ the tensors live: cpu, cuda, cuda:1 ...\nAny key can be overridden; `--cfg\
      \ job` prints the whole resolved config.\n\n== Config groups == (GROUP=OPTION)\n\
      \  experiment   presets: the paper's, its feedforward ones, a known optimum\n\
      \  system       the followers' dynamics\n  topology     the communication graph\
      \ and pinning gains\n  leader       the leader's trajectory (31), or an exosystem\
      \ to estimate\n  uncertainty  the matched uncertainty Pi_i and its bound\n \
      \ critic       the value-function approximator (module: any nn.Module)\n  cost\
      \         the utility (7): discount, feedforward, coupling gain\n  learning\
      \     the critic's law: (23), least squares, extrapolation, Adam\n  excitation\
      \   a probing signal added to the control\n  integrator   the fixed-step scheme\n\
      \  logger       TensorBoard or none\n  hparams_search  a search that optimises\
      \ optimized_metric (-m; optuna extra)\nOptions:\n$APP_CONFIG_GROUPS\n== Launchers\
      \ == (-m hydra/launcher=NAME; the default runs one job at a time)\n  batched\
      \          jobs that differ only in values (seeds, initial states,\n       \
      \            gains) as one batched run each: the fastest on one machine\n  joblib\
      \           one process per job, in parallel on this machine's cores\n  batched_joblib\
      \   the batched groups (e.g. one per critic) in parallel\n  slurm          \
      \  each job as a SLURM job (submitit_slurm with this project's\n           \
      \        limits; submitit_local runs them locally through submitit)\n  batched_slurm\
      \    each batched group as a SLURM job\n\n== Examples ==\n  # the paper's experiment,\
      \ with figures\n  ${hydra.help.app_name}\n  # a known optimum (V* = [0.5, 1,\
      \ 0]), learned without a probing signal\n  ${hydra.help.app_name} experiment=vl2010\
      \ \\\n      learning=extrapolation excitation=none\n  # your own nn.Module as\
      \ the critic (my_nets.py where you run)\n  ${hydra.help.app_name} critic=module\
      \ critic.net._target_=my_nets.Net\n  # a sweep of 6 jobs as one batched run,\
      \ into multirun/DATE/TIME\n  ${hydra.help.app_name} -m hydra/launcher=batched\
      \ seed=0,1,2 \\\n      'init.state=[-1,1]' learning.alpha=0.3,1\n  # continue\
      \ a run to 60 s\n  ${hydra.help.app_name} resume=outputs/DATE/TIME sim.t_final=60\n\
      Tab completion: eval \"$$(${hydra.help.app_name} -sc install=bash)\"\n\n${hydra.help.footer}\n"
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
    loggers:
      fontTools:
        level: WARNING
  env: {}
  mode: MULTIRUN
  searchpath: []
  callbacks:
    sweep_names:
      _target_: drcc_torch.workflow.sweep_names.SweepNames
    sweep_report:
      _target_: drcc_torch.workflow.sweep.SweepReport
  output_subdir: .hydra
  overrides:
    hydra:
    - hydra/launcher=batched
    - hydra.sweep.dir=/work/main/reports/paper/sweep
    - hydra.mode=MULTIRUN
    - hydra.job.config.override_dirname.exclude_keys=['progress','logger','torch_threads','hydra.sweep.dir','hydra.run.dir','overwrite','trust','checkpoint.every','resume','optimized_metric','batch.size','init.state','sim.t_final','metrics.settle_time']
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
    - overwrite=true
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
        - optimized_metric
        - batch.size
        - init.state
        - sim.t_final
        - metrics.settle_time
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
      hparams_search: none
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
      hydra/help: drcc
      hydra/sweeper: batched
      hydra/launcher: batched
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
  bound: absolute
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
  observer_gain: 5.0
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
  sigma: null
  e_sigma: null
  dead_zone: null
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
figures: auto
resume: null
overwrite: true
trust: []
optimized_metric: final/tracking_error_max_after_settle_worst
checkpoint:
  every: 10.0
batch:
  size: 4
sim:
  t_final: 15.0
  dt: 0.005
  log_every: 10
  divergence_bound: 1000000.0
  compile: auto
  dtype: float64
  sparse: auto
  slice_bytes: auto
  trace: true
metrics:
  settle_time: 10.0
ablation:
  frozen: auto
  baselines: auto
init:
  weights: 100.0
  state:
  - -1
  - 1
plots:
  width: 7.0
  titles: true
