"""Matched uncertainty ``Π_i(x_i)``, its bound ``Π̄_i(x_i)`` (Assumption 1) and ``Γ_i`` (Sec. III-A).

An uncertainty is an ``nn.Module`` called as ``uncertainty(x) -> (..., m)`` with ``bound(x) -> (...)``
(public convention), or implements ``perturbation_sf(x)`` (``m`` components) and ``bound_sf(x) -> (N, B)``
on the state-first components of ``x`` (what the simulation calls; :mod:`drcc_torch.models.layout`); the base
class derives the other. It enters the real plant (1) only; the learner sees it through ``Γ_i`` alone.

A bound is *absolute* (Assumption 1 as printed: ``‖Π_i(x_i)‖ ≤ Π̄_i(x_i)``) or, where ``relative`` is true,
a bound of the deviation from the leader's path: ``‖Π_i(x_i) − Π_i(x0)‖ ≤ Π̄_i(δ_i)`` with ``δ_i = x_i − x0``,
which vanishes at consensus. The closed loop reads both through :meth:`Uncertainty.bound_at` and
:meth:`Uncertainty.bounded_norm`, which pass ``bound_sf`` the state or ``δ``.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from drcc_torch.checks import one_of
from drcc_torch.errors import ConfigError
from drcc_torch.models.layout import Adapted, Vec, dot, full, muladd, times
from drcc_torch.models.topology import GraphOps

__all__ = [
    "Uncertainty",
    "PaperUncertainty",
    "NoUncertainty",
    "RandomSinusoidalUncertainty",
    "gamma",
    "BOUNDS",
]

#: ``uncertainty.bound``: a bound of ``Π_i`` in the state (``absolute``) or of ``Π_i(x_i) − Π_i(x0)`` in
#: ``δ_i = x_i − x0`` (``relative``)
BOUNDS = ("absolute", "relative")


class Uncertainty(nn.Module):
    """Base class; subclasses define ``forward(x)`` and ``bound(x)``, or ``perturbation_sf`` and ``bound_sf``."""

    input_dim: int = 1

    forward = Adapted("perturbation_sf", 1, public=True, doc="``Π(x)``: ``(..., n) -> (..., m)``.")
    bound = Adapted("bound_sf", 0, public=True, doc="``Π̄(x)``: ``(..., n) -> (...)``.")
    perturbation_sf = Adapted(
        "forward", 1, public=False, doc="``Π(x)`` state-first: ``n`` components -> ``m``."
    )
    bound_sf = Adapted("bound", 0, public=False, doc="``Π̄(x)`` state-first: ``(N, B)``.")

    #: whether ``bound_sf`` bounds ``‖Π_i(x_i) − Π_i(x0)‖`` as a function of ``δ_i = x_i − x0`` (its argument
    #: is then ``δ``) rather than ``‖Π_i(x_i)‖`` as a function of ``x_i``
    relative: bool = False

    def bound_at(self, x: Vec, x0: Vec) -> torch.Tensor:
        """``Π̄_i`` (Assumption 1) for the followers' states ``x`` and the leader's ``x0``, state-first
        ``(N, B)``: ``bound_sf(x)``, or ``bound_sf(x − x0)`` where the bound is ``relative``."""
        arg = tuple(a - b for a, b in zip(x, x0)) if self.relative else x
        return full(self.bound_sf(arg), x[0])

    def bounded_norm(self, x: Vec, x0: Vec, pi: Vec) -> torch.Tensor:
        """What ``Π̄_i`` bounds, ``(N, B)``, from ``pi = Π(x)``: ``‖Π_i(x_i)‖``, or ``‖Π_i(x_i) − Π_i(x0)‖``
        where the bound is ``relative`` (the quantity Assumption 1's monitoring compares with ``Π̄_i``)."""
        like = x[0]
        if self.relative:
            at_leader = self.perturbation_sf(tuple(full(c, like) for c in x0))
            pi = tuple(p - q for p, q in zip(pi, at_leader))
        return torch.sqrt(full(dot(pi, pi), like))


class PaperUncertainty(Uncertainty):
    """``d = scale · 5 sin(x1) cos(x2)`` with the paper's bound ``Π̄ = bound_scale · ‖x‖`` (``bound="absolute"``)
    or the relative ``Π̄ = bound_scale · L · ‖x − x0‖`` (``bound="relative"``).

    With ``bound_scale = 1`` (as printed) Assumption 1 fails wherever ``|5 sin x1 cos x2| > ‖x‖``
    (DESIGN §7.7); ``bound_scale = 5`` satisfies it. ``scale`` multiplies the uncertainty only.

    ``relative``: ``|∇d| = 5|scale| (cos²x1 cos²x2 + sin²x1 sin²x2)^½ ≤ 5|scale| = L`` (equality at 0), so
    ``|d(x_i) − d(x0)| ≤ L ‖x_i − x0‖`` and ``bound_scale = 1`` satisfies the relative Assumption 1 with the
    smallest such constant. It bounds the deviation only: ``d(x0)``, the uncertainty on the leader's path, stays
    a disturbance no bound that vanishes at consensus covers. ``Γ_i`` of (22) then vanishes at consensus.
    """

    #: constants that may hold one value per batch element (:mod:`drcc_torch.models.per_element`)
    per_element = ("scale", "bound_scale")

    def __init__(
        self, scale: float | list[float] = 1.0, bound_scale: float = 1.0, bound: str = "absolute"
    ) -> None:
        super().__init__()
        self.relative = one_of("bound", bound, BOUNDS) == "relative"
        if isinstance(scale, (int, float)) and not isinstance(scale, bool):
            if not math.isfinite(scale):
                raise ConfigError("scale", f"must be a finite number, got {scale!r}")
            self.scale = float(scale)
        else:  # one scale per batch element: (B,), the state-first layout's last axis
            try:
                per = torch.as_tensor(scale, dtype=torch.float64).reshape(-1)
            except (TypeError, ValueError, RuntimeError):
                raise ConfigError(
                    "scale", f"must be a number or a list (one per batch element), got {scale!r}"
                ) from None
            if not bool(torch.isfinite(per).all()):
                raise ConfigError("scale", f"entries must be finite numbers, got {scale!r}")
            if per.numel() == 1:
                self.scale = float(per[0])
            else:
                self.register_buffer("scale", per)
                self._stacked = frozenset({"scale"})
        self.bound_scale = _bound_scale(bound_scale)

    def perturbation_sf(self, x: Vec) -> Vec:
        return (self.scale * 5.0 * torch.sin(x[0]) * torch.cos(x[1]),)

    def bound_sf(self, x: Vec) -> torch.Tensor:
        if (
            self.relative
        ):  # x is δ = x_i − x0; L = 5|scale| per batch element where scale is per element
            return times(self.bound_scale * 5.0 * abs(self.scale), torch.sqrt(dot(x, x)))
        return times(self.bound_scale, torch.sqrt(dot(x, x)))


class NoUncertainty(Uncertainty):
    """``Π = 0``, ``Π̄ = 0``: the nominal plant (5)."""

    def __init__(self, input_dim: int = 1) -> None:
        super().__init__()
        self.input_dim = int(input_dim)

    def perturbation_sf(self, x: Vec) -> Vec:
        return (0.0,) * self.input_dim

    def bound_sf(self, x: Vec) -> torch.Tensor:
        return torch.zeros_like(x[0])


def gamma(
    bound_sq: torch.Tensor, input_bound_sq: torch.Tensor | float, graph: GraphOps
) -> torch.Tensor:
    """``Γ_i = ½ Ḡ_i² (d_i + c_i)² Π̄_i² + ½ |N_i| Σ_{j∈N_i} a_ij² Ḡ_j² Π̄_j²`` (DESIGN §7.5).

    Args:
        bound_sq: ``Π̄_i²(x_i)``, state-first ``(N, B)``; input_bound_sq: ``Ḡ²``, a scalar or
        :func:`~drcc_torch.models.layout.per_agent` ``(N, 1)``; graph: the topology's tensors.
    Returns:
        ``(N, B)``.
    """
    v = input_bound_sq * bound_sq
    return muladd(graph.half_lc_sq * v, graph.half_num_neighbors, graph.mix_sq(v))


class RandomSinusoidalUncertainty(Uncertainty):
    """Random matched uncertainties within the paper's bound: ``Π_i(x) = ρ_bi ‖x‖ sin(ω_biᵀ x + φ_bi)``.

    ``ρ ∈ [0, 1]``, ``ω ∈ [−3, 3]ⁿ`` and ``φ ∈ [0, 2π)`` are drawn per batch element and follower from
    ``seed``, so ``|Π_i| ≤ Π̄_i = bound_scale·‖x‖`` holds whenever ``bound_scale ≥ 1`` (Assumption 1 with
    the paper's bound). Its bound is absolute only: ``∇Π_i`` grows like ``ρ‖ω‖‖x‖``, so no Lipschitz
    constant bounds ``Π_i(x_i) − Π_i(x0)`` globally. Needs state-first ``x`` of shape ``(n, N, B)`` (public: ``(B, N, n)``) with the sizes
    given here.
    """

    def __init__(
        self,
        batch_size: int,
        num_agents: int,
        state_dim: int = 2,
        seed: int = 0,
        bound_scale: float = 1.0,
    ) -> None:
        super().__init__()
        gen = torch.Generator().manual_seed(int(seed))
        shape = (int(batch_size), int(num_agents))
        rho = torch.rand(*shape, generator=gen, dtype=torch.float64)
        omega = (torch.rand(*shape, int(state_dim), generator=gen, dtype=torch.float64) * 2 - 1) * 3
        phase = torch.rand(*shape, generator=gen, dtype=torch.float64) * 2 * torch.pi
        # the same draws as ever, stored state-first: (N, B) and (n, N, B)
        self.register_buffer("rho", rho.T.contiguous())
        self.register_buffer("omega", omega.permute(2, 1, 0).contiguous())
        self.register_buffer("phase", phase.T.contiguous())
        self.bound_scale = _bound_scale(bound_scale)

    def perturbation_sf(self, x: Vec) -> Vec:
        return (self.rho * torch.sqrt(dot(x, x)) * torch.sin(dot(self.omega, x) + self.phase),)

    def bound_sf(self, x: Vec) -> torch.Tensor:
        return times(self.bound_scale, torch.sqrt(dot(x, x)))


def _bound_scale(value: object) -> float:
    """``bound_scale`` of ``Π̄ = bound_scale·‖x‖``: a finite number ``≥ 0`` (a bound is not negative)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError("bound_scale", f"must be a number, got {value!r}")
    if not math.isfinite(value) or value < 0:
        raise ConfigError("bound_scale", f"must be a finite non-negative number, got {value!r}")
    return float(value)
