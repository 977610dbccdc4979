"""One evaluation of the closed-loop vector field (DESIGN §3): plant, policy (21), residual (22), law (23).

The joint state is ``y = (x, θ, z, q)``: follower states ``(B, N, n)``, critic parameters ``(B, N, p)``,
the leader's own state ``(B, k)`` and two running integrals ``q = (∫‖E_i‖dt, ∫‖u_i‖²dt)`` of shape
``(B, N, 2)`` for the metrics, so that every quantity advances with the same scheme.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch

from drcc_torch.cost import Cost
from drcc_torch.critics.base import Critic
from drcc_torch.errors import ConfigError
from drcc_torch.excitation import Excitation
from drcc_torch.graph import NeighborSum, Topology
from drcc_torch.leaders import Leader
from drcc_torch.learning import LearningLaw
from drcc_torch.matrices import matvec, quad
from drcc_torch.systems import System
from drcc_torch.uncertainty import Uncertainty, gamma

__all__ = ["ClosedLoop", "Signals", "SPARSE_FROM"]

SPARSE_FROM = 64  # sparse="auto": edge lists from this many followers on (and at most 10 % density)


class Signals(NamedTuple):
    """What one evaluation computed, for recording: all detached."""

    x0: torch.Tensor  # (B, n)
    error: torch.Tensor  # (B, N, n)
    u: torch.Tensor  # (B, N, m)
    residual: torch.Tensor  # (B, N)
    uncertainty: torch.Tensor  # ‖Π_i(x_i)‖, (B, N)
    bound: torch.Tensor  # Π̄_i(x_i), (B, N)


def _apply(G: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """``G v`` for ``G (..., n, m)``, ``v (..., m)``."""
    return (G * v[..., None, :]).sum(-1)


class ClosedLoop:
    """The vector field ``f(t, y)`` of the joint plant–critic system, for all ``B × N`` at once."""

    def __init__(
        self,
        system: System,
        topology: Topology,
        leader: Leader,
        critic: Critic,
        cost: Cost,
        learning: LearningLaw,
        uncertainty: Uncertainty,
        excitation: Excitation,
        dtype: torch.dtype = torch.float64,
        device: torch.device | str = "cpu",
        sparse: bool | str = "auto",
    ) -> None:
        n, m = system.state_dim, system.input_dim
        if leader.state_dim != n:
            raise ConfigError("leader", f"leader state has dimension {leader.state_dim}, the system {n}")
        if critic.state_dim != n:
            raise ConfigError("critic", f"critic is built for n = {critic.state_dim}, the system has n = {n}")
        self.regressor_mode = learning.regressor
        if self.regressor_mode == "auto":
            self.regressor_mode = "analytic" if critic.linear_in_params else "autograd"
        if self.regressor_mode == "analytic" and not critic.linear_in_params:
            raise ConfigError(
                "learning.regressor", f"'analytic' needs a linear-in-parameter critic; use 'autograd' for {type(critic).__name__}"
            )
        kw = {"dtype": dtype, "device": device}
        self.system = system.to(**kw)
        self.leader = leader.to(**kw)
        self.critic = critic.to(**kw)
        self.uncertainty = uncertainty.to(**kw)
        self.excitation = excitation.to(**kw)
        self.topology = topology
        self.learning = learning
        g = topology.tensors(**kw)
        self.adjacency = g["adjacency"]
        self.pinning = g["pinning"]
        self.lc = g["degree"] + g["pinning"]  # d_i + c_i = l_ii + c_i
        self.neighbor_mask = g["neighbor_mask"]
        self.num_neighbors = g["num_neighbors"]
        if sparse == "auto":
            sparse = topology.num_agents >= SPARSE_FROM and topology.num_edges <= 0.1 * topology.num_agents**2
        if not isinstance(sparse, bool):
            raise ConfigError("sim.sparse", f"must be auto, true or false, got {sparse!r}")
        self.sparse = sparse
        edges = tuple(torch.as_tensor(i, device=device) for i in np.nonzero(topology.adjacency_np))  # a_ij > 0
        self.mix = NeighborSum(self.adjacency, sparse, edges)  # Σ_j a_ij v_j
        self.mix_mask = NeighborSum(self.neighbor_mask, sparse, edges)  # Σ_{j∈N_i} v_j
        self.mix_sq = NeighborSum(self.adjacency**2, sparse, edges)  # Σ_j a_ij² v_j
        self.Q = cost.Q.to(**kw)
        self.R_self = cost.R_self.to(**kw)
        self.R_neighbor = cost.R_neighbor.to(**kw)
        R_inv = torch.linalg.inv(cost.R_self)
        self.R_inv = R_inv.to(**kw)
        # the same matrices as numbers, read on the host (drcc_torch.split_loop folds them into compiled code)
        self.cost_numbers = tuple(M.tolist() for M in (cost.Q, cost.R_self, cost.R_neighbor, R_inv))
        self.input_bound = torch.as_tensor(system.input_bound).to(**kw)
        self.dtype, self.device = dtype, torch.device(device)
        self.state_dim, self.input_dim = n, m
        self.num_agents = topology.num_agents
        self.frozen = False  # True: evaluate the policy with the critic parameters held fixed

    # -- pieces ---------------------------------------------------------------------------------------
    def error(self, x: torch.Tensor, x0: torch.Tensor) -> torch.Tensor:
        """(3): ``E = (D + C) x − A x − C x0``."""
        return self.lc[:, None] * x - self.mix(x) - self.pinning[:, None] * x0[:, None, :]

    def policy(self, error: torch.Tensor, params: torch.Tensor, G: torch.Tensor) -> torch.Tensor:
        """(21): ``u_i = −(d_i + c_i)/2 · R⁻¹ G_iᵀ ∇V̂_i``; ``(B, N, m)``."""
        return self._policy(error, params, G)[0]

    def _policy(self, error: torch.Tensor, params: torch.Tensor, G: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        grad_v = self.critic.grad(error, params)
        gtv = (G * grad_v[..., :, None]).sum(-2)
        return -0.5 * self.lc[:, None] * matvec(self.R_inv, gtv), grad_v

    def _residual(
        self,
        error: torch.Tensor,
        params: torch.Tensor,
        F: torch.Tensor,
        G: torch.Tensor,
        x0_rate: torch.Tensor,
        gam: torch.Tensor | None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Residual (22), control (21) and nominal error rate (6); neighbours' controls enter detached."""
        u, grad_v = self._policy(error, params, G)
        u_nb = u.detach()
        own_rate = F + _apply(G, u)
        nb_rate = F + _apply(G, u_nb)
        error_rate = (
            self.lc[:, None] * own_rate
            - self.mix(nb_rate)
            - self.pinning[:, None] * x0_rate[:, None, :]
        )
        residual = (
            quad(error, self.Q)
            + quad(u, self.R_self)
            + self.mix_mask(quad(u_nb, self.R_neighbor))
            + (grad_v * error_rate).sum(-1)
        )
        if gam is not None:
            residual = residual + gam
        return residual, u, error_rate

    def learning_terms(
        self,
        error: torch.Tensor,
        params: torch.Tensor,
        F: torch.Tensor,
        G: torch.Tensor,
        x0_rate: torch.Tensor,
        gam: torch.Tensor | None,
        mode: str,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(e, u, Φ)``: residual (22), control (21), regressor of (23) by ``analytic`` or ``autograd``."""
        if mode == "autograd" and torch.compiler.is_compiling():
            # inside sim.compile's graph: torch.func.vjp, which compiles (torch.autograd.grad does not);
            # the same numbers as the eager branch below, which is about a third faster run eagerly
            def residual_of(theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
                residual, u, _ = self._residual(error, theta, F, G, x0_rate, gam)
                return residual, u.detach()

            residual, pullback, u = torch.func.vjp(residual_of, params, has_aux=True)
            (regressor,) = pullback(torch.ones_like(residual))
            return residual, u, regressor
        if mode == "autograd":
            with torch.enable_grad():
                theta = params.detach().requires_grad_(True)
                residual, u, _ = self._residual(error, theta, F, G, x0_rate, gam)
                (regressor,) = torch.autograd.grad(residual.sum(), theta)
            return residual.detach(), u.detach(), regressor
        residual, u, error_rate = self._residual(error, params, F, G, x0_rate, gam)
        return residual, u, self.critic.feature_jvp(error, error_rate)

    # -- the vector field -----------------------------------------------------------------------------
    def __call__(self, t: torch.Tensor, y: tuple[torch.Tensor, ...]) -> tuple[tuple[torch.Tensor, ...], Signals]:
        x, params, z, _ = y
        x0, x0_rate, z_rate = self.leader.evaluate(t, z)
        error = self.error(x, x0)
        F = self.system.drift(x)
        G = self.system.input_matrix(x)
        pi = self.uncertainty(x)
        bound = self.uncertainty.bound(x)
        gam = self._gamma(bound)

        if not (self.frozen or self.learning.discrete):
            residual, u, regressor = self.learning_terms(error, params, F, G, x0_rate, gam, self.regressor_mode)
            params_rate = self.learning.param_rate(residual, regressor)
        else:  # frozen evaluation, or a discrete law (its update is applied between steps): θ̇ = 0
            residual, u, _ = self._residual(error, params, F, G, x0_rate, gam)
            params_rate = torch.zeros_like(params)

        probe = self.excitation.value(t)
        x_rate = F + _apply(G, u + probe + pi)  # the real plant (1): Π and the probe enter here only
        q_rate = torch.stack(
            (torch.linalg.vector_norm(error, dim=-1), (u * u).sum(-1)), dim=-1
        )
        signals = Signals(x0, error, u, residual, torch.linalg.vector_norm(pi, dim=-1).expand_as(bound), bound)
        return (x_rate, params_rate, z_rate, q_rate), signals

    def _gamma(self, bound: torch.Tensor) -> torch.Tensor | None:
        """``Γ_i`` from the bounds ``Π̄_i(x_i)`` when the residual carries it (``include_gamma``), else ``None``."""
        if not self.learning.include_gamma:
            return None
        return gamma(bound**2, self.input_bound, self.lc, self.mix_sq, self.num_neighbors)

    def _at(self, t: float | torch.Tensor, y: tuple[torch.Tensor, ...]) -> tuple:
        """``(error, params, F, G, x0_rate, x)`` at time ``t`` and joint state ``y``."""
        x, params, z, _ = y
        x0, x0_rate, _ = self.leader.evaluate(t, z)
        return self.error(x, x0), params, self.system.drift(x), self.system.input_matrix(x), x0_rate, x

    def residual_gradient(self, t: float | torch.Tensor, y: tuple[torch.Tensor, ...]) -> torch.Tensor:
        """``∂(½ e_i²)/∂θ_i = e_i Φ_i`` at the joint state ``y`` (the discrete laws' gradient), ``(B, N, p)``."""
        error, params, F, G, x0_rate, x = self._at(t, y)
        residual, _, regressor = self.learning_terms(
            error, params, F, G, x0_rate, self._gamma(self.uncertainty.bound(x)), self.regressor_mode
        )
        return residual[..., None] * regressor

    def regressor(self, t: torch.Tensor, y: tuple[torch.Tensor, ...], mode: str) -> torch.Tensor:
        """``Φ`` at the joint state ``y`` by ``mode`` (``analytic`` | ``autograd``); for tests and tools."""
        error, params, F, G, x0_rate, _ = self._at(t, y)
        return self.learning_terms(error, params, F, G, x0_rate, None, mode)[2]
