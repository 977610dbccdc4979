# `python scripts/train.py --help` (Hydra's own flags: --hydra-help).
app_name: drcc-train
header: |
  drcc-train: learn distributed robust consensus controllers for nonlinear multi-agent systems by online
  adaptive dynamic programming (the critics learn while the plant runs), and write results.json,
  trajectory.npz, checkpoint.pt, figures and TensorBoard events to the run's folder. The default is the
  paper's experiment: three single-link arms on the paper's graph following the leader (31), 20 s.
footer: |
  Docs: README.md (configuration, sweeps, resume), docs/learning.md (which law and formulation when),
  docs/custom_critic.md (your own nn.Module as the critic). Hydra's own flags: --hydra-help.
template: |
  ${hydra.help.header}
  == Config groups ==
    experiment   presets: the paper's experiment (default), its feedforward formulations, a known optimum
    system       the followers' dynamics
    topology     the communication graph and pinning gains
    leader       the leader's trajectory (31), or an exosystem the followers may estimate
    uncertainty  the matched uncertainty Pi_i and its bound
    critic       the value-function approximator; module: any nn.Module (critic.net._target_)
    cost         the utility (7) and the formulation (discount, feedforward, coupling gain)
    learning     the critic's learning law: (23), least squares, Bellman-error extrapolation, Adam
    excitation   a probing signal added to the control
    integrator   the fixed-step scheme
    logger       TensorBoard or none

  Options (group=option):
  $APP_CONFIG_GROUPS

  == Examples ==
    python scripts/train.py                                        # the paper's experiment, with plots
    python scripts/train.py experiment=vl2010 learning=extrapolation excitation=none   # a known optimum
    python scripts/train.py critic=module critic.net._target_=my_nets.Net            # your own nn.Module
    python scripts/train.py -m hydra/launcher=batched init.state=[-1,1] seed=0,1,2 learning.alpha=0.3,1
    python scripts/train.py resume=outputs/DATE/TIME sim.t_final=60               # continue a run

  Any key can be overridden (sim.t_final=30, batch.size=64, device=cuda); `--cfg job` prints the whole
  resolved config. Tab completion: eval "$$(python scripts/train.py -sc install=bash)".

  ${hydra.help.footer}
