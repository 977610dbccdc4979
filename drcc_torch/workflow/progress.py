"""A one-line progress bar over simulated time, showing the current worst consensus error."""

from __future__ import annotations

import sys
import time
from typing import TextIO

import torch

from drcc_torch.sim.field import Signals

__all__ = ["ProgressBar"]


class ProgressBar:
    """Redraws at most every ``interval`` seconds; silent when disabled or ``stream`` is not a terminal."""

    def __init__(self, t_final: float, enabled: bool = True, stream: TextIO | None = None, interval: float = 0.2) -> None:
        self.stream = stream or sys.stderr
        self.enabled = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t_final = t_final
        self.interval = interval
        self._last = 0.0
        self._start = time.perf_counter()

    def __call__(self, step: int, t: float, y: tuple, signals: Signals) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self._last < self.interval and t < self.t_final:
            return
        self._last = now
        worst = float(torch.linalg.vector_norm(signals.error, dim=-1).amax())
        frac = min(1.0, t / self.t_final) if self.t_final > 0 else 1.0
        bar = "#" * int(30 * frac)
        self.stream.write(
            f"\r[{bar:<30}] t = {t:7.2f}/{self.t_final:.2f} s  worst ‖E_i‖ = {float(worst):.3e}  ({now - self._start:5.1f} s)"
        )
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()
