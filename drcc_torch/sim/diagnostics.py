"""Learning diagnostics of a run (LEARNING.md §4), accumulated at its recorded points: how rich the data
were (``excitation_min``) and whether a quadratic critic stayed positive definite (``value_min_eig``)."""

from __future__ import annotations

import math

import torch

from drcc_torch.models.layout import flip, join
from drcc_torch.sim.field import ClosedLoop, Signals

__all__ = ["Diagnostics", "GRAM_MAX"]

#: the Gram matrices ``Φ_iΦ_iᵀ`` are summed while ``p²·N·B`` stays below this many entries (32 MB in float64)
GRAM_MAX = 1 << 22


class Diagnostics:
    """``diagnostics(t, y, signals)`` at each recorded point (state-first), :meth:`metrics` at the end.

    - ``excitation_min`` ``(B, N)``: ``λmin`` of the mean of ``Φ_iΦ_iᵀ`` over the points recorded every
      ``log_every`` steps before the last, the sampled ``(1/T)∫Φ_iΦ_iᵀdt``; near zero means the run's data do not identify the weights. Computed
      where ``p²·N·B ≤`` :data:`GRAM_MAX`.
    - ``value_min_eig`` ``(B, N)``: the smallest eigenvalue of ``P(θ_i)`` over the recorded points, for
      critics with a quadratic form (``value_min_eig`` method: the quadratic critic).
    """

    def __init__(
        self, field: ClosedLoop, shape: tuple[int, int], num_params: int, like: torch.Tensor,
        history: dict[str, torch.Tensor] | None = None,
    ) -> None:
        B, N = shape
        self.field = field
        self.gram = like.new_zeros(num_params, num_params, N, B) if num_params**2 * N * B <= GRAM_MAX else None
        self.count = 0
        critic = field.critic
        self.min_eig = like.new_full((N, B), math.inf) if hasattr(critic, "value_min_eig") else None
        history = history or {}
        if self.gram is not None and "gram" in history:  # a run that continues a checkpoint's
            self.gram += flip(history["gram"]).to(like)
            self.count = int(history["gram_count"])
        if self.min_eig is not None and "min_eig" in history:
            self.min_eig = flip(history["min_eig"]).to(like).clone()

    def history(self) -> dict[str, torch.Tensor]:
        """The accumulated sums, public (batch first), for a checkpoint: a continued run goes on from them."""
        out: dict[str, torch.Tensor] = {}
        if self.gram is not None:
            out["gram"], out["gram_count"] = flip(self.gram).contiguous(), torch.tensor(self.count)
        if self.min_eig is not None:
            out["min_eig"] = flip(self.min_eig).contiguous()
        return out

    def __call__(self, t: float, y: tuple, sig: Signals, last: bool = False) -> None:
        """At a recorded point; ``last``: the run's final point, which the Gram sum leaves out (it is the
        first point of a run that continues this one: each point counted once)."""
        if self.gram is not None and not last:
            phi = sig.regressor
            if phi is None:  # a frozen or discrete law's evaluation did not compute Φ
                phi = self.field.regressor_at(t, y, self.field.regressor)
            phi = join(phi, self.gram[0, 0])
            self.gram += phi.unsqueeze(1) * phi.unsqueeze(0)
            self.count += 1
        if self.min_eig is not None:
            self.min_eig = torch.minimum(self.min_eig, self.field.critic.value_min_eig(y[1]))

    def metrics(self) -> dict[str, torch.Tensor]:
        """The diagnostics, public ``(B, N)``."""
        out = {}
        if self.gram is not None and self.count:
            gram = flip(self.gram / self.count)  # (B, N, p, p), symmetric
            out["excitation_min"] = torch.linalg.eigvalsh(gram)[..., 0]
        if self.min_eig is not None:
            out["value_min_eig"] = flip(self.min_eig)
        return out
