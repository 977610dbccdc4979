"""The command lines of ``drcc-evaluate``, ``drcc-summarize`` and ``drcc-reproduce``: their argparse parsers,
whose ``--help`` stays within 80 columns and names the program as invoked (argparse's ``prog``, from
``sys.argv[0]``). This module imports argparse only, so that :mod:`drcc_torch.commands` answers ``--help``
and usage errors before it imports torch (``drcc-train``'s help is Hydra's, conf/hydra/help/drcc.yaml)."""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

__all__ = ["evaluate_parser", "summarize_parser", "reproduce_parser", "plot_parser", "WIDTH"]

#: the widest line of a help text
WIDTH = 80


def _formatter(prog: str) -> argparse.HelpFormatter:
    """argparse's layout at the terminal's width, at most :data:`WIDTH`; the description and epilog as
    written (they are laid out within :data:`WIDTH` here)."""
    width = min(WIDTH, shutil.get_terminal_size((WIDTH, 24)).columns)
    return argparse.RawDescriptionHelpFormatter(prog, width=width)


def evaluate_parser() -> argparse.ArgumentParser:
    """``drcc-evaluate run_dir=DIR [element=K] [out=FILE] [KEY=VALUE ...]``: Hydra-style ``key=value``
    arguments, all in ``overrides`` (:func:`~drcc_torch.workflow.cli.evaluate_main` reads them)."""
    ap = argparse.ArgumentParser(
        usage="%(prog)s run_dir=DIR [element=K] [out=FILE] [KEY=VALUE ...]",
        description="""\
Evaluate a run's learned policy frozen (learning off) on a new batch, print
the mean, p95 and max of each metric, and write them to evaluation.json.

  run_dir=DIR  the run folder (outputs/DATE/TIME); its overrides are applied
               first, then these, and its final critic parameters are used
  element=K    whose parameters every new element gets: batch element K of
               the run (default 0)
  out=FILE     where to write (default: DIR/evaluation.json)
  KEY=VALUE    any config key, e.g. batch.size=256 init.state=[-1,1]
               uncertainty.scale=2""",
        epilog="example: %(prog)s run_dir=outputs/DATE/TIME batch.size=256",
        formatter_class=_formatter,
    )
    ap.add_argument("overrides", nargs="*", metavar="KEY=VALUE", help=argparse.SUPPRESS)
    return ap


def plot_parser() -> argparse.ArgumentParser:
    """``drcc-plot RUN ... [--width INCHES] [--trust MODULE ...]``."""
    ap = argparse.ArgumentParser(
        description="""\
Draw a run folder's figures from its trajectory: figures/*.png and *.pdf and
TensorBoard's images, batch element 0, as the run itself draws them. For the
jobs of a multirun (which write no figures unless figures=true), runs with
figures=false, or again at another width.""",
        epilog="example: %(prog)s multirun/DATE/TIME --width 3.5",
        formatter_class=_formatter,
    )
    ap.add_argument(
        "runs",
        nargs="+",
        metavar="RUN",
        help="run folders (outputs/DATE/TIME), or a sweep's folder: every job in it",
    )
    ap.add_argument(
        "--width",
        type=float,
        default=None,
        metavar="INCHES",
        help="the figures' printed width, 2 to 20 (default: the run's plots.width)",
    )
    ap.add_argument(
        "--trust",
        nargs="+",
        default=[],
        metavar="MODULE",
        help="modules of your own whose classes the runs' configs may name (as trust=)",
    )
    ap.add_argument(
        "--look", default=None, help=argparse.SUPPRESS
    )  # a run's own background drawing
    return ap


def summarize_parser() -> argparse.ArgumentParser:
    """``drcc-summarize SWEEP_DIR [--group-by KEY ...]``."""
    ap = argparse.ArgumentParser(
        description="""\
Summarise a Hydra multirun: one row per job (overrides, final metrics,
diverged); writes summary.csv, and summary.md with figures. Jobs that did not
complete (failed, interrupted, running, damaged) are listed by folder, and the
exit status is then 1.""",
        epilog="example: %(prog)s multirun/DATE/TIME --group-by learning.alpha",
        formatter_class=_formatter,
    )
    ap.add_argument(
        "sweep_dir", type=Path, metavar="SWEEP_DIR", help="the sweep folder (hydra.sweep.dir)"
    )
    ap.add_argument(
        "--group-by",
        nargs="+",
        metavar="KEY",
        default=None,
        help="also one row per value of these swept keys: mean ± std (sample, ddof=1) and n of each "
        "metric over the other keys (e.g. over seeds); writes summary_grouped.csv",
    )
    ap.add_argument(
        "--width",
        type=float,
        default=7.0,
        metavar="INCHES",
        help="the figures' printed width, 2 to 20 (3.5: a journal's single column; as plots.width)",
    )
    ap.add_argument(
        "--no-titles",
        action="store_true",
        help="no title above the figures (as plots.titles=false)",
    )
    return ap


def reproduce_parser() -> argparse.ArgumentParser:
    """``drcc-reproduce --out DIR [--quick]`` (:func:`drcc_torch.studies.paper.main`)."""
    ap = argparse.ArgumentParser(
        description="""\
Reproduce the paper's simulation (Sec. IV) and study where its method breaks:
writes DIR/REPORT.md (every number in it computed by this run) and its
figures. The full study takes minutes.""",
        epilog="example: %(prog)s --out paper_report",
        formatter_class=_formatter,
    )
    ap.add_argument("--out", type=Path, metavar="DIR", required=True, help="the report's folder")
    ap.add_argument(
        "--quick", action="store_true", help="short horizons and small batches (for tests)"
    )
    return ap
