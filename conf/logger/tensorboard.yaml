# Scalars every `every`-th recorded point (each sim.log_every steps); with batch.size > 1 the batch mean
# plus the first max_elements elements. Figures and hparams at the end.
name: tensorboard
max_elements: 4
every: 1
