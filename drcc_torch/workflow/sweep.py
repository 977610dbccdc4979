"""The end of a Hydra multirun (registered as ``hydra.callbacks.sweep_report`` in ``conf/config.yaml``): the
sweep's summary on the console — how many jobs completed, and the table of their final metrics (grouped over
the seeds, or cut short, where it would be long) — a swept key that changed nothing (a seed sweep over fixed
initial states), and the jobs that failed or were interrupted by folder, the sweep then exiting 1. The jobs'
own tables are in their ``train.log`` (:mod:`~drcc_torch.workflow.console`)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from drcc_torch.workflow.groups import format_groups, group_rows
from drcc_torch.workflow.summary import (
    collect,
    format_table,
    keys_without_effect,
    no_effect_warning,
    problems,
    swept_keys,
)

__all__ = ["SweepReport", "sweep_summary", "TABLE_ROWS"]

#: the sweep's table on the console has at most this many rows: more jobs are grouped over ``seed`` (mean ± std)
#: where that is short enough, else the first of them are shown and the rest named by count
TABLE_ROWS = 20


def sweep_summary(sweep_dir: Path, rows: list[dict]) -> list[str]:
    """The lines that end a multirun: ``N of M jobs complete`` (and how many did not), then the jobs' table."""
    done = [r for r in rows if r.get("status") == "complete"]
    bad = problems(rows)
    head = f"sweep {sweep_dir}: {len(done)} of {len(rows)} jobs complete" + (
        f", {len(bad)} not (listed below)" if bad else ""
    )
    if not done:
        return [head]
    swept = swept_keys(rows)
    keys = [k for k in swept if k != "seed"]
    if swept:  # the overrides the jobs differ in (those all jobs share: in every job's .hydra/)
        done = [{**r, "overrides": _only(r["overrides"], swept)} for r in done]
    rerun = f"all {len(done)} jobs, with figures: python scripts/summarize.py {sweep_dir}"
    if len(done) <= TABLE_ROWS:
        table = format_table(done)
    elif (
        "seed" in swept_keys(rows) and keys and len(groups := group_rows(done, keys)) <= TABLE_ROWS
    ):
        table = f"mean ± std over the seeds ({rerun}):\n" + format_groups(groups, keys)
    else:
        table = (
            format_table(done[:TABLE_ROWS])
            + f"\n… and {len(done) - TABLE_ROWS} more jobs ({rerun})"
        )
    return [head, table]


def _only(overrides: str, keys: list[str]) -> str:
    """The overrides of ``keys`` among a row's ``overrides``, in their order."""
    return " ".join(o for o in overrides.split() if o.split("=", 1)[0].lstrip("+~") in keys)


class SweepReport(Callback):
    """Prints the sweep's summary; lists the jobs that did not complete, then exits 1 if there are any."""

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep_dir = Path(config.hydra.sweep.dir)
        rows = collect(sweep_dir) if sweep_dir.is_dir() else []
        if rows:
            print("\n".join(sweep_summary(sweep_dir, rows)))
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
