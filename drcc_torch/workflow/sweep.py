"""The end of a Hydra multirun: a swept key that changed nothing is named (a seed sweep over fixed
initial states), and a job that failed or was interrupted is listed by folder, the sweep then exiting 1
(registered as ``hydra.callbacks.sweep_report`` in ``conf/config.yaml``)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from drcc_torch.workflow.io import RunFolderError, read_status
from drcc_torch.workflow.summary import collect, keys_without_effect, no_effect_warning

__all__ = ["SweepReport", "unfinished_jobs"]


def unfinished_jobs(sweep_dir: str | Path) -> list[tuple[str, str, str]]:
    """``(folder, status, reason)`` of every job below ``sweep_dir`` whose ``status.json`` is not ``complete``."""
    root = Path(sweep_dir)
    out = []
    for path in sorted(root.rglob("status.json")):
        try:
            status = read_status(path.parent)
        except RunFolderError as exc:
            out.append((str(path.parent.relative_to(root)), "corrupt", exc.message))
            continue
        if status is not None and status["status"] != "complete":
            out.append((str(path.parent.relative_to(root)), status["status"], status.get("reason") or ""))
    return out


class SweepReport(Callback):
    """Lists the jobs of a finished multirun that did not complete, then exits 1 if there are any."""

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep_dir = Path(config.hydra.sweep.dir)
        if sweep_dir.is_dir():
            for key in keys_without_effect(sweep_dir, collect(sweep_dir)):
                print(no_effect_warning(key), file=sys.stderr)
        bad = unfinished_jobs(sweep_dir) if sweep_dir.is_dir() else []
        if bad:
            print(f"{len(bad)} job(s) of the sweep in {sweep_dir} did not complete:", file=sys.stderr)
            for folder, status, reason in bad:
                print(f"  {folder}: {status}: {reason}", file=sys.stderr)
            sys.exit(1)
