"""``hydra/sweeper=batched``, the package's default: Hydra's basic sweeper, whose check of every job of a batch
also refuses a job whose folder holds another run; under the batched launcher (:mod:`.batched_launcher`) the
launcher does both.

The basic sweeper composes every job to find composition errors early, "as the launcher may be performing this
in a different process" (Hydra's ``Sweeper.validate_batch_is_legal``). The batched launcher composes every job
itself, in this process, before any job runs (it groups the jobs by their configs, and claims each job's folder
before it writes there), so the check would compose each job a second time and find nothing new
(docs/decisions/2026-12-22-batched-sweeper.md). Under any other launcher Hydra writes a job's ``.hydra/`` before
the job can refuse its folder, which would leave the run there unresumable: the check refuses the sweep first,
as a single run into such a folder is refused.
"""

from pathlib import Path

from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from omegaconf import OmegaConf, open_dict

from drcc_torch.errors import ConfigError
from drcc_torch.workflow.lifecycle import folder_refusal
from drcc_torch.workflow.train import fail


class BatchedSweeper(BasicSweeper):
    """The basic sweeper (``max_batch_size``, ``params`` as there) that leaves the composition check to the
    batched launcher, and refuses jobs into held folders under any other."""

    def validate_batch_is_legal(self, batch) -> None:
        from hydra_plugins.drcc_torch_launcher.batched_launcher import BatchedLauncher

        if isinstance(self.launcher, BatchedLauncher):
            return
        loader = self.hydra_context.config_loader
        first = getattr(self, "_validated", 0)  # the job numbers the launcher gives this batch
        self._validated = first + len(batch)
        for idx, overrides in enumerate(batch, start=first):
            cfg = loader.load_sweep_config(
                master_config=self.config, sweep_overrides=list(overrides)
            )
            with open_dict(cfg):
                cfg.hydra.job.id, cfg.hydra.job.num = idx, idx
            sweep = cfg.hydra.sweep
            out = Path(str(sweep.dir)) / str(sweep.subdir)
            refusal = folder_refusal(
                out,
                bool(OmegaConf.select(cfg, "overwrite")),
                OmegaConf.select(cfg, "resume") == "auto",
            )
            if refusal is not None:  # one line and status 2, before any job writes
                fail(ConfigError("hydra.sweep.dir", f"job {idx}: {refusal.message}"))
