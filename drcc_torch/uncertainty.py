"""Matched uncertainty ``Π_i(x_i)``, its bound ``Π̄_i(x_i)`` (Assumption 1) and ``Γ_i`` (Sec. III-A).

An uncertainty is an ``nn.Module`` called as ``uncertainty(x) -> (..., m)`` with ``bound(x) -> (...)``.
It enters the real plant (1) only; the learner sees it through ``Γ_i`` alone.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import nn

from drcc_torch.errors import ConfigError
from drcc_torch.parts import Parts, join, split, total

__all__ = ["Uncertainty", "PaperUncertainty", "NoUncertainty", "RandomSinusoidalUncertainty", "gamma"]


class Uncertainty(nn.Module):
    """Base class; subclasses define ``forward(x)`` and ``bound(x)``."""

    input_dim: int = 1

    def bound(self, x: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    # the component layout of the compiled fast path (drcc_torch.parts); overriding is optional (speed only)
    def forward_parts(self, x: Parts) -> Parts:
        """``Π(x)`` with ``x`` as ``n`` and the result as ``m`` components of shape ``(N, B)``."""
        return split(self(join(x)))

    def bound_parts(self, x: Parts) -> torch.Tensor:
        """``Π̄(x)``, ``(N, B)``, from the components of ``x``."""
        return self.bound(join(x)).T


class PaperUncertainty(Uncertainty):
    """``d = scale · 5 sin(x1) cos(x2)`` with the paper's bound ``Π̄ = bound_scale · ‖x‖``.

    With ``bound_scale = 1`` (as printed) Assumption 1 fails wherever ``|5 sin x1 cos x2| > ‖x‖``
    (DESIGN §7.7); ``bound_scale = 5`` satisfies it. ``scale`` multiplies the uncertainty only.
    """

    def __init__(self, scale: float | list[float] = 1.0, bound_scale: float = 1.0) -> None:
        super().__init__()
        if isinstance(scale, (int, float)) and not isinstance(scale, bool):
            self.scale = float(scale)
        else:  # one scale per batch element, for x of shape (B, N, n)
            try:
                self.register_buffer("scale", torch.as_tensor(scale, dtype=torch.float64).reshape(-1, 1))
            except (TypeError, ValueError, RuntimeError):
                raise ConfigError("uncertainty.scale", f"must be a number or a list (one per batch element), got {scale!r}") from None
        if isinstance(bound_scale, bool) or not isinstance(bound_scale, (int, float)):
            raise ConfigError("uncertainty.bound_scale", f"must be a number, got {bound_scale!r}")
        self.bound_scale = float(bound_scale)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (self.scale * 5.0 * torch.sin(x[..., 0]) * torch.cos(x[..., 1]))[..., None]

    def bound(self, x: torch.Tensor) -> torch.Tensor:
        return self.bound_scale * torch.linalg.vector_norm(x, dim=-1)

    def forward_parts(self, x: Parts) -> Parts:
        scale = self.scale.view(1, -1) if torch.is_tensor(self.scale) else self.scale  # per batch element: (1, B)
        return (scale * 5.0 * torch.sin(x[0]) * torch.cos(x[1]),)

    def bound_parts(self, x: Parts) -> torch.Tensor:
        return self.bound_scale * torch.sqrt(total([xk * xk for xk in x]))


class NoUncertainty(Uncertainty):
    """``Π = 0``, ``Π̄ = 0``: the nominal plant (5)."""

    def __init__(self, input_dim: int = 1) -> None:
        super().__init__()
        self.input_dim = int(input_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x.new_zeros(*x.shape[:-1], self.input_dim)

    def bound(self, x: torch.Tensor) -> torch.Tensor:
        return x.new_zeros(x.shape[:-1])

    def forward_parts(self, x: Parts) -> Parts:
        return (0.0,) * self.input_dim

    def bound_parts(self, x: Parts) -> torch.Tensor:
        return torch.zeros_like(x[0])


def gamma(
    bound_sq: torch.Tensor,
    input_bound: torch.Tensor,
    lc: torch.Tensor,
    adjacency: torch.Tensor | Callable[[torch.Tensor], torch.Tensor],
    num_neighbors: torch.Tensor,
) -> torch.Tensor:
    """``Γ_i = ½ Ḡ_i² (d_i + c_i)² Π̄_i² + ½ |N_i| Σ_{j∈N_i} a_ij² Ḡ_j² Π̄_j²`` (DESIGN §7.5).

    Args:
        bound_sq: ``Π̄_i²(x_i)``, ``(B, N)``; input_bound: ``Ḡ``, scalar or ``(N,)``; lc: ``d_i + c_i``,
        ``(N,)``; adjacency: ``(N, N)``, or a callable ``v ↦ Σ_j a_ij² v_j`` (a sparse
        :class:`~drcc_torch.graph.NeighborSum` of the squared weights); num_neighbors: ``|N_i|``, ``(N,)``.
    Returns:
        ``(B, N)``.
    """
    g2 = input_bound**2
    own = 0.5 * g2 * lc**2 * bound_sq
    v = g2 * bound_sq
    mixed = adjacency(v) if callable(adjacency) else v @ (adjacency**2).T
    others = 0.5 * num_neighbors * mixed
    return own + others


class RandomSinusoidalUncertainty(Uncertainty):
    """Random matched uncertainties within the paper's bound: ``Π_i(x) = ρ_bi ‖x‖ sin(ω_biᵀ x + φ_bi)``.

    ``ρ ∈ [0, 1]``, ``ω ∈ [−3, 3]ⁿ`` and ``φ ∈ [0, 2π)`` are drawn per batch element and follower from
    ``seed``, so ``|Π_i| ≤ Π̄_i = bound_scale·‖x‖`` holds whenever ``bound_scale ≥ 1`` (Assumption 1 with
    the paper's bound). Needs ``x`` of shape ``(B, N, n)`` with the sizes given here.
    """

    def __init__(self, batch_size: int, num_agents: int, state_dim: int = 2, seed: int = 0, bound_scale: float = 1.0) -> None:
        super().__init__()
        gen = torch.Generator().manual_seed(int(seed))
        shape = (int(batch_size), int(num_agents))
        self.register_buffer("rho", torch.rand(*shape, generator=gen, dtype=torch.float64))
        self.register_buffer("omega", (torch.rand(*shape, int(state_dim), generator=gen, dtype=torch.float64) * 2 - 1) * 3)
        self.register_buffer("phase", torch.rand(*shape, generator=gen, dtype=torch.float64) * 2 * torch.pi)
        self.bound_scale = float(bound_scale)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        norm = torch.linalg.vector_norm(x, dim=-1)
        return (self.rho * norm * torch.sin((self.omega * x).sum(-1) + self.phase))[..., None]

    def bound(self, x: torch.Tensor) -> torch.Tensor:
        return self.bound_scale * torch.linalg.vector_norm(x, dim=-1)
