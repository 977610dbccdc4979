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
from fractions import Fraction

import numpy as np
import torch
from torch import nn

from drcc_torch.checks import array, one_of
from drcc_torch.errors import ConfigError
from drcc_torch.models.layout import join, lin, split

__all__ = ["Leader", "PaperLeader", "OriginLeader", "LinearLeader", "exosystem_period"]


class Leader(nn.Module):
    """Base class: a closed-form leader with no state of its own."""

    state_dim: int
    #: the leader's period in seconds where its trajectory is periodic (a baseline averages the learned weights
    #: over the last one, :mod:`drcc_torch.sim.baselines`); ``None``: not periodic or not known
    period: float | None = None

    def init_state(
        self, batch_size: int, dtype: torch.dtype, device: torch.device | str
    ) -> torch.Tensor:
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
    #: the common period of ``sin 2t`` and ``cos 0.5t``
    period = 4 * math.pi

    def __init__(self, variant: str = "consistent") -> None:
        super().__init__()
        one_of("variant", variant, ("consistent", "literal"))
        self.variant = variant
        self._s = 1.0 if variant == "consistent" else -1.0
        # for a tensor t: (31) and its derivative as one product of these with (sin 2t, sin 0.5t, cos 2t, cos 0.5t),
        # four operations where the terms one by one take twelve (a traced or compiled step meets the leader at
        # three times); every entry a power of two or zero, so each term is exact and the sums round as before,
        # and exact in any float dtype the module is cast to
        self.register_buffer(
            "_frequency", torch.tensor([2.0, 0.5], dtype=torch.float64), persistent=False
        )
        s = self._s
        self.register_buffer(
            "_combination",
            torch.tensor(
                [
                    [1.0, 0.0, 0.0, -1.0],
                    [0.0, 0.5 * s, 2.0, 0.0],
                    [0.0, 0.5, 2.0, 0.0],
                    [-4.0, 0.0, 0.0, 0.25 * s],
                ],
                dtype=torch.float64,
            ),
            persistent=False,
        )

    def _values(self, t: float | torch.Tensor) -> tuple[list, list]:
        """(31) and its derivative; ``t`` a number (eager runs) or a 0-d tensor (traced and compiled steps)."""
        if torch.is_tensor(t):
            angles = t * self._frequency.to(t)
            values = torch.mv(
                self._combination.to(t), torch.cat([torch.sin(angles), torch.cos(angles)])
            )
            x1, x2, r1, r2 = values.unbind()
            return [x1, x2], [r1, r2]
        s2, c2, sh, ch = math.sin(2 * t), math.cos(2 * t), math.sin(0.5 * t), math.cos(0.5 * t)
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


def exosystem_period(S: np.ndarray, max_denominator: int = 1000, tol: float = 1e-9) -> float | None:
    """The common period of ``v̇0 = S v0``'s solutions where every one is periodic: ``S`` diagonalisable
    with eigenvalues ``±iω_k`` (``ω_k > 0``, commensurate: ``ω_k/ω_1 = p_k/q_k`` in lowest terms within ``tol``),
    ``T = 2π·lcm(q_k)/ω_1``; ``None`` otherwise (a real part, a zero or repeated eigenvalue, incommensurate
    frequencies). The paper's exosystem (frequencies 2 and 0.5): ``4π``."""
    lam = np.linalg.eigvals(np.asarray(S, dtype=float))
    scale = max(1.0, float(np.abs(lam).max()))
    if np.abs(lam.real).max() > tol * scale or np.abs(lam).min() <= tol * scale:
        return None
    omegas = np.sort(lam.imag[lam.imag > 0])
    if 2 * len(omegas) != len(lam) or np.any(np.diff(omegas) <= tol * scale):
        return None  # a repeated frequency may hide a Jordan block (secular growth)
    ratios = [Fraction(float(w / omegas[0])).limit_denominator(max_denominator) for w in omegas]
    if any(abs(float(r) - w / omegas[0]) > tol * w / omegas[0] for r, w in zip(ratios, omegas)):
        return None
    return 2 * math.pi * math.lcm(*(r.denominator for r in ratios)) / float(omegas[0])


