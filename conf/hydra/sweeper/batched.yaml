# hydra/sweeper=batched (the default): Hydra's basic sweeper, which under hydra/launcher=batched leaves the check
# that every job composes to the launcher (it composes every job before any runs); the basic one otherwise.
_target_: hydra_plugins.drcc_torch_launcher.batched_sweeper.BatchedSweeper
max_batch_size: null
params: null
