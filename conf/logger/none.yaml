# No logging; the run still writes results, trajectory, checkpoint and figures.
_target_: drcc_torch.workflow.loggers.NullLogger
_partial_: true