class LinearLeader(Leader):
    """A leader generated by a linear exosystem ``v̇0 = S v0``, ``x0 = C v0`` (LEARNING.md §2), advanced by the
    same integrator as the followers; without ``C``, ``x0 = v0`` (``ẋ0 = S x0``).

    The paper's (31) is one (``leader=paper_exosystem``): ``v0 = (sin 2t, cos 2t, sin 0.5t, cos 0.5t)``, ``S``
    two harmonic oscillators at 2 and 0.5 rad/s. An exosystem leader is what the distributed leader observer
    (``cost.feedforward=observer``) estimates. Its ``period``: :func:`exosystem_period` (``4π`` for (31)).

    Args:
        S: ``(k, k)``; initial: ``v0(0)``, ``(k,)``; C: ``(n, k)`` or ``None`` (``C = I``, ``n = k``); every
            entry finite.
    """

    #: constants that may hold one value per batch element (:mod:`drcc_torch.models.per_element`): the
    #: exosystem's initial state, ``(k, B)``
    per_element = ("initial",)

    def __init__(
        self,
        S: Sequence[Sequence[float]],
        initial: Sequence[float],
        C: Sequence[Sequence[float]] | None = None,
    ) -> None:
        super().__init__()
        s = array("S", S, "a square (k, k) matrix")
        if s.ndim != 2 or s.shape[0] != s.shape[1]:
            raise ConfigError("S", f"must be a square (k, k) matrix, got {S!r}")
        k = s.shape[0]
        x0 = array("initial", initial, f"a list of {k} numbers")
        if x0.shape != (k,):
            raise ConfigError("initial", f"must be a list of {k} numbers, got {initial!r}")
        c = np.eye(k) if C is None else array("C", C, f"an (n, {k}) matrix")
        if c.ndim != 2 or c.shape[1] != k:
            raise ConfigError("C", f"must be an (n, {k}) matrix, got {C!r}")
        self.state_dim = int(c.shape[0])
        self.exo_dim = k
        self.register_buffer("S", torch.as_tensor(s))
        self.register_buffer("C", torch.as_tensor(c))
        self.register_buffer("initial", torch.as_tensor(x0))
        # numbers: constants of the model, on every device
        self.S_rows: list[list[float]] = s.tolist()
        self.C_rows: list[list[float]] = c.tolist()
        self.CS_rows: list[list[float]] = (c @ s).tolist()
        self.period = exosystem_period(s)

    def init_state(
        self, batch_size: int, dtype: torch.dtype, device: torch.device | str
    ) -> torch.Tensor:
        initial = self.initial.to(dtype=dtype, device=device)
        if initial.ndim == 2:  # one per batch element, (k, B)
            return initial.T.contiguous()
        return initial.expand(batch_size, -1).clone()

    def exo_state(self, t: torch.Tensor | float) -> torch.Tensor:
        """``v0(t) = expm(S t) v0(0)`` in closed form."""
        return torch.linalg.matrix_exp(self.S * float(t)) @ self.initial

    def state(self, t: torch.Tensor | float) -> torch.Tensor:
        """Closed form ``C expm(S t) v0(0)`` (for plots and tests; the run integrates ``z``)."""
        return self.C @ self.exo_state(t)

    def rate(self, t: torch.Tensor | float) -> torch.Tensor:
        return self.C @ (self.S @ self.exo_state(t))

    def outputs(self, v: Sequence) -> tuple[tuple, tuple]:
        """``(C v, C S v)`` for an exosystem state ``v`` given as its ``k`` components (the leader's, or a
        follower's estimate of it)."""
        return tuple(lin(self.C_rows, v)), tuple(lin(self.CS_rows, v))

    def evaluate(self, t: torch.Tensor, z: torch.Tensor):  # noqa: D102
        v = split(z)
        x0, x0_rate = self.outputs(v)
        return x0, x0_rate, join(lin(self.S_rows, v), z[0])
