"""``drcc-plot RUN ... [--width INCHES] [--trust MODULE ...]``: each run folder's figures (or every job's of a
sweep folder) drawn anew from its
trajectory (:mod:`~drcc_torch.workflow.draw`), and, with ``--look``, the process in which a run draws its own
figures after it returned (:func:`~drcc_torch.workflow.draw.in_background`)."""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from drcc_torch.workflow.draw import DRAWING, Look, draw_folder

__all__ = ["main"]


def _look_of(run_dir: Path, trust: Sequence[str], width: float | None) -> Look:
    """The :class:`Look` of a run folder, from its rebuilt experiment and saved config."""
    from omegaconf import OmegaConf

    from drcc_torch.workflow.api import load_run
    from drcc_torch.workflow.config import read_settings
    from drcc_torch.workflow.train import figure_look

    run = load_run(run_dir, trust)
    plots = read_settings(OmegaConf.create(run.checkpoint["config"])).plots
    look = figure_look(run.experiment, plots, any(run_dir.glob("events.out.tfevents.*")))
    return look if width is None else Look(**{**look, "width": width})


def _folders(runs: Sequence[str]) -> list[Path]:
    """The run folders named: each one itself, or a sweep's folder (``hydra.sweep.dir``) as its jobs' folders
    (those holding a checkpoint), in their order."""
    out = []
    for run in map(Path, runs):
        jobs = sorted(p.parent for p in run.glob("*/checkpoint.pt"))
        if not (run / "checkpoint.pt").exists() and jobs:
            out += sorted(jobs, key=lambda p: (_number(p.name), p.name))
        else:
            out.append(run)
    return out


def _number(name: str) -> int:
    """A job folder's number (``3_seed=1`` -> 3; a name without one sorts last)."""
    head = name.split("_", 1)[0]
    return int(head) if head.isdigit() else 1 << 62


def main(argv: list[str] | None = None) -> int:
    """``drcc-plot RUN ... [--width INCHES] [--trust MODULE ...]``: each run folder's figures drawn anew."""
    from drcc_torch.workflow.usage import plot_parser

    args = plot_parser().parse_args(argv)
    if args.look is not None:  # a run's background process: one folder, its look given
        out_dir = Path(args.runs[0])
        try:
            unwritten = draw_folder(out_dir, Look(json.loads(args.look)))
            if unwritten:
                print(f"warning: {unwritten}", file=sys.stderr)
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            (out_dir / "figures" / DRAWING).unlink(missing_ok=True)
            said = out_dir / "figures" / "drawing.log"
            if said.is_file() and said.stat().st_size == 0:  # nothing to say: no file left behind
                said.unlink()
        return 1 if unwritten else 0
    from drcc_torch.errors import ConfigError
    from drcc_torch.workflow.settings import plot_width

    if args.width is not None:
        try:
            plot_width("--width", args.width)
        except ConfigError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    failed = 0
    for run_dir in _folders(args.runs):
        began = time.perf_counter()
        try:
            unwritten = draw_folder(run_dir, _look_of(run_dir, args.trust, args.width))
        except (ConfigError, OSError, ValueError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            failed += 1
            continue
        if unwritten:
            print(f"warning: {run_dir}: {unwritten}", file=sys.stderr)
            failed += 1
        else:
            print(f"{run_dir}/figures: 5 figures in {time.perf_counter() - began:.1f} s")
    return 1 if failed else 0


if __name__ == "__main__":  # python -m drcc_torch.workflow.plot_command
    sys.exit(main())
