hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
  sweep:
    dir: /work/main/reports/paper/sweep
    subdir: ${hydra.job.override_dirname}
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
    header: 'drcc-train: learn distributed robust consensus controllers for nonlinear
      multi-agent systems by online

      adaptive dynamic programming (the critics learn while the plant runs), and write
      results.json,

      trajectory.npz, checkpoint.pt, figures and TensorBoard events to the run''s
      folder. The default is the

      paper''s experiment: three single-link arms on the paper''s graph following
      the leader (31), 20 s.

      '
    footer: 'Docs: README.md (configuration, sweeps, resume), docs/learning.md (which
      law and formulation when),

      docs/custom_critic.md (your own nn.Module as the critic). Hydra''s own flags:
      --hydra-help.

      '
    template: "${hydra.help.header}\n== Config groups ==\n  experiment   presets:\
      \ the paper's experiment (default), its feedforward formulations, a known optimum\n\
      \  system       the followers' dynamics\n  topology     the communication graph\
      \ and pinning gains\n  leader       the leader's trajectory (31), or an exosystem\
      \ the followers may estimate\n  uncertainty  the matched uncertainty Pi_i and\
      \ its bound\n  critic       the value-function approximator; module: any nn.Module\
      \ (critic.net._target_)\n  cost         the utility (7) and the formulation\
      \ (discount, feedforward, coupling gain)\n  learning     the critic's learning\
      \ law: (23), least squares, Bellman-error extrapolation, Adam\n  excitation\
      \   a probing signal added to the control\n  integrator   the fixed-step scheme\n\
      \  logger       TensorBoard or none\n\nOptions (group=option):\n$APP_CONFIG_GROUPS\n\
      \n== Examples ==\n  python scripts/train.py                                \
      \        # the paper's experiment, with plots\n  python scripts/train.py experiment=vl2010\
      \ learning=extrapolation excitation=none   # a known optimum\n  python scripts/train.py\
      \ critic=module critic.net._target_=my_nets.Net            # your own nn.Module\n\
      \  python scripts/train.py -m hydra/launcher=batched init.state=[-1,1] seed=0,1,2\
      \ learning.alpha=0.3,1\n  python scripts/train.py resume=outputs/DATE/TIME sim.t_final=60\
      \               # continue a run\n\nAny key can be overridden (sim.t_final=30,\
      \ batch.size=64, device=cuda); `--cfg job` prints the whole\nresolved config.\
      \ Tab completion: eval \"$$(python scripts/train.py -sc install=bash)\".\n\n\
      ${hydra.help.footer}\n"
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
    sweep_report:
      _target_: drcc_torch.workflow.sweep.SweepReport
  output_subdir: .hydra
  overrides:
    hydra:
    - hydra/launcher=batched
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
resume: null
overwrite: true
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
