"""Matched uncertainty ``Π_i(x_i)``, its bound ``Π̄_i(x_i)`` (Assumption 1) and ``Γ_i`` (Sec. III-A).

An uncertainty is an ``nn.Module`` called as ``uncertainty(x) -> (..., m)`` with ``bound(x) -> (...)``.
It enters the real plant (1) only; the learner sees it through ``Γ_i`` alone.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import nn

__all__ = ["Uncertainty", "PaperUncertainty", "NoUncertainty", "gamma"]


class Uncertainty(nn.Module):
    """Base class; subclasses define ``forward(x)`` and ``bound(x)``."""

    input_dim: int = 1

    def bound(self, x: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError


class PaperUncertainty(Uncertainty):
    """``d = scale · 5 sin(x1) cos(x2)`` with the paper's bound ``Π̄ = bound_scale · ‖x‖``.

    With ``bound_scale = 1`` (as printed) Assumption 1 fails wherever ``|5 sin x1 cos x2| > ‖x‖``
    (DESIGN §7.7); ``bound_scale = 5`` satisfies it. ``scale`` multiplies the uncertainty only.
    """

    def __init__(self, scale: float = 1.0, bound_scale: float = 1.0) -> None:
        super().__init__()
        self.scale = float(scale)
        self.bound_scale = float(bound_scale)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (self.scale * 5.0 * torch.sin(x[..., 0]) * torch.cos(x[..., 1]))[..., None]

    def bound(self, x: torch.Tensor) -> torch.Tensor:
        return self.bound_scale * torch.linalg.vector_norm(x, dim=-1)


class NoUncertainty(Uncertainty):
    """``Π = 0``, ``Π̄ = 0``: the nominal plant (5)."""

    def __init__(self, input_dim: int = 1) -> None:
        super().__init__()
        self.input_dim = int(input_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x.new_zeros(*x.shape[:-1], self.input_dim)

    def bound(self, x: torch.Tensor) -> torch.Tensor:
        return x.new_zeros(x.shape[:-1])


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
