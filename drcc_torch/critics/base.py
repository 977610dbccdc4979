"""The critic contract (DESIGN §4): ``value(E, θ)`` and ``grad(E, θ)`` on the integrator's parameters."""

from __future__ import annotations

import torch
from torch import nn

from drcc_torch.parts import Parts, join, split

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

    # the component layout of the compiled fast path (drcc_torch.parts); overriding is optional (speed only)
    def grad_parts(self, error: Parts, params: Parts) -> Parts:
        """:meth:`grad` with ``E`` as ``n`` and ``θ`` as ``p`` components of shape ``(N, B)``."""
        return split(self.grad(join(error), join(params)))

    def feature_jvp_parts(self, error: Parts, error_rate: Parts) -> Parts:
        """:meth:`feature_jvp` on components: ``p`` tensors ``(N, B)``."""
        return split(self.feature_jvp(join(error), join(error_rate)))
