"""The life of a run around its loop, written once for a single run, a batched group of jobs and the Python
API: claim the folder, say ``running``, feed the loggers and the progress bar, bring every folder up to date
every ``checkpoint.every`` simulated seconds, stop at the next recorded step on SIGINT or SIGTERM with every
folder checkpointed ``interrupted``, and mark every folder ``failed`` (or ``interrupted``) when anything breaks.

A run writes into one or more folders (:class:`Share`: a single run has one, a batched group one per job), each
holding its rows of the batch. What a run does once it reached its end (files, figures, table) is
:func:`~drcc_torch.workflow.train.finish_run`, called by the caller for each folder.
"""

from __future__ import annotations

import fcntl
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from drcc_torch.errors import ConfigError
from drcc_torch.sim.baselines import run_baselines
from drcc_torch.sim.engine.base import request_stop
from drcc_torch.sim.experiment import Experiment
from drcc_torch.sim.rollout import Rollout
from drcc_torch.sim.state import RunState, take
from drcc_torch.workflow.io import TrajectoryChunks, write_run, write_status
from drcc_torch.workflow.progress import ProgressBar

__all__ = [
    "Share",
    "run_shares",
    "claim_folder",
    "held_refusal",
    "link_refusal",
    "held",
    "in_use_refusal",
    "LOCK",
    "failures_marked",
    "mark_status",
    "Interrupted",
    "StopSignals",
    "checkpoint_control",
]

log = logging.getLogger("drcc_torch.train")


class Interrupted(Exception):
    """A run stopped by a signal after writing its checkpoint; ``exit_code`` is ``128 + signal``; ``chained``: the
    handler the signal had before the run, where it was a function (a launcher's requeue, submitit's)."""

    def __init__(self, signum: int, message: str, chained: Callable | None = None) -> None:
        super().__init__(message)
        self.signum = signum
        self.exit_code = 128 + signum
        self.chained = chained

    def hand_over(self) -> None:
        """Calls the handler the signal had before the run (which may requeue the job and exit)."""
        if self.chained is not None:
            self.chained(self.signum, None)


def _main_thread() -> bool:
    """Signal handlers can be set from the main thread only."""
    return threading.current_thread() is threading.main_thread()


class StopSignals:
    """SIGINT and SIGTERM (and SIGUSR2 where a launcher such as submitit handles it) set a flag that the
    run reads at its next recorded step; the previous handlers come back on exit."""

    NAMES = ("SIGINT", "SIGTERM", "SIGUSR2")

    def __init__(self) -> None:
        self.received: int | None = None
        self.previous: dict[int, object] = {}

    def __enter__(self) -> "StopSignals":
        if _main_thread():
            for name in self.NAMES:
                sig = getattr(signal, name, None)
                if sig is None:
                    continue
                prev = signal.getsignal(sig)
                if name == "SIGUSR2" and not callable(prev):
                    continue  # only where someone (submitit) listens for it
                self.previous[sig] = prev
                signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, frame: object) -> None:
        if self.received is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt  # a second Ctrl-C: stop now
        self.received = signum
        request_stop()  # a segment compiling (minutes) stops at once, not at the next recorded point

    def chained(self) -> object | None:
        """The handler the received signal had before the run (submitit's requeue), if it is a function."""
        prev = self.previous.get(self.received) if self.received is not None else None
        return prev if callable(prev) and prev not in (signal.default_int_handler,) else None

    def __exit__(self, *exc: object) -> None:
        for sig, prev in self.previous.items():
            signal.signal(sig, prev)
        request_stop(False)


def checkpoint_control(
    signals: StopSignals, every: float | None
) -> Callable[[int, float], str | None]:
    """A run's ``control`` (:func:`~drcc_torch.sim.rollout.simulate`): ``stop`` once a signal came, ``snapshot``
    every ``every`` simulated seconds (``None``: never)."""
    due = [every] if every else None

    def control(k: int, t: float) -> str | None:
        if signals.received is not None:
            return "stop"
        if due is not None and t >= due[0] - 1e-9:
            while due[0] <= t + 1e-9:
                due[0] += every
            return "snapshot"
        return None

    return control


def held_refusal(out_dir: Path) -> ConfigError | None:
    """The refusal of a folder that holds a run (``status.json``, ``results.json`` or ``checkpoint.pt``), or
    ``None`` for one that holds none."""
    held = [f for f in ("status.json", "results.json", "checkpoint.pt") if (out_dir / f).exists()]
    if not held:
        return None
    return ConfigError(
        "hydra.run.dir",
        f"{out_dir} already holds a run ({held[0]}); choose another folder or pass overwrite=true",
    )


#: the subfolders of a run folder a run writes into (beside the folder itself)
WRITTEN_SUBFOLDERS = (".hydra", "figures", "trajectory")


