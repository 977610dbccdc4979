"""The recorded trajectory of a run (DESIGN §6's ``trajectory.npz``), written in place as the run goes.

Buffers are state-first (``(T, n, N, B)``, ``(T, N, B)``, …) so that each recorded point is a handful of
copies into preallocated memory, the same layout the loop computes in; :meth:`Recorder.trajectory` turns
them to the public ``(T, B, N, …)`` once, at the end.
"""

from __future__ import annotations

from collections.abc import Callable

import torch

from drcc_torch.models.layout import Vec, flip, join
from drcc_torch.sim.field import Signals

__all__ = ["Recorder", "TRAJECTORY_KEYS", "ADDED_KEYS"]

TRAJECTORY_KEYS = ("t", "x", "x0", "error", "u", "params", "residual", "uncertainty", "bound")
#: keys that runs written by earlier versions lack (read as NaN): ``bound``, the uncertainty's bound Π̄_i(x_i)
ADDED_KEYS = ("bound",)

OnLog = Callable[[int, float, tuple[torch.Tensor, ...], Signals], None]


def _store(dst: torch.Tensor, v: Vec) -> None:
    """The components of ``v`` into the rows of ``dst`` (numbers and broadcasting tensors alike)."""
    if torch.is_tensor(v):
        dst.copy_(v)
        return
    for row, c in zip(dst, v):
        row.copy_(c) if torch.is_tensor(c) else row.fill_(c)


class Recorder:
    """``recorder(k, t, y, signals)`` at each recorded step (state-first ``y`` and signals).

    Args:
        size: the number of points to record; shape: ``(B, N)``; dims: ``(n, m, p)``;
        on_log: called at every point with ``(k, t, y, signals)`` in public layout (views of the buffers).
    """

    def __init__(self, size: int, shape: tuple[int, int], dims: tuple[int, int, int], like: torch.Tensor,
                 on_log: OnLog | None = None) -> None:
        (B, N), (n, m, p) = shape, dims
        self.t = like.new_empty(size)
        self.buffers = {
            "x": like.new_empty(size, n, N, B), "x0": like.new_empty(size, n, B),
            "error": like.new_empty(size, n, N, B), "u": like.new_empty(size, m, N, B),
            "params": like.new_empty(size, p, N, B), "residual": like.new_empty(size, N, B),
            "uncertainty": like.new_empty(size, N, B), "bound": like.new_empty(size, N, B),
        }
        self.on_log = on_log
        self.count = 0

    def __call__(self, k: int, t: float, y: tuple, sig: Signals) -> None:
        i, b = self.count, self.buffers
        self.t[i] = t
        for name, v in (("x", y[0]), ("params", y[1]), ("error", sig.error), ("u", sig.u), ("x0", sig.x0)):
            _store(b[name][i], v)
        b["residual"][i].copy_(sig.residual)
        b["uncertainty"][i].copy_(sig.uncertainty)
        b["bound"][i].copy_(sig.bound)
        if self.on_log is not None:
            public_y = (flip(b["x"][i]), flip(b["params"][i]), flip(y[2]), flip(join(y[3])))
            public_sig = Signals(*(flip(b[name][i]) for name in ("x0", "error", "u", "residual", "uncertainty", "bound")))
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
