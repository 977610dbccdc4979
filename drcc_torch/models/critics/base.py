"""The critic contract (DESIGN §4): ``value(E, θ)`` and ``grad(E, θ)`` on the integrator's parameters."""

from __future__ import annotations

import torch
from torch import nn

from drcc_torch.models.layout import Adapted

__all__ = ["Critic"]


class Critic(nn.Module):
    """A value-function approximator ``V̂_i(E_i; θ_i)`` evaluated for all ``(B, N)`` at once.

    Public convention: ``E (..., n)``, ``θ (..., p)``. State-first (the simulation's, faster;
    :mod:`drcc_torch.models.layout`): ``E`` and ``θ`` as their ``n`` and ``p`` components ``(N, B)``. A subclass implements each map in one
    of them (``value``/``grad``/``feature_jvp`` or ``value_sf``/``grad_sf``/``feature_jvp_sf``); this class
    derives the other. Subclasses that are linear in their parameters (``V̂ = θᵀσ(E)``, (18)) set
    ``linear_in_params`` and implement ``feature_jvp`` so that the learning law can use the analytic
    regressor ``Φ = ∇σ(E) Ė`` (23).
    """

    state_dim: int
    num_params: int
    linear_in_params: bool = False
    #: attributes read only by :meth:`initial_params`, never by the maps: a compiled chunk does not depend
    #: on them (:func:`~drcc_torch.sim.engine.fingerprint.fingerprint` skips them, so runs from other initial
    #: weights or seeds share one compiled package)
    untraced: tuple[str, ...] = ("init_weights", "seed")

    def initial_params(self, batch_size: int, num_agents: int) -> torch.Tensor:
        """Default initial parameters ``(B, N, p)``."""
        raise NotImplementedError

    value = Adapted("value_sf", 0, public=True, doc="``V̂(E; θ)``: ``(..., n), (..., p) -> (...)``.")
    grad = Adapted("grad_sf", 1, public=True, doc="``∇V̂(E; θ)`` (19): ``(..., n)``.")
    feature_jvp = Adapted(
        "feature_jvp_sf",
        1,
        public=True,
        doc="``∇σ(E) Ė``, ``(..., p)``: the analytic regressor of a linear-in-parameter critic.",
    )
    features = Adapted(
        "features_sf",
        1,
        public=True,
        doc="``σ(E)``, ``(..., p)``: a linear-in-parameter critic's basis.",
    )
    value_sf = Adapted("value", 0, public=False, doc=":meth:`value` state-first: ``(N, B)``.")
    features_sf = Adapted(
        "features", 1, public=False, doc=":meth:`features` state-first: ``p`` components."
    )
    grad_sf = Adapted("grad", 1, public=False, doc=":meth:`grad` state-first: ``n`` components.")
    feature_jvp_sf = Adapted(
        "feature_jvp", 1, public=False, doc=":meth:`feature_jvp` state-first: ``p`` components."
    )
