"""The critic contract (DESIGN §4): ``value(E, θ)`` and ``grad(E, θ)`` on the integrator's parameters."""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["Critic"]


class Critic(nn.Module):
    """A value-function approximator ``V̂_i(E_i; θ_i)`` evaluated for all ``(B, N)`` at once.

    ``θ`` is the integrator's parameter state ``(B, N, p)``; ``E`` has shape ``(B, N, n)``. Subclasses
    that are linear in their parameters (``V̂ = θᵀσ(E)``, (18)) set ``linear_in_params`` and implement
    ``feature_jvp`` so that the learning law can use the analytic regressor ``Φ = ∇σ(E) Ė`` (23).
    """

    state_dim: int
    num_params: int
    linear_in_params: bool = False

    def initial_params(self, batch_size: int, num_agents: int) -> torch.Tensor:
        """Default initial parameters ``(B, N, p)``."""
        raise NotImplementedError

    def value(self, error: torch.Tensor, params: torch.Tensor) -> torch.Tensor:
        """``V̂(E; θ)``: ``(..., n), (..., p) -> (...)``."""
        raise NotImplementedError

    def grad(self, error: torch.Tensor, params: torch.Tensor) -> torch.Tensor:
        """``∇V̂(E; θ)`` (19): ``(..., n)``."""
        raise NotImplementedError

    def feature_jvp(self, error: torch.Tensor, error_rate: torch.Tensor) -> torch.Tensor:
        """``∇σ(E) Ė``, ``(..., p)``: the analytic regressor of a linear-in-parameter critic."""
        raise NotImplementedError(f"{type(self).__name__} has no analytic regressor; use autograd")
