"""Where a run's own report goes. A single run prints it (the end-of-run table, its notes and warnings) and logs
its progress to the console and ``train.log``; in a multirun each job writes all of it to its own
``train.log`` only, so that the console holds the sweep's lines — its launch, the groups' progress, the
folders written, and at its end the summary (:mod:`~drcc_torch.workflow.sweep`) — and stays short for any
number of jobs. A job's warnings still reach the console."""

from __future__ import annotations

import contextlib
import logging
import sys
from collections.abc import Iterator

from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode

__all__ = ["in_multirun", "report", "quiet_console"]

#: the logger name a job's report carries in its train.log
REPORT_LOGGER = "drcc_torch.report"


def in_multirun() -> bool:
    """Whether this process runs a job of a Hydra multirun."""
    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN


class _JobFilesOnly(logging.Filter):
    """Keeps the package's records below WARNING off a console handler."""

    def filter(self, record: logging.LogRecord) -> bool:
        return record.levelno >= logging.WARNING or not record.name.startswith("drcc_torch")


@contextlib.contextmanager
def quiet_console() -> Iterator[None]:
    """In a multirun, while the block runs (one job's run), the package's log records below WARNING go to the
    job's log files only: a filter on the console handlers of Hydra's job logging, removed afterwards."""
    handlers = (
        [h for h in logging.getLogger().handlers if not isinstance(h, logging.FileHandler)]
        if in_multirun()
        else []
    )
    quiet = _JobFilesOnly()
    for handler in handlers:
        handler.addFilter(quiet)
    try:
        yield
    finally:
        for handler in handlers:
            handler.removeFilter(quiet)


def report(text: str, err: bool = False) -> None:
    """``text`` printed (to stderr where ``err``), or in a multirun written to the job's log files only (the
    file handlers of Hydra's job logging, which write ``train.log``)."""
    if not in_multirun():
        print(text, file=sys.stderr if err else sys.stdout)
        return
    level = logging.WARNING if err else logging.INFO
    record = logging.LogRecord(REPORT_LOGGER, level, __file__, 0, text, None, None)
    for handler in logging.getLogger().handlers:
        if isinstance(handler, logging.FileHandler) and level >= handler.level:
            handler.handle(record)
