"""Progress over simulated time: a one-line bar on a terminal, log lines elsewhere.

On a terminal (a single run) the bar is redrawn in place, never wider than the terminal: percentage,
simulated time, rate (simulated seconds per wall second), ETA and the current worst consensus error.
Where stderr is not a terminal (SLURM, nohup, a pipe) or jobs run side by side (a multirun), a line is
logged every 10 % of the run through the ``drcc_torch`` logger, which Hydra's job logging writes to the
console (stdout) and the job's ``train.log``, labelled with the job's overrides.
"""

from __future__ import annotations

import logging
import shutil
import sys
import time
from typing import TextIO

import torch

from drcc_torch.sim.field import Signals

__all__ = ["ProgressBar", "LOG_EVERY"]

#: in log-line mode, a line at every this share of the run
LOG_EVERY = 0.1

log = logging.getLogger("drcc_torch.progress")


def _clock(seconds: float) -> str:
    """``4.2s``, ``3m07s``, ``2h05m``; ``?`` before the rate is known."""
    if not seconds < float("inf"):
        return "?"
    seconds = max(0.0, seconds)
    if seconds < 60:
        return f"{seconds:4.1f}s"
    minutes, s = divmod(int(seconds + 0.5), 60)
    return f"{minutes}m{s:02d}s" if minutes < 60 else f"{minutes // 60}h{minutes % 60:02d}m"


class ProgressBar:
    """``bar(step, t, y, signals)`` at each recorded step; ``close()`` at the end.

    Args:
        t_final: the run's end; start: where it starts (a resumed run); enabled: ``progress``;
        stream: where the bar is drawn (stderr); interval: the least wall time between redraws;
        lines: log lines instead of a bar (default: when ``stream`` is not a terminal); label: the job's
        name in log lines (its overrides under a multirun).
    """

    def __init__(
        self,
        t_final: float,
        enabled: bool = True,
        stream: TextIO | None = None,
        interval: float = 0.2,
        lines: bool | None = None,
        label: str = "",
        start: float = 0.0,
    ) -> None:
        self.stream = stream or sys.stderr
        tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.enabled = enabled
        self.lines = (not tty) if lines is None else lines
        self.t_final, self.start, self.interval, self.label = t_final, start, interval, label
        self._last = 0.0
        self._wall0 = time.perf_counter()
        self._next_share = LOG_EVERY
        self._drawn = False

    def _numbers(self, t: float, signals: Signals) -> tuple[float, float, float, float]:
        """Share done, simulated seconds per wall second, seconds left, worst ‖E_i‖."""
        span = max(self.t_final - self.start, 1e-300)
        share = min(1.0, max(0.0, (t - self.start) / span))
        wall = time.perf_counter() - self._wall0
        rate = (t - self.start) / wall if wall > 0 else 0.0
        left = (self.t_final - t) / rate if rate > 0 else float("inf")
        worst = float(torch.linalg.vector_norm(signals.error, dim=-1).amax())
        return share, rate, left, worst

    def __call__(self, step: int, t: float, y: tuple, signals: Signals) -> None:
        if not self.enabled:
            return
        if self.lines:
            share = (t - self.start) / max(self.t_final - self.start, 1e-300)
            if share + 1e-12 < self._next_share:
                return
            while self._next_share <= share + 1e-12:
                self._next_share += LOG_EVERY
            done, rate, left, worst = self._numbers(t, signals)
            who = f"[{self.label}] " if self.label else ""
            log.info(
                f"{who}{100 * done:3.0f}%  t = {t:.4g}/{self.t_final:.4g} s  {rate:.3g} sim-s/s  "
                f"ETA {_clock(left)}  worst |E_i| = {worst:.3e}"
            )
            return
        now = time.perf_counter()
        if now - self._last < self.interval and t < self.t_final:
            return
        self._last = now
        done, rate, left, worst = self._numbers(t, signals)
        width = shutil.get_terminal_size((80, 24)).columns - 1  # the last column would wrap
        end = f"{self.t_final:.6g}"
        tail = (
            f" {100 * done:3.0f}% {t:>{len(end) + 3}.2f}/{end}s {rate:6.3g}x ETA {_clock(left):>6}"
            f" |E|max {worst:.2e}"
        )  # fixed widths: the bar does not jitter
        cells = max(0, min(30, width - len(tail) - 2))
        bar = f"[{'#' * int(cells * done):<{cells}}]" if cells >= 5 else ""
        text = (bar + tail)[:width]
        self.stream.write("\r" + text.ljust(width))
        self.stream.flush()
        self._drawn = True

    def close(self) -> None:
        """Ends the bar's line (once: a second call writes nothing)."""
        if self.enabled and self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False
