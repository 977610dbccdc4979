# --help of drcc-train (= python scripts/train.py = python -m drcc_torch); Hydra's own flags: --hydra-help.
# app_name is the program as invoked: the command line sets it (drcc_torch/workflow/cli.py, train_main).
# The values under "Common keys" are interpolated from the composed config: the defaults, or the values the
# command's own overrides give. Every line stays within 80 columns (tests/test_help.py).
app_name: drcc-train
header: |
  usage: ${hydra.help.app_name} [-m] [GROUP=OPTION ...] [KEY=VALUE ...]

  Learn distributed robust consensus controllers for nonlinear multi-agent
  systems by online adaptive dynamic programming: the critics learn while the
  plant runs. Writes results.json, the trajectory (trajectory/), checkpoint.pt,
  figures and TensorBoard events to the run's folder (outputs/DATE/TIME by
  default).
  Without overrides it runs the paper's experiment (Sec. IV): three single-link
  arms on the paper's graph following the leader (31).
footer: |
  Docs: the README on the project page (configuration, sweeps, resume, your own
  critic). Hydra's own flags (--cfg, --config-dir, -sc ...): --hydra-help.
template: |
  ${hydra.help.header}
  == Common keys == (KEY=VALUE, with this command's values)
    experiment=${hydra.runtime.choices.experiment}        the preset of groups and keys (a group: below)
    sim.t_final=${sim.t_final}        simulated seconds of the run
    sim.dt=${sim.dt}            the integrator's step, in simulated seconds
    batch.size=${batch.size}            independent scenarios, run as one batch
    seed=${seed}                  seeds torch: random initial states, networks
    checkpoint.every=${checkpoint.every}   seconds between checkpoints (null: only at the end)
    resume=DIR              continue the run in DIR (auto: the run folder's own)
    figures=${figures}            auto: for at most 64 followers; true; false
    device=${device}              where the tensors live: cpu, cuda, cuda:1 ...
  Any key can be overridden; `--cfg job` prints the whole resolved config.

  == Config groups == (GROUP=OPTION)
    experiment   presets: the paper's, its feedforward ones, a known optimum
    system       the followers' dynamics
    topology     the communication graph and pinning gains
    leader       the leader's trajectory (31), or an exosystem to estimate
    uncertainty  the matched uncertainty Pi_i and its bound
    critic       the value-function approximator (module: any nn.Module)
    cost         the utility (7): discount, feedforward, coupling gain
    learning     the critic's law: (23), least squares, extrapolation, Adam
    excitation   a probing signal added to the control
    integrator   the fixed-step scheme
    logger       TensorBoard or none
    hparams_search  a search that optimises optimized_metric (-m; optuna extra)
  Options:
  $APP_CONFIG_GROUPS
  == Launchers == (-m hydra/launcher=NAME; the default runs one job at a time)
    batched          jobs that differ only in values (seeds, initial states,
                     gains) as one batched run each: the fastest on one machine
    joblib           one process per job, in parallel on this machine's cores
    batched_joblib   the batched groups (e.g. one per critic) in parallel
    slurm            each job as a SLURM job (submitit_slurm with this project's
                     limits; submitit_local runs them locally through submitit)
    batched_slurm    each batched group as a SLURM job

  == Examples ==
    # the paper's experiment, with figures
    ${hydra.help.app_name}
    # a known optimum (V* = [0.5, 1, 0]), learned without a probing signal
    ${hydra.help.app_name} experiment=vl2010 \
        learning=extrapolation excitation=none
    # your own nn.Module as the critic (my_nets.py where you run)
    ${hydra.help.app_name} critic=module critic.net._target_=my_nets.Net
    # a sweep of 6 jobs as one batched run, into multirun/DATE/TIME
    ${hydra.help.app_name} -m hydra/launcher=batched seed=0,1,2 \
        'init.state=[-1,1]' learning.alpha=0.3,1
    # continue a run to 60 s
    ${hydra.help.app_name} resume=outputs/DATE/TIME sim.t_final=60
  Tab completion: eval "$$(${hydra.help.app_name} -sc install=bash)"

  ${hydra.help.footer}
