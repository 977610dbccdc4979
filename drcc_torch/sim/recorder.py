"""The recorded trajectory of a run (a run folder's ``trajectory/``, DESIGN §6), written in place as the run goes.

Buffers are state-first (``(T, n, N, B)``, ``(T, N, B)``, …) so that each recorded point is a handful of
copies into preallocated memory, the same layout the loop computes in; :meth:`Recorder.trajectory` turns
them to the public ``(T, B, N, …)`` once, at the end.
"""

from __future__ import annotations

from collections.abc import Callable

import torch

from drcc_torch.models.layout import flip, join
from drcc_torch.sim.field import Signals

__all__ = ["Recorder", "TRAJECTORY_KEYS", "ADDED_KEYS", "ROWS", "put"]

TRAJECTORY_KEYS = ("t", "x", "x0", "error", "u", "params", "residual", "uncertainty", "bound")
#: keys that runs written by earlier versions lack (read as NaN): ``bound``, the uncertainty's bound Π̄_i(x_i)
ADDED_KEYS = ("bound",)

OnLog = Callable[[int, float, tuple[torch.Tensor, ...], Signals], None]


#: the rows a recorded point writes: the trajectory's arrays less ``t``
ROWS = TRAJECTORY_KEYS[1:]


def put(rows: dict[str, torch.Tensor], i: int | torch.Tensor, y: tuple, sig: Signals) -> None:
    """The point ``(y, sig)`` (state-first) into row ``i`` of each of ``rows`` (``(T, …)`` buffers), in place;
    ``i`` a number eagerly or a 0-d tensor inside a compiled segment (:meth:`~drcc_torch.sim.stepper.Stepper.segment`)."""
    index = (i.view(1) if torch.is_tensor(i) else torch.tensor([i], device=rows["x"].device),)
    values = {
        "x": y[0],
        "params": y[1],
        "error": sig.error,
        "u": sig.u,
        "x0": sig.x0,
        "residual": sig.residual,
        "uncertainty": sig.uncertainty,
        "bound": sig.bound,
    }
    for name, v in values.items():
        dst = rows[name]
        row = v if torch.is_tensor(v) else join(v, dst[0, 0])
        dst.index_put_(index, row.expand(dst.shape[1:]).unsqueeze(0))


class Recorder:
    """``recorder(k, t, y, signals)`` at each recorded step (state-first ``y`` and signals).

    Args:
        size: the number of points to record; shape: ``(B, N)``; dims: ``(n, m, p)``; like: a state tensor
        (dtype, device); spare: rows past ``size`` that a segment may write into (:meth:`window`);
        on_log: called at every point with ``(k, t, (x, θ), signals)`` in public layout (views of the buffers).
    """

    def __init__(
        self,
        size: int,
        shape: tuple[int, int],
        dims: tuple[int, int, int],
        like: torch.Tensor,
        on_log: OnLog | None = None,
        spare: int = 0,
    ) -> None:
        (B, N), (n, m, p) = shape, dims
        rows = size + spare
        self.t = like.new_empty(rows)
        self.buffers = {
            "x": like.new_empty(rows, n, N, B),
            "x0": like.new_empty(rows, n, B),
            "error": like.new_empty(rows, n, N, B),
            "u": like.new_empty(rows, m, N, B),
            "params": like.new_empty(rows, p, N, B),
            "residual": like.new_empty(rows, N, B),
            "uncertainty": like.new_empty(rows, N, B),
            "bound": like.new_empty(rows, N, B),
        }
        self.on_log = on_log
        self.count = 0

    def __call__(self, k: int, t: float, y: tuple, sig: Signals) -> None:
        put(self.buffers, self.count, y, sig)
        self.wrote(k, t)

    def window(self, length: int) -> dict[str, torch.Tensor]:
        """The next ``length`` rows of every buffer (views, the same shapes and strides at every call): where
        a compiled segment writes its points, :meth:`wrote` then counting each."""
        return {name: b[self.count : self.count + length] for name, b in self.buffers.items()}

    def wrote(self, k: int, t: float) -> None:
        """The row at :attr:`count` holds the point of step ``k`` (time ``t``): counted, and passed to ``on_log``."""
        i, b = self.count, self.buffers
        self.t[i] = t
        if self.on_log is not None:
            public_y = (flip(b["x"][i]), flip(b["params"][i]))
            public_sig = Signals(
                *(
                    flip(b[name][i])
                    for name in ("x0", "error", "u", "residual", "uncertainty", "bound")
                )
            )
            self.on_log(k, t, public_y, public_sig)
        self.count += 1

    def trajectory(self) -> dict[str, torch.Tensor]:
        """The recorded points, public: ``t (T,)``, ``x (T, B, N, n)``, ``x0 (T, B, n)``, … — views of the
        buffers in the public order (no copy: at large batches a copy of the whole trajectory costs as much
        as several steps; ``.contiguous()`` where a consumer needs it)."""
        out = {"t": self.t[: self.count]}
        for name, v in self.buffers.items():
            out[name] = v[: self.count].permute(0, *range(v.ndim - 1, 0, -1))
        return out