def link_refusal(out_dir: Path) -> ConfigError | None:
    """The refusal of a run folder that is, or holds, a symbolic link where a run writes (the folder, its
    files, ``.hydra/``, ``figures/`` and ``trajectory/`` and theirs): a write there would land wherever the link points."""
    places = [out_dir]
    for sub in ("", *WRITTEN_SUBFOLDERS):
        folder = out_dir / sub
        if folder.is_dir() and not folder.is_symlink():
            places += list(folder.iterdir())
    linked = [p for p in places if p.is_symlink()]
    if not linked:
        return None
    return ConfigError(
        "hydra.run.dir",
        f"{linked[0]} is a symbolic link: a run writes into this folder and would follow it; remove it",
    )


def folder_refusal(out_dir: Path, overwrite: bool, resume_auto: bool) -> ConfigError | None:
    """Why a run may not write into ``out_dir``, decided before anything (Hydra's ``.hydra/``) is written there,
    else ``None``: a link where a run writes, another process holding it (whatever the options), or another run
    in it unless ``overwrite`` or ``resume_auto`` (which continues or ends that run itself)."""
    if os.path.lexists(out_dir):
        for refusal in (link_refusal(out_dir), in_use_refusal(out_dir)):
            if refusal is not None:
                return refusal
    return None if overwrite or resume_auto else held_refusal(out_dir)


