# Scalars every `every`-th recorded point (every = 5: each 5 x sim.log_every steps, 0.25 s of the paper run);
# with batch.size > 1 the batch mean plus the first max_elements elements. Figures and hparams at the end.
# The run adds log_dir, basis and t_final.
_target_: drcc_torch.workflow.loggers.TensorBoardLogger
_partial_: true   # a factory: the run calls it with log_dir, basis and t_final
max_elements: 4   # with batch.size > 1: the batch elements logged one by one besides the batch mean
every: 5          # log every every-th recorded point (1: each sim.log_every steps) and the last
