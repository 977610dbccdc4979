"""Learning diagnostics of a run (LEARNING.md §4), accumulated at its recorded points: how rich the data
were (``excitation_min``) and whether a quadratic critic stayed positive definite (``value_min_eig``)."""

from __future__ import annotations

import math

import torch

from drcc_torch.models.layout import flip, join
from drcc_torch.sim.field import ClosedLoop, Signals

__all__ = ["Diagnostics", "GRAM_MAX", "note"]

#: the Gram matrices ``Φ_iΦ_iᵀ`` are summed while ``p²·N·B`` stays below this many entries (32 MB in float64)
GRAM_MAX = 1 << 22


def note(
    field: ClosedLoop,
    t: float | torch.Tensor,
    y: tuple,
    sig: Signals,
    gram: torch.Tensor | None,
    min_eig: torch.Tensor | None,
    weight: float | torch.Tensor = 1.0,
) -> None:
    """The point ``(y, sig)`` (state-first) into the sums ``gram`` (``Σ Φ_iΦ_iᵀ``, ``(p, p, N, B)``) and ``min_eig``
    (``(N, B)``), updated in place (``None``: not kept); ``weight`` 0 leaves them as they are. Eagerly, or inside
    a compiled segment with a 0-d tensor ``weight`` (:meth:`~drcc_torch.sim.stepper.Stepper.segment`)."""
    if gram is not None:
        phi = sig.regressor
        if phi is None:  # a frozen or discrete law's evaluation did not compute Φ
            phi = field.regressor_at(t, y, field.regressor)
        phi = join(phi, gram[0, 0])
        gram.add_(phi.unsqueeze(1) * phi.unsqueeze(0) * weight)
    if min_eig is not None:
        low = torch.minimum(min_eig, field.critic.value_min_eig(y[1]))
        if not isinstance(weight, float):
            min_eig.copy_(torch.where(weight > 0, low, min_eig))
        elif weight > 0:
            min_eig.copy_(low)


class Diagnostics:
    """``diagnostics(t, y, signals)`` at each recorded point (state-first), :meth:`metrics` at the end.

    - ``excitation_min`` ``(B, N)``: ``λmin`` of the mean of ``Φ_iΦ_iᵀ`` over the points recorded every
      ``log_every`` steps before the last, the sampled ``(1/T)∫Φ_iΦ_iᵀdt``; near zero means the run's data do not identify the weights. Computed
      where ``p²·N·B ≤`` :data:`GRAM_MAX`.
    - ``value_min_eig`` ``(B, N)``: the smallest eigenvalue of ``P(θ_i)`` over the recorded points, for
      critics with a quadratic form (``value_min_eig`` method: the quadratic critic).
    """

    def __init__(
        self,
        field: ClosedLoop,
        shape: tuple[int, int],
        num_params: int,
        like: torch.Tensor,
        history: dict[str, torch.Tensor] | None = None,
    ) -> None:
        B, N = shape
        self.field = field
        self.gram = (
            like.new_zeros(num_params, num_params, N, B)
            if num_params**2 * N * B <= GRAM_MAX
            else None
        )
        self.count = 0
        critic = field.critic
        self.min_eig = like.new_full((N, B), math.inf) if hasattr(critic, "value_min_eig") else None
        history = history or {}
        if self.gram is not None and "gram" in history:  # a run that continues a checkpoint's
            self.gram += flip(history["gram"]).to(like)
            self.count = int(history["gram_count"])
        if self.min_eig is not None and "min_eig" in history:
            self.min_eig = (
                flip(history["min_eig"]).to(like).clone(memory_format=torch.contiguous_format)
            )

    def history(self) -> dict[str, torch.Tensor]:
        """The accumulated sums, public (batch first), for a checkpoint: a continued run goes on from them."""
        out: dict[str, torch.Tensor] = {}
        if self.gram is not None:
            out["gram"], out["gram_count"] = (
                flip(self.gram).clone(memory_format=torch.contiguous_format),
                torch.tensor(self.count),
            )
        if self.min_eig is not None:
            out["min_eig"] = flip(self.min_eig).clone(
                memory_format=torch.contiguous_format
            )  # not a view: updated in place
        return out

    def __call__(self, t: float, y: tuple, sig: Signals, last: bool = False) -> None:
        """At a recorded point; ``last``: the run's final point, which the Gram sum leaves out (it is the
        first point of a run that continues this one: each point counted once)."""
        note(self.field, t, y, sig, self.gram if not last else None, self.min_eig)
        if self.gram is not None and not last:
            self.count += 1

    def metrics(self) -> dict[str, torch.Tensor]:
        """The diagnostics, public ``(B, N)``."""
        out = {}
        if self.gram is not None and self.count:
            gram = flip(self.gram / self.count)  # (B, N, p, p), symmetric
            out["excitation_min"] = _min_eig(gram)
        if self.min_eig is not None:
            out["value_min_eig"] = flip(self.min_eig)
        return out


def _min_eig(gram: torch.Tensor) -> torch.Tensor:
    """The smallest eigenvalue of each symmetric ``gram`` ``(..., p, p)``; NaN where it has a non-finite entry
    (an element whose states ran to overflow) or where the solver does not converge."""
    finite = torch.isfinite(gram).all(-1).all(-1)
    eye = torch.eye(gram.shape[-1], dtype=gram.dtype, device=gram.device)
    safe = torch.where(finite[..., None, None], gram, eye)
    try:
        eig = torch.linalg.eigvalsh(safe)[..., 0]
    except (
        torch.linalg.LinAlgError
    ):  # ill-conditioned beyond the solver: no value rather than a traceback
        return torch.full(finite.shape, math.nan, dtype=gram.dtype, device=gram.device)
    return torch.where(finite, eig, torch.full_like(eig, math.nan))