def claim_folder(out_dir: Path, overwrite: bool) -> None:
    """Inside :func:`held` (which refuses a folder holding a link): refuses a folder that holds a run
    (:func:`held_refusal`) unless ``overwrite``; creates ``status.json`` exclusively, so two runs started into
    one folder cannot both own it."""
    out_dir.mkdir(parents=True, exist_ok=True)
    refusal = held_refusal(out_dir)
    if refusal is not None and not overwrite:
        raise refusal
    if refusal is None:
        try:
            os.close(os.open(out_dir / "status.json", os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        except FileExistsError:  # another run claimed it just now
            raise held_refusal(out_dir) from None


#: the file in a run folder that a run holds locked while it writes into the folder (:func:`held`)
LOCK = ".lock"


def _in_use(out_dir: Path) -> ConfigError:
    return ConfigError(
        "hydra.run.dir",
        f"{out_dir} is in use by another run (it holds {LOCK} locked); wait for it to end or choose "
        "another folder",
    )


def _remove_orphans(out_dir: Path) -> None:
    """Removes the temporary files (``.NAME.XXXXXXXX.tmp``, :func:`~drcc_torch.workflow.io.write_atomic`) that a
    killed writer left in ``out_dir`` and its subfolders: with the folder held, no other writer has one open."""
    for folder in (out_dir, *(out_dir / sub for sub in WRITTEN_SUBFOLDERS)):
        if not folder.is_dir() or folder.is_symlink():
            continue
        for path in folder.glob(".*.tmp"):
            try:
                path.unlink()
            except OSError:
                pass


def in_use_refusal(out_dir: Path) -> ConfigError | None:
    """The refusal of a folder another process holds (:func:`held`), found without taking it; ``None`` where it
    is free (a check before Hydra writes into the folder; :func:`held` decides)."""
    path = out_dir / LOCK
    if not path.is_file() or path.is_symlink():
        return None
    fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return _in_use(out_dir)
    finally:
        os.close(fd)  # (closing releases a lock this probe took)
    return None


@contextmanager
def held(out_dir: Path) -> Iterator[None]:
    """Holds an exclusive lock (``flock``) on ``out_dir``'s :data:`LOCK` file while the body runs (the folder
    is made where missing); a :class:`ConfigError` at once where another process holds it. The lock goes with
    the process, so a killed run leaves none behind. Once held, the temporary files killed writers left are
    removed; a folder made here that holds nothing else when the body ends (a run refused before it wrote) is
    removed again."""
    links = link_refusal(out_dir) if os.path.lexists(out_dir) else None
    if links is not None:
        raise links
    made = not out_dir.exists()
    out_dir.mkdir(parents=True, exist_ok=True)
    fd = os.open(out_dir / LOCK, os.O_CREAT | os.O_RDWR | os.O_NOFOLLOW, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise _in_use(out_dir) from None
    _remove_orphans(out_dir)
    try:
        yield
    finally:
        if made and {p.name for p in out_dir.iterdir()} == {
            LOCK
        }:  # refused before it wrote: no folder left
            (out_dir / LOCK).unlink(missing_ok=True)
            out_dir.rmdir()
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


def mark_status(out_dir: Path, status: str, reason: str, t_final: float) -> None:
    """``status.json`` after a failure, as far as the disk still allows."""
    try:
        write_status(out_dir, status, reason=reason[:500], t_final=t_final)
    except OSError:
        pass


@contextmanager
def failures_marked(out_dirs: Sequence[Path], t_final: float, where: str = "") -> Iterator[None]:
    """Marks every folder ``failed`` (a second Ctrl-C: ``interrupted``, a periodic checkpoint may remain) when the
    body raises, naming the error (``where``: appended, e.g. `` (in a batched group)``); re-raises. A run that was
    :class:`Interrupted` has said so in its folders: the signal goes on to the handler it had before the run (a
    launcher's requeue, which may exit: the folders stay ``interrupted``), then the exception."""
    try:
        yield
    except Interrupted as stop:
        stop.hand_over()
        raise
    except KeyboardInterrupt:
        for out_dir in out_dirs:
            mark_status(out_dir, "interrupted", f"SIGINT twice: stopped at once{where}", t_final)
        raise
    except BaseException as exc:
        for out_dir in out_dirs:
            mark_status(out_dir, "failed", f"{type(exc).__name__}: {exc}{where}", t_final)
        raise


@dataclass
class Share:
    """One folder's part of a run: its rows of the batch, the experiment it is written as, its logger
    (:class:`~drcc_torch.workflow.loggers.Logger`), the trajectory it continues (``resume=``; ``None``: none) and
    whether the folder is the one continued (``resume=auto``); its trajectory writer, which each write of the
    folder adds to (:class:`~drcc_torch.workflow.io.TrajectoryChunks`)."""

    out_dir: Path
    experiment: Experiment
    rows: slice
    logger: object
    previous: dict | None = None
    in_place: bool = False
    chunks: TrajectoryChunks = field(init=False)

    def __post_init__(self) -> None:
        self.chunks = TrajectoryChunks(self.out_dir, self.previous, self.in_place)


def run_shares(
    experiment: Experiment,
    shares: Sequence[Share],
    every: float | None,
    progress: ProgressBar,
    start: RunState | None = None,
    history: dict | None = None,
    where: str = "",
) -> Rollout:
    """Runs ``experiment`` (the shares' rows side by side) from ``start`` (``None``: its initial state): each
    share's logger fed at every recorded point, every folder written (``running``) every ``every`` simulated
    seconds, and on SIGINT or SIGTERM every folder written ``interrupted`` at the next recorded point, then the
    :class:`Interrupted` (run it inside :func:`failures_marked`, which hands the signal over). The caller finishes each
    folder from the rollout returned (``rollout.select(share.rows)``); ``where`` is added to the folders' reasons."""
    settings = experiment.settings
    t_final = settings.num_steps * settings.dt
    whole = len(shares) == 1 and shares[0].rows == slice(0, experiment.batch_size)

    def on_log(k: int, t: float, y: tuple, s) -> None:
        progress(k, t, y, s)
        for share in shares:
            if whole:
                share.logger(k, t, y, s)
            else:
                share.logger(k, t, *take((y, s), share.rows))

    def write_all(rollout: Rollout, status: str, reason: str) -> None:
        for share in shares:
            part = rollout if whole else rollout.select(share.rows)
            write_run(
                share.out_dir, share.experiment, part, share.chunks, status=status, reason=reason
            )

    spent = [0, 0.0]  # periodic checkpoints written, seconds spent writing them

    def snapshot(partial: Rollout) -> None:
        began = time.perf_counter()
        write_all(partial, "running", f"periodic checkpoint{where}")
        spent[0], spent[1] = spent[0] + 1, spent[1] + time.perf_counter() - began

    stopped = None
    try:
        with StopSignals() as signals:
            rollout = experiment.run(
                on_log=on_log,
                start=start,
                history=history,
                control=checkpoint_control(signals, every),
                on_snapshot=snapshot,
            )
            # what the periodic checkpoints cost (part of wall_time_s)
            rollout.stats.update(checkpoints=spent[0], checkpoints_s=spent[1])
            progress.close()
            if rollout.stats["stopped"]:
                name, t = signal.Signals(signals.received).name, float(rollout.t[-1])
                write_all(rollout, "interrupted", f"{name} at t = {t:g} s of {t_final:g}{where}")
                for share in shares:
                    share.logger.close()
                if len(shares) == 1:
                    said = f"checkpoint in {shares[0].out_dir}\ncontinue with: drcc-train resume={shares[0].out_dir}"
                else:
                    said = "every job's folder checkpointed\ncontinue a job with: drcc-train resume=ITS_FOLDER"
                print(
                    f"interrupted by {name} at t = {t:g} s of {t_final:g}; {said}", file=sys.stderr
                )
                stopped = (signals.received, name, signals.chained())
    finally:
        progress.close()
    if (
        stopped is not None
    ):  # the folders say interrupted; :func:`failures_marked` hands the signal over
        signum, name, chained = stopped
        raise Interrupted(signum, f"interrupted by {name}", chained)
    names = settings.baselines if experiment.field.learning.learns else ()
    if names:
        began = time.perf_counter()
        # a continued run's points so far: learned_mean averages over them too
        earlier = shares[0].previous if len(shares) == 1 else None
        rollout.baselines = run_baselines(experiment, rollout, names, earlier)
        log.info(
            f"baselines {', '.join(names)}: the same scenarios frozen, in "
            f"{time.perf_counter() - began:.1f} s{where}"
        )
    return rollout
