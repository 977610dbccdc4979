system:
  _target_: drcc_torch.systems.SingleLinkArm
  gravity: 4.905
  damping: 0.2
  gain: 0.1
topology:
  _target_: drcc_torch.graph.Topology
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
  _target_: drcc_torch.leaders.PaperLeader
  variant: consistent
uncertainty:
  _target_: drcc_torch.uncertainty.PaperUncertainty
  scale: 1.0
  bound_scale: 1.0
critic:
  _target_: drcc_torch.critics.QuadraticCritic
  state_dim: ???
  init_weights: ${init.weights}
cost:
  _target_: drcc_torch.cost.Cost.from_spec
  Q: 10.0
  R_self: 0.01
  R_neighbor: 0.05
  state_dim: ???
  input_dim: ???
learning:
  _target_: drcc_torch.learning.NormalizedGradient
  alpha: 0.1
  include_gamma: true
  regressor: auto
excitation:
  _target_: drcc_torch.excitation.NoExcitation
integrator:
  name: rk4
logger:
  name: none
seed: 0
device: cpu
torch_threads: 1
progress: false
resume: null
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
init:
  weights: 30
  state:
  - -1
  - 1
