"""The end of a Hydra multirun: a swept key that changed nothing is named (a seed sweep over fixed
initial states), and a job that failed or was interrupted is listed by folder, the sweep then exiting 1
(registered as ``hydra.callbacks.sweep_report`` in ``conf/config.yaml``)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from drcc_torch.workflow.summary import collect, keys_without_effect, no_effect_warning, problems

__all__ = ["SweepReport"]


class SweepReport(Callback):
    """Lists the jobs of a finished multirun that did not complete, then exits 1 if there are any."""

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep_dir = Path(config.hydra.sweep.dir)
        rows = collect(sweep_dir) if sweep_dir.is_dir() else []
        for key in keys_without_effect(sweep_dir, rows):
            print(no_effect_warning(key), file=sys.stderr)
        bad = problems(rows)
        if bad:
            print(
                f"{len(bad)} job(s) of the sweep in {sweep_dir} did not complete:", file=sys.stderr
            )
            for row in bad:
                print(f"  {row['job']}: {row['status']}: {row['reason'] or ''}", file=sys.stderr)
            sys.exit(1)
