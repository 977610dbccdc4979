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
from contextvars import ContextVar

from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode

__all__ = ["in_multirun", "multirun_job", "report", "quiet_console", "NoJobLines"]

#: the logger name a job's report carries in its train.log
REPORT_LOGGER = "drcc_torch.report"


#: whether the code running now is a job of a Hydra multirun: set by the task function and the batched
#: launcher for the job's run (:func:`multirun_job`), not read from Hydra's global config, which outlives its
#: multirun in a process that goes on (tests, a notebook)
_JOB_OF_MULTIRUN: ContextVar[bool] = ContextVar("drcc_job_of_multirun", default=False)


@contextlib.contextmanager
def multirun_job(active: bool | None = None) -> Iterator[None]:
    """The block runs a multirun's job where ``active`` (``None``: as Hydra's current mode says)."""
    if active is None:
        active = HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN
    token = _JOB_OF_MULTIRUN.set(bool(active))
    try:
        yield
    finally:
        _JOB_OF_MULTIRUN.reset(token)


def in_multirun() -> bool:
    """Whether a job of a Hydra multirun runs now (inside :func:`multirun_job`)."""
    return _JOB_OF_MULTIRUN.get()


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


class NoJobLines(logging.Filter):
    """Keeps the line Hydra's basic and joblib launchers log for every job they launch (``#N : overrides``)
    off the console of a multirun (a hundred jobs, a hundred lines); each job's folder name says the same, and
    the sweep's summary lists them. Installed on the console handlers of ``hydra.hydra_logging`` and
    ``hydra.job_logging`` by ``conf/config.yaml``."""

    def filter(self, record: logging.LogRecord) -> bool:
        # Hydra's own launchers (the package's batched launcher lists its groups itself)
        launcher = record.name.startswith(("hydra._internal.core_plugins", "hydra_plugins.hydra_"))
        return not (launcher and str(record.msg).lstrip().startswith("#"))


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
