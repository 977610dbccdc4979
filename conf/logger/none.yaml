# No logging; the run still writes results, trajectory, checkpoint and figures.
_target_: drcc_torch.workflow.loggers.NullLogger
_partial_: true   # a factory: the run calls it with log_dir, basis and t_final, which it ignores
