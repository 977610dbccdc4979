"""``hydra/sweeper=batched``, the package's default: Hydra's basic sweeper, less its check that every job of a batch
composes where the launcher is the batched one (:mod:`.batched_launcher`).

The basic sweeper composes every job to find composition errors early, "as the launcher may be performing this
in a different process" (Hydra's ``Sweeper.validate_batch_is_legal``). The batched launcher composes every job
itself, in this process, before any job runs (it groups the jobs by their configs), so the check would compose
each job a second time and find nothing new. Under any other launcher this sweeper is the basic one
(docs/decisions/2026-12-22-batched-sweeper.md).
"""

from hydra._internal.core_plugins.basic_sweeper import BasicSweeper


class BatchedSweeper(BasicSweeper):
    """The basic sweeper (``max_batch_size``, ``params`` as there) that leaves the composition check to the
    batched launcher."""

    def validate_batch_is_legal(self, batch) -> None:
        from hydra_plugins.drcc_torch_launcher.batched_launcher import BatchedLauncher

        if not isinstance(self.launcher, BatchedLauncher):
            super().validate_batch_is_legal(batch)
