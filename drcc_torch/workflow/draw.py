"""A run folder's figures, drawn from what the folder holds: ``figures/*.png`` and ``*.pdf`` and TensorBoard's
images of them, the five figures of :func:`~drcc_torch.workflow.plots.draw_run` for batch element 0.

A run draws them after its results are written (:func:`~drcc_torch.workflow.train.finish_run`): in its own
process, or, with ``plots.background`` (``auto``: when the run prints to a terminal), in a process of their
own that :func:`in_background` starts, so that the command returns once the results are written and the
figures follow a few seconds later. While that process draws, ``figures/.drawing`` exists
(:func:`wait_for_figures`). ``drcc-plot RUN ...`` (:mod:`~drcc_torch.workflow.plot_command`) draws them for
folders that have none (a multirun's jobs, ``figures=false``) or again at another ``--width``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import TypedDict

from drcc_torch.workflow.io import read_trajectory, write_atomic

__all__ = [
    "DRAWING",
    "Look",
    "draw_images",
    "write_figures",
    "draw_folder",
    "in_background",
    "wait_for_figures",
]

#: present in a run folder's ``figures/`` while a background process draws them
DRAWING = ".drawing"


class Look(TypedDict):
    """What the figures of one run need besides its trajectory, as plain JSON: ``basis`` (the critic's
    parameter names, or ``None``), ``units`` (the state's and input's units, or ``None`` each), ``width``
    (inches), ``titles``, ``t_final`` (where TensorBoard shows them) and ``tensorboard`` (whether the run's
    folder holds TensorBoard events that get the images too)."""

    basis: list[str] | None
    units: tuple
    width: float
    titles: bool
    t_final: float
    tensorboard: bool


def write_figures(out_dir: Path, images: dict) -> str | None:
    """Writes ``images`` (``name ->`` :class:`~drcc_torch.workflow.plots.Drawn`) as ``figures/NAME.png`` and
    ``.pdf``, each atomically; returns what was not written (a full disk), else ``None``."""
    fig_dir = Path(out_dir) / "figures"
    try:
        if images:
            fig_dir.mkdir(exist_ok=True)
        for (
            name,
            drawn,
        ) in images.items():  # the PNG for the folder and TensorBoard, the PDF for a paper
            write_atomic(fig_dir / f"{name}.png", lambda tmp, data=drawn.png: tmp.write_bytes(data))
            write_atomic(fig_dir / f"{name}.pdf", lambda tmp, data=drawn.pdf: tmp.write_bytes(data))
    except OSError as exc:  # the results, trajectory and checkpoint are written already
        return f"figures not written ({exc.strerror or type(exc).__name__})"
    return None


def draw_images(out_dir: Path, look: Look) -> dict:
    """The figures of the run in ``out_dir``, drawn from its trajectory (``name ->``
    :class:`~drcc_torch.workflow.plots.Drawn`)."""
    from drcc_torch.workflow.plots import draw_run  # matplotlib: where figures are drawn

    units = tuple(tuple(u) if u is not None else None for u in look["units"])
    return draw_run(
        read_trajectory(out_dir), look["basis"], units, float(look["width"]), bool(look["titles"])
    )


def draw_folder(out_dir: Path, look: Look) -> str | None:
    """Draws the figures of the run in ``out_dir`` (:func:`draw_images`), writes them (:func:`write_figures`)
    and, where ``look["tensorboard"]``, adds them to the folder's TensorBoard events; returns what was not
    written."""
    images = draw_images(out_dir, look)
    unwritten = write_figures(out_dir, images)
    if look.get("tensorboard"):
        from drcc_torch.workflow.loggers import FigureWriter

        with FigureWriter(out_dir) as writer:
            writer.figures(images, float(look["t_final"]))
    return unwritten


def in_background(out_dir: Path, look: Look) -> subprocess.Popen:
    """Starts a process that draws the run's figures (:func:`draw_folder`) and returns at once; while it draws,
    ``figures/.drawing`` holds its pid, and its messages go to ``figures/drawing.log`` (removed where it had
    none). It runs in a session of its own, so that the terminal's Ctrl-C after the command returned does not
    stop it."""
    fig_dir = Path(out_dir) / "figures"
    fig_dir.mkdir(exist_ok=True)
    marker = fig_dir / DRAWING
    marker.write_text("")  # before the process starts: a waiter never misses it
    with open(fig_dir / "drawing.log", "w") as log:  # the process holds its own copy
        child = subprocess.Popen(
            [sys.executable, "-m", "drcc_torch.workflow.plot_command", "--look", json.dumps(look)]
            + [str(out_dir)],
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            env={**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)},
        )
    marker.write_text(str(child.pid))
    return child


def _alive(pid: int) -> bool:
    if os.name == "nt":  # os.kill(pid, 0) would end the process there: not checked
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's
        return True
    try:  # a child of this process that ended is a zombie until it is waited for
        return os.waitpid(pid, os.WNOHANG) == (0, 0)
    except ChildProcessError:  # not this process's child
        return True


def wait_for_figures(out_dir: str | Path, timeout: float = 120.0) -> bool:
    """Waits until no background process draws the figures of ``out_dir`` (``figures/.drawing`` gone); whether
    they were drawn within ``timeout`` seconds (``False`` also where the process ended without finishing: killed,
    or a machine restarted)."""
    marker = Path(out_dir) / "figures" / DRAWING
    end = time.monotonic() + timeout
    while marker.exists():
        try:
            pid = int(marker.read_text() or 0)
        except (OSError, ValueError):  # removed, or being written, just now
            pid = 0
        if pid and not _alive(pid) and marker.exists():
            return False
        if time.monotonic() > end:
            return False
        time.sleep(0.05)
    return True
