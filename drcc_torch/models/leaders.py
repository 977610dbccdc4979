"""Leader trajectories ``x_0(t)`` (2), (31) (DESIGN §4, §7.2).

Every leader exposes ``state_dim``, an internal state for the integrator (``init_state``, ``(B, k)``; empty
for leaders given in closed form) and ``evaluate(t, z) -> (x0, x0_rate, z_rate)`` on the state-first
leader state ``z (k, B)`` (:mod:`drcc_torch.models.layout`): ``x0`` and ``x0_rate`` as ``n`` components,
each ``(B,)``, a 0-d tensor or a number; ``z_rate`` ``(k, B)``. Leaders in closed form
also offer ``state(t)`` and ``rate(t)``; ``rate`` is always the exact time derivative of ``state``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from drcc_torch.errors import ConfigError
from drcc_torch.models.layout import join, lin, split

__all__ = ["Leader", "PaperLeader", "OriginLeader", "LinearLeader"]


class Leader(nn.Module):
    """Base class: a closed-form leader with no state of its own."""

    state_dim: int

    def init_state(self, batch_size: int, dtype: torch.dtype, device: torch.device | str) -> torch.Tensor:
        """The leader's integrator state ``(B, k)``; ``k = 0`` for a closed-form leader."""
        return torch.zeros(batch_size, 0, dtype=dtype, device=device)

    def state(self, t: torch.Tensor | float) -> torch.Tensor:
        """``x_0(t)``: ``(n,)`` for a scalar ``t``."""
        raise NotImplementedError

    def rate(self, t: torch.Tensor | float) -> torch.Tensor:
        """``ẋ_0(t)``."""
        raise NotImplementedError

    def evaluate(
        self, t: torch.Tensor, z: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(x0, x0_rate, z_rate)`` at time ``t`` and state-first leader state ``z (k, B)``."""
        return split(self.state(t).to(z)), split(self.rate(t).to(z)), z


class PaperLeader(Leader):
    """The paper's leader (31).

    ``consistent`` (default): ``x0 = [sin 2t − cos 0.5t, 2 cos 2t + 0.5 sin 0.5t]``, the second component
    being the derivative of the first, as an arm trajectory must be. ``literal``: the printed second
    component ``2 cos 2t − 0.5 sin 0.5t`` (DESIGN §7.2). In both, ``rate`` is the exact derivative.
    """

    state_dim = 2

    def __init__(self, variant: str = "consistent") -> None:
        super().__init__()
        if variant not in ("consistent", "literal"):
            raise ConfigError("variant", f"must be 'consistent' or 'literal', got {variant!r}")
        self.variant = variant
        self._s = 1.0 if variant == "consistent" else -1.0

    def _values(self, t: float | torch.Tensor) -> tuple[list, list]:
        """(31) and its derivative; ``t`` a number (eager runs) or a 0-d tensor (compiled graphs)."""
        sin, cos = (torch.sin, torch.cos) if torch.is_tensor(t) else (math.sin, math.cos)
        s2, c2, sh, ch = sin(2 * t), cos(2 * t), sin(0.5 * t), cos(0.5 * t)
        state = [s2 - ch, 2 * c2 + self._s * 0.5 * sh]
        rate = [2 * c2 + 0.5 * sh, -4 * s2 + self._s * 0.25 * ch]
        return state, rate

    def state(self, t: torch.Tensor | float) -> torch.Tensor:
        return torch.tensor(self._values(float(t))[0], dtype=torch.float64)

    def rate(self, t: torch.Tensor | float) -> torch.Tensor:
        return torch.tensor(self._values(float(t))[1], dtype=torch.float64)

    def evaluate(self, t: torch.Tensor | float, z: torch.Tensor):  # noqa: D102
        state, rate = self._values(t)
        return state, rate, z  # numbers in an eager run, 0-d tensors in a compiled one


class OriginLeader(Leader):
    """A leader resting at the origin (regulation): ``x0 = 0``."""

    def __init__(self, state_dim: int = 2) -> None:
        super().__init__()
        self.state_dim = int(state_dim)

    def state(self, t: torch.Tensor | float) -> torch.Tensor:
        return torch.zeros(self.state_dim, dtype=torch.float64)

    def rate(self, t: torch.Tensor | float) -> torch.Tensor:
        return torch.zeros(self.state_dim, dtype=torch.float64)

    def evaluate(self, t: torch.Tensor, z: torch.Tensor):  # noqa: D102 - no work for a fixed point
        zero = (0.0,) * self.state_dim
        return zero, zero, z


class LinearLeader(Leader):
    """An autonomous linear leader ``ẋ0 = S x0``, advanced by the same integrator as the followers.

    Args:
        S: ``(n, n)``; initial: ``x0(0)``, ``(n,)``; every entry finite.
    """

    def __init__(self, S: Sequence[Sequence[float]], initial: Sequence[float]) -> None:
        super().__init__()
        s = np.asarray(S, dtype=np.float64) if _numeric(S) else None
        if s is None or s.ndim != 2 or s.shape[0] != s.shape[1]:
            raise ConfigError("S", f"must be a square (n, n) matrix, got {S!r}")
        if not np.all(np.isfinite(s)):
            raise ConfigError("S", f"entries must be finite numbers, got {S!r}")
        x0 = np.asarray(initial, dtype=np.float64) if _numeric(initial) else None
        if x0 is None or x0.shape != (s.shape[0],):
            raise ConfigError("initial", f"must be a list of {s.shape[0]} numbers, got {initial!r}")
        if not np.all(np.isfinite(x0)):
            raise ConfigError("initial", f"entries must be finite numbers, got {initial!r}")
        self.state_dim = int(s.shape[0])
        self.register_buffer("S", torch.as_tensor(s))
        self.register_buffer("initial", torch.as_tensor(x0))
        self.S_rows: list[list[float]] = s.tolist()  # numbers: constants of the model, on every device

    def init_state(self, batch_size: int, dtype: torch.dtype, device: torch.device | str) -> torch.Tensor:
        return self.initial.to(dtype=dtype, device=device).expand(batch_size, -1).clone()

    def state(self, t: torch.Tensor | float) -> torch.Tensor:
        """Closed form ``expm(S t) x0(0)`` (for plots and tests; the run integrates ``z``)."""
        return torch.linalg.matrix_exp(self.S * float(t)) @ self.initial

    def rate(self, t: torch.Tensor | float) -> torch.Tensor:
        return self.S @ self.state(t)

    def evaluate(self, t: torch.Tensor, z: torch.Tensor):  # noqa: D102
        rate = lin(self.S_rows, z)
        return split(z), rate, join(rate, z[0])


def _numeric(value: object) -> bool:
    try:
        np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        return False
    return True
