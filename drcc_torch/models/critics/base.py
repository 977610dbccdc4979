"""The critic contract (DESIGN §4): ``value(E, θ)`` and ``grad(E, θ)`` on the integrator's parameters."""

from __future__ import annotations

import torch
from torch import nn

from drcc_torch.models.layout import public_call, state_first_call

__all__ = ["Critic"]


class Critic(nn.Module):
    """A value-function approximator ``V̂_i(E_i; θ_i)`` evaluated for all ``(B, N)`` at once.

    Public convention: ``E (..., n)``, ``θ (..., p)``. State-first (the simulation's, faster;
    :mod:`drcc_torch.models.layout`): ``E (n, N, B)``, ``θ (p, N, B)``. A subclass implements each map in one
    of them (``value``/``grad``/``feature_jvp`` or ``value_sf``/``grad_sf``/``feature_jvp_sf``); this class
    derives the other. Subclasses that are linear in their parameters (``V̂ = θᵀσ(E)``, (18)) set
    ``linear_in_params`` and implement ``feature_jvp`` so that the learning law can use the analytic
    regressor ``Φ = ∇σ(E) Ė`` (23).
    """

    state_dim: int
    num_params: int
    linear_in_params: bool = False

    def initial_params(self, batch_size: int, num_agents: int) -> torch.Tensor:
        """Default initial parameters ``(B, N, p)``."""
        raise NotImplementedError

    def value(self, error: torch.Tensor, params: torch.Tensor) -> torch.Tensor:
        """``V̂(E; θ)``: ``(..., n), (..., p) -> (...)``."""
        return public_call(self._own("value_sf"), error, params, out_axes=0)

    def grad(self, error: torch.Tensor, params: torch.Tensor) -> torch.Tensor:
        """``∇V̂(E; θ)`` (19): ``(..., n)``."""
        return public_call(self._own("grad_sf"), error, params, out_axes=1)

    def feature_jvp(self, error: torch.Tensor, error_rate: torch.Tensor) -> torch.Tensor:
        """``∇σ(E) Ė``, ``(..., p)``: the analytic regressor of a linear-in-parameter critic."""
        return public_call(self._own("feature_jvp_sf"), error, error_rate, out_axes=1)

    def value_sf(self, error: torch.Tensor, params: torch.Tensor) -> torch.Tensor:
        """:meth:`value` state-first: ``(n, N, B), (p, N, B) -> (N, B)``."""
        return state_first_call(self._own("value"), error, params, out_axes=0)

    def grad_sf(self, error: torch.Tensor, params: torch.Tensor) -> torch.Tensor:
        """:meth:`grad` state-first: ``(n, N, B)``."""
        return state_first_call(self._own("grad"), error, params, out_axes=1)

    def feature_jvp_sf(self, error: torch.Tensor, error_rate: torch.Tensor) -> torch.Tensor:
        """:meth:`feature_jvp` state-first: ``(p, N, B)``."""
        return state_first_call(self._own("feature_jvp"), error, error_rate, out_axes=1)

    def _own(self, name: str):
        if getattr(type(self), name) is getattr(Critic, name):
            base = name.removesuffix("_sf")
            if base == "feature_jvp":
                raise NotImplementedError(f"{type(self).__name__} has no analytic regressor; use autograd")
            raise NotImplementedError(f"{type(self).__name__} implements neither {base} nor {base}_sf")
        return getattr(self, name)
