"""The console scripts ``drcc-evaluate``, ``drcc-summarize``, ``drcc-plot`` and ``drcc-reproduce`` (``[project.scripts]``):
each reads its command line first (:mod:`drcc_torch.workflow.usage`), so that ``--help`` and a usage error are
answered at once, without importing torch, and then runs the command, which reads the same line again.

    drcc-evaluate ...   = python scripts/evaluate.py ...          (drcc_torch.workflow.cli.evaluate_main)
    drcc-summarize DIR  = python scripts/summarize.py DIR         (drcc_torch.workflow.cli.summarize_main)
    drcc-reproduce ...  = python scripts/reproduce_paper.py ...   (drcc_torch.studies.paper.main)
    drcc-plot RUN ...   = python -m drcc_torch.workflow.plot_command RUN

``drcc-train`` is :func:`drcc_torch.workflow.cli.train_main`: its help is Hydra's, which composes the config.
"""

from __future__ import annotations

import sys

from drcc_torch.workflow.usage import (
    evaluate_parser,
    plot_parser,
    reproduce_parser,
    summarize_parser,
)

__all__ = ["evaluate", "summarize", "plot", "reproduce"]


def evaluate(argv: list[str] | None = None) -> None:
    """``drcc-evaluate run_dir=DIR [element=K] [out=FILE] [KEY=VALUE ...]``."""
    evaluate_parser().parse_args(argv)
    from drcc_torch.workflow.cli import evaluate_main

    evaluate_main(argv)


def summarize(argv: list[str] | None = None) -> None:
    """``drcc-summarize SWEEP_DIR [--group-by KEY ...]``."""
    summarize_parser().parse_args(argv)
    from drcc_torch.workflow.cli import summarize_main

    summarize_main(argv)


def plot(argv: list[str] | None = None) -> None:
    """``drcc-plot RUN ... [--width INCHES]``."""
    plot_parser().parse_args(argv)
    from drcc_torch.workflow.plot_command import main

    sys.exit(main(argv))


def reproduce(argv: list[str] | None = None) -> None:
    """``drcc-reproduce --out DIR [--quick]``."""
    reproduce_parser().parse_args(argv)
    from drcc_torch.studies.paper import main

    main(argv)
