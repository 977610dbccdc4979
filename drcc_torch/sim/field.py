"""One evaluation of the closed-loop vector field (DESIGN §3): plant, policy (21), residual (22), law (23).

Everything here is state-first (:mod:`drcc_torch.models.layout`), eager and compiled alike: vectors are
their components, each ``(N, B)``. The joint state is ``y = (x, θ, z, q, h)``: the ``n`` components of the
follower states, the ``p`` of the critic parameters, the leader's own state ``(k, B)``, the two running
integrals ``q = (∫‖E_i‖dt, ∫‖u_i‖²dt, ∫r_i dt)`` for the metrics and the learning law's own state ``h`` (the gain
``Γ_i`` ``(p, p, N, B)`` of least squares; empty for (23)), so that every quantity advances with the same scheme.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import torch

from drcc_torch.errors import ConfigError
from drcc_torch.models.cost import Cost
from drcc_torch.models.critics.base import Critic
from drcc_torch.models.excitation import Excitation
from drcc_torch.models.layout import (
    Vec,
    add,
    as_vec,
    dot,
    full,
    join,
    lin,
    lin_t,
    per_agent,
    quad,
    scale,
    shape,
    tile,
)
from drcc_torch.models.leaders import Leader
from drcc_torch.models.learning import LearningLaw, Points
from drcc_torch.models.per_element import entries, inverse, scalar, tile as tile_constants
from drcc_torch.models.systems import System
from drcc_torch.models.topology import Topology
from drcc_torch.models.uncertainty import Uncertainty, gamma

__all__ = [
    "ClosedLoop",
    "Signals",
    "Terms",
    "SPARSE_FROM",
    "auto_sparse",
    "auto_regressor",
    "tracking_error",
]

#: sim.sparse=auto: edge lists from this many followers on (and at most 10 % density); below it the dense
#: matrix product is faster (docs/decisions/2026-12-22-sparse-from.md)
SPARSE_FROM = 400

State = tuple  # (x, θ, z, q, h): components of x, of θ, the tensor z (k, B), components of q, a law's own state


#: the components whose constants may differ per batch element (:mod:`drcc_torch.models.per_element`)
TILED = ("system", "plant", "leader", "uncertainty", "excitation", "learning", "cost")


def _nonzero(v: float | torch.Tensor) -> bool:
    """Whether a constant's term is computed: a number unless 0, per-element values always."""
    return torch.is_tensor(v) or v != 0


def auto_sparse(topology: Topology) -> bool:
    """``sim.sparse=auto``: neighbour sums by edge lists for large sparse graphs."""
    return topology.num_agents >= SPARSE_FROM and topology.num_edges <= 0.1 * topology.num_agents**2


def auto_regressor(critic: Critic) -> str:
    """``learning.regressor=auto``: the analytic regressor where the critic is linear in its parameters."""
    return "analytic" if critic.linear_in_params else "autograd"


class Terms(NamedTuple):
    """The learning terms at one state: residual (22) ``(N, B)``, control (21) (``m`` components), the
    nominal error rate (6) (from :meth:`ClosedLoop.residual`) or the regressor ``Φ`` (from
    :meth:`ClosedLoop.learning_terms`), and the cost ``r_i`` (7) ``(N, B)``."""

    residual: torch.Tensor
    u: Vec
    rate: Vec
    cost: torch.Tensor


class Signals(NamedTuple):
    """What one evaluation computed, for recording: state-first here (vectors as components), ``(B, …)``
    tensors once recorded."""

    x0: Vec  # n components, (B,) or numbers
    error: Vec  # n components (N, B)
    u: Vec  # m components (N, B)
    residual: torch.Tensor  # (N, B)
    # what Π̄_i bounds (Assumption 1), (N, B): ‖Π_i(x_i)‖, or ‖Π_i(x_i) − Π_i(x0)‖ with a relative bound
    uncertainty: torch.Tensor
    bound: torch.Tensor  # Π̄_i, (N, B): of x_i, or of x_i − x0 with a relative bound
    regressor: Vec | None = (
        None  # Φ_i of (23) where the evaluation computed it (a continuous law), else None
    )


def tracking_error(x: Vec, x0: Vec) -> torch.Tensor:
    """``‖x_i − x_0‖``, ``(N, B)``, from the components of the followers' and the leader's states."""
    diff = [xk - x0k for xk, x0k in zip(x, x0)]
    return torch.sqrt(dot(diff, diff))


def _full(v: Vec, like: torch.Tensor) -> Vec:
    """A rate in the form of its state: every component a full ``(N, B)`` tensor (a stacked one already is)."""
    return v if torch.is_tensor(v) else tuple(full(c, like) for c in v)


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """The vector field ``f(t, y)`` of the joint plant–critic system, for all ``B × N`` at once; immutable
    (:meth:`replace` derives variants).

    Args:
        regressor: ``analytic`` or ``autograd`` (the builder resolves ``auto``: :func:`auto_regressor`).
        sparse: neighbour sums by edge lists (the builder resolves ``auto``: :func:`auto_sparse`).
        learn_mask: ``(B,)``, 1 where a batch element learns and 0 where its critic stays frozen (the
            frozen-critic ablation runs as extra elements of the same batch); ``None``: all learn.
        plant: the real plant's ``F`` and ``G`` in (1) where they differ from the model ``system`` (model
            error); ``None``: the plant is the model. ``system`` is what the controller knows: the policy (21),
            the residual (22) and its regressor, the extrapolation points, the feedforward, ``Ḡ`` of ``Γ_i``
            and the baselines' linearisation use it; the plant's own maps enter the state's rate only.
    """

    system: System
    topology: Topology
    leader: Leader
    critic: Critic
    cost: Cost
    learning: LearningLaw
    uncertainty: Uncertainty
    excitation: Excitation
    regressor: str = "analytic"
    sparse: bool = False
    dtype: torch.dtype = torch.float64
    device: torch.device | str = "cpu"
    learn_mask: torch.Tensor | None = None
    plant: System | None = None

    def __post_init__(self) -> None:
        n = self.system.state_dim
        if self.leader.state_dim != n:
            raise ConfigError(
                "leader", f"leader state has dimension {self.leader.state_dim}, the system {n}"
            )
        if self.critic.state_dim != n:
            raise ConfigError(
                "critic", f"critic is built for n = {self.critic.state_dim}, the system has n = {n}"
            )
        if self.regressor not in ("analytic", "autograd"):
            raise ConfigError(
                "learning.regressor", f"must be analytic or autograd here, got {self.regressor!r}"
            )
        if self.regressor == "analytic" and not self.critic.linear_in_params:
            raise ConfigError(
                "learning.regressor",
                f"'analytic' needs a linear-in-parameter critic; use 'autograd' for {type(self.critic).__name__}",
            )
        if (
            self.learning.learns
            and self.learning.projection is not None
            and not hasattr(self.critic, "project")
        ):
            raise ConfigError(
                "learning.projection",
                f"needs a quadratic critic (P(θ) ⪰ εI); {type(self.critic).__name__} has none",
            )
        if self.cost.feedforward == "observer" and not hasattr(self.leader, "exo_dim"):
            raise ConfigError(
                "cost.feedforward",
                "'observer' estimates a leader generated by an exosystem (v0' = S v0, "
                f"x0 = C v0): use leader=paper_exosystem or leader=linear, not {type(self.leader).__name__}",
            )
        if self.plant is not None and (
            self.plant.state_dim != n or self.plant.input_dim != self.system.input_dim
        ):
            raise ConfigError(
                "plant",
                f"the plant has n = {self.plant.state_dim}, m = {self.plant.input_dim}; "
                f"the model n = {n}, m = {self.system.input_dim}",
            )
        if not isinstance(self.sparse, bool):
            raise TypeError(
                f"ClosedLoop: sparse must be a bool (the builder resolves sim.sparse), got {self.sparse!r}"
            )
        kw = {"dtype": self.dtype, "device": self.device}
        for name in ("system", "plant", "leader", "critic", "uncertainty", "excitation"):
            if getattr(self, name) is not None:
                getattr(self, name).to(**kw)
        derived = {
            "graph": self.topology.ops(self.dtype, self.device, self.sparse),
            # the cost matrices as numbers: constants of the equations (folded into compiled code, zeros skipped)
            # (an entry that differs between batch elements as its (B,) tensor: a batched sweep's per-element cost)
            "Q": entries(self.cost.Q),
            "R_self": entries(self.cost.R_self),
            "R_neighbor": entries(self.cost.R_neighbor),
            "minus_R_inv": entries(-inverse(self.cost.R_self)),  # −R⁻¹ of (21)
            "discount": scalar(self.cost.discount),
            "_feedforward": self.cost.feedforward != "none",
            "coupling_gain": scalar(self.cost.coupling_gain),
            # the distributed leader observer's gain κ (cost.feedforward=observer), else None
            "_kappa": scalar(self.cost.observer_gain)
            if self.cost.feedforward == "observer"
            else None,
            "input_bound_sq": per_agent(torch.as_tensor(self.system.input_bound).to(**kw)) ** 2,
            "_mask": None if self.learn_mask is None else torch.as_tensor(self.learn_mask).to(**kw),
            # the extrapolation points' offsets, n components (N, M), each its own storage (compiled loops
            # reject aliased constants)
            "_offsets": (
                tuple(
                    o.clone()
                    for o in self.learning.offsets(self.num_agents, n, self.dtype, self.device)
                )
                if self.learning.points
                else None
            ),
            # the plant's components for the batch tiled over the extrapolation points
            "_point_components": tuple(
                tile_constants(c, self.learning.points + 1).to(**kw) if self.learning.points else c
                for c in (self.system, self.uncertainty)
            ),
        }
        for key, value in derived.items():
            object.__setattr__(self, key, value)

    def replace(self, **changes) -> "ClosedLoop":
        """A new field with some components or settings replaced (the others shared)."""
        return dataclasses.replace(self, **changes)

    def tiled(self, count: int) -> "ClosedLoop":
        """This field for ``count`` copies of the batch side by side (element ``m·B + b`` is ``b``): the
        components' per-element constants repeated (:func:`~drcc_torch.models.per_element.tile`); the others
        shared."""
        return self.replace(**{name: tile_constants(getattr(self, name), count) for name in TILED})

    @property
    def state_dim(self) -> int:
        return self.system.state_dim

    @property
    def input_dim(self) -> int:
        return self.system.input_dim

    @property
    def num_agents(self) -> int:
        return self.topology.num_agents

    def leader_init(self, batch_size: int) -> torch.Tensor:
        """The leader part ``z`` of the joint state at ``t = 0``, public ``(B, k)``; with the leader observer
        (``cost.feedforward=observer``) followed by the followers' estimates ``η_i(0) = 0``, ``(B, k + k·N)``
        (``η_{i,c}`` at ``k + c·N + i``)."""
        z = self.leader.init_state(batch_size, self.dtype, self.device)
        if self._kappa is None:
            return z
        return torch.cat((z, z.new_zeros(batch_size, z.shape[1] * self.num_agents)), 1)

    def _leader(
        self, t: float | torch.Tensor, z: torch.Tensor
    ) -> tuple[Vec, Vec, torch.Tensor, Vec, Vec]:
        """``(x0, ẋ0, ż, x̂0, ẋ̂0)`` from the state-first leader part ``z``: the leader's output and its rate,
        the rate of ``z``, and the leader's state as the followers know it — ``x0`` itself, or with the
        observer each follower's estimate ``x̂0,i = C η_i`` (``n`` components ``(N, B)``) and ``C S η_i``."""
        if self._kappa is None:
            x0, x0_rate, z_rate = self.leader.evaluate(t, z)
            return x0, x0_rate, z_rate, x0, x0_rate
        k, N = self.leader.exo_dim, self.num_agents
        x0, x0_rate, z_rate = self.leader.evaluate(t, z[:k])
        eta = z[k:].view(k, N, -1)
        v0 = tuple(z[:k].unbind(0))
        # η̇_i = S η_i − κ (Σ_j a_ij (η_i − η_j) + c_i (η_i − v0)): (3)'s map applied to the estimates
        disagreement = self.graph.error(tuple(eta.unbind(0)), v0)
        eta_rate = tuple(
            full(a, d) - self._kappa * d for a, d in zip(lin(self.leader.S_rows, eta), disagreement)
        )
        hat, hat_rate = self.leader.outputs(eta)
        return (
            x0,
            x0_rate,
            torch.cat((z_rate, torch.stack(eta_rate).view(k * N, -1))),
            hat,
            hat_rate,
        )

    # -- the equations, each once -------------------------------------------------------------------------
    def policy(self, error: Vec, params: Vec, G: Sequence[Vec]) -> tuple[Vec, Vec]:
        """(21): ``u_i = −(d_i + c_i)/2 · R⁻¹ G_iᵀ ∇V̂_i`` (``m`` components) and ``∇V̂_i`` (19)."""
        grad_v = self.critic.grad_sf(error, params)
        like = error[0]
        u = tuple(
            full(self.graph.half_lc * c, like) for c in lin(self.minus_R_inv, lin_t(G, grad_v))
        )
        return u, grad_v

    def feedforward(self, x0: Vec, x0_rate: Vec, like: torch.Tensor) -> Vec | None:
        """``u_ff,i = G_i(x0)⁺ (ẋ0 − F_i(x0))`` (``cost.feedforward=known``; ``m`` components ``(N, B)``),
        the control that keeps follower ``i`` on the leader's trajectory; ``None`` in the paper's formulation.
        Exact where ``ẋ0 − F_i(x0)`` lies in the range of ``G_i(x0)`` (the arms, with the consistent leader)."""
        if not self._feedforward:
            return None
        xl = tuple(full(c, like) for c in x0)  # every follower's copy of the leader's state
        gap = tuple(r - f for r, f in zip(x0_rate, self.system.drift_sf(xl)))
        G = self.system.input_matrix_sf(xl)
        if self.input_dim == 1:  # G⁺ = Gᵀ / (GᵀG)
            col = [row[0] for row in G]
            return (full(dot(col, gap) / dot(col, col), like),)
        Gs = torch.stack([torch.stack([full(g, like) for g in row]) for row in G]).permute(
            2, 3, 0, 1
        )  # (N, B, n, m)
        u = torch.linalg.pinv(Gs) @ torch.stack([full(g, like) for g in gap], -1).unsqueeze(-1)
        return tuple(u[..., 0].permute(2, 0, 1))

    def residual(
        self,
        error: Vec,
        params: Vec,
        F: Vec,
        G: Sequence[Vec],
        x0_rate: Vec,
        gam: torch.Tensor | None,
        detach_neighbors: bool = False,
        u_ff: Vec | None = None,
    ) -> Terms:
        """Residual (22) ``(N, B)``, control (21) (plus ``u_ff``, the feedforward, where given), nominal
        error rate (6) and cost ``r_i`` (7) of the learned feedback, the discounted Bellman equation's
        ``−γ V̂_i`` included where ``cost.discount > 0``. With a coupling gain ``c ≠ 1`` the control and the
        cost are those of the applied ``c·μ_i``; the residual and the error rate are the greedy policy's.

        ``detach_neighbors``: the neighbours' controls enter as constants (for the autograd regressor of
        (23)); the numbers are the same either way."""
        mu, grad_v = self.policy(error, params, G)
        mu_nb = tuple(c.detach() for c in mu) if detach_neighbors else mu
        u, u_nb = (
            (mu, mu_nb)
            if u_ff is None
            else (tuple(a + b for a, b in zip(v, u_ff)) for v in (mu, mu_nb))
        )
        own_rate = tuple(add(f, g) for f, g in zip(F, lin(G, u)))  # nominal plant (5)
        nb_rate = tuple(add(f, g) for f, g in zip(F, lin(G, u_nb))) if detach_neighbors else None
        error_rate = self.graph.error(own_rate, x0_rate, nb_rate)  # (6): the derivative of (3)
        state_cost = quad(error, self.Q)
        control_cost = quad(mu, self.R_self) + self.graph.mix_mask(quad(mu_nb, self.R_neighbor))
        cost = state_cost + control_cost
        residual = cost + dot(grad_v, error_rate)
        if _nonzero(self.discount):
            residual = residual - self.discount * self.critic.value_sf(error, params)
        c = self.coupling_gain
        if (
            torch.is_tensor(c) or c != 1.0
        ):  # the plant receives c·μ: its control and the cost it pays; the residual stays greedy
            u = (
                tuple(c * a for a in mu)
                if u_ff is None
                else tuple(c * a + b for a, b in zip(mu, u_ff))
            )
            cost = state_cost + (c * c) * control_cost
        return Terms(residual if gam is None else residual + gam, u, error_rate, cost)

    def learning_terms(
        self,
        error: Vec,
        params: Vec,
        F: Vec,
        G: Sequence[Vec],
        x0_rate: Vec,
        gam: torch.Tensor | None,
        mode: str,
        u_ff: Vec | None = None,
    ) -> Terms:
        """``(e, u, Φ, r)``: residual (22), control (21), regressor ``Φ = ∂e/∂θ`` of (23) by ``analytic``
        (``∇σ(E) Ė``, ``− γ σ(E)`` when discounted) or ``autograd`` (one backward pass: each ``e_{i,b}``
        depends on ``θ_{i,b}`` only), and the cost ``r`` (:meth:`residual`)."""
        if mode == "analytic":
            residual, u, error_rate, cost = self.residual(
                error, params, F, G, x0_rate, gam, u_ff=u_ff
            )
            regressor = self.critic.feature_jvp_sf(error, error_rate)
            if _nonzero(self.discount):
                regressor = [
                    a - self.discount * b for a, b in zip(regressor, self.critic.features_sf(error))
                ]
            return Terms(residual, u, regressor, cost)

        def residual_of(theta: torch.Tensor) -> tuple[torch.Tensor, tuple]:
            terms = self.residual(
                error, as_vec(theta, params), F, G, x0_rate, gam, detach_neighbors=True, u_ff=u_ff
            )
            return terms.residual, (tuple(c.detach() for c in terms.u), terms.cost.detach())

        theta = join(params)
        if torch.compiler.is_compiling():
            # inside sim.compile's graph: torch.func.vjp, which compiles (torch.autograd.grad does not);
            # the same numbers as the eager branch below, which is about a third faster run eagerly
            residual, pullback, (u, cost) = torch.func.vjp(residual_of, theta, has_aux=True)
            (regressor,) = pullback(torch.ones_like(residual))
            return Terms(residual, u, as_vec(regressor, params), cost)
        with torch.enable_grad():
            theta = theta.detach().requires_grad_(True)
            residual, (u, cost) = residual_of(theta)
            (regressor,) = torch.autograd.grad(residual.sum(), theta)
        return Terms(residual.detach(), u, as_vec(regressor, params), cost)

    def at_points(
        self,
        x: Vec,
        params: Vec,
        x0: Vec,
        x0_rate: Vec,
        u_ff: Vec | None = None,
        x0_known: Vec | None = None,
    ) -> tuple[Terms, Points]:
        """Residual (22), control (21) and regressor at the current state, and (:class:`~drcc_torch.models.
        learning.Points`) residual and regressor at the state and the learning law's ``M`` extrapolation
        points of the joint follower state (offsets around the leader or the current states), under the
        current critics: one evaluation with the batch tiled ``M + 1`` times, the state first (:func:`~drcc_torch.models.layout.tile`), which costs about what one evaluation at
        the state costs where per-operation overhead dominates. ``x0_known``: the leader's state as the followers
        know it (the observer's estimates), the points' centre with ``center=leader`` (default ``x0``)."""
        like = x[0]
        (N, B), M = shape(like), self.learning.points
        center = x if self.learning.center == "state" else (x0 if x0_known is None else x0_known)
        xs = tuple(
            torch.cat((xk, (full(c, like).unsqueeze(1) + o.unsqueeze(-1)).reshape(N, M * B)), -1)
            for xk, c, o in zip(x, center, self._offsets)
        )
        x0s, x0_rates = (tuple(tile(c, M + 1, B) for c in v) for v in (x0, x0_rate))
        ps = (
            tile(params, M + 1, B)
            if torch.is_tensor(params)
            else tuple(tile(c, M + 1, B) for c in params)
        )
        system, uncertainty = self._point_components
        gam = self.gamma(uncertainty.bound_at(xs, x0s))
        error = self.graph.error(xs, x0s)
        u_ffs = None if u_ff is None else tuple(tile(c, M + 1, B) for c in u_ff)
        residual, u, regressor, cost = self.learning_terms(
            error,
            ps,
            system.drift_sf(xs),
            system.input_matrix_sf(xs),
            x0_rates,
            gam,
            self.regressor,
            u_ff=u_ffs,
        )

        def part(v: Vec, keep: slice) -> Vec:
            return v[..., keep] if torch.is_tensor(v) else tuple(c[..., keep] for c in v)

        here = slice(0, B)
        return Terms(
            residual[:, here], part(u, here), part(regressor, here), cost[:, here]
        ), Points(residual, regressor, M)

    def safeguard(self, params: torch.Tensor) -> torch.Tensor:
        """The learning law's safeguards on stacked parameters ``(p, N, B)``: ``‖θ_i‖ ≤ weight_bound``
        (scaled back), then ``P(θ_i) ⪰ projection·I`` (a quadratic critic's eigenvalues clipped)."""
        law = self.learning
        if law.weight_bound is not None:
            norm = torch.linalg.vector_norm(params, dim=0)
            params = params * torch.clamp(law.weight_bound / norm.clamp_min(1e-300), max=1.0)
        if law.projection is not None:
            params = self.critic.project(params, law.projection)
        return params

    def gamma(self, bound: torch.Tensor) -> torch.Tensor | None:
        """``Γ_i`` (DESIGN §7.5) from the bounds ``Π̄_i`` (``Uncertainty.bound_at``) when the residual carries
        it (``include_gamma``), else ``None``."""
        return (
            gamma(bound**2, self.input_bound_sq, self.graph)
            if self.learning.include_gamma
            else None
        )

    # -- the vector field ---------------------------------------------------------------------------------
    def _at(self, t: float | torch.Tensor, y: State):
        """What every evaluation needs at time ``t`` and joint state ``y``; ``u_ff`` the feedforward (or ``None``)."""
        x, params, z = y[:3]
        x0, x0_rate, z_rate, hat, hat_rate = self._leader(t, z)
        u_ff = self.feedforward(hat, hat_rate, x[0])
        return (
            x,
            params,
            x0,
            x0_rate,
            z_rate,
            self.graph.error(x, x0),
            self.system.drift_sf(x),
            self.system.input_matrix_sf(x),
            u_ff,
            hat,
        )

    def __call__(self, t: float | torch.Tensor, y: State) -> tuple[State, Signals]:
        x, params, x0, x0_rate, z_rate, error, F, G, u_ff, hat = self._at(t, y)
        like = x[0]
        pi = self.uncertainty.perturbation_sf(x)
        bound = self.uncertainty.bound_at(x, x0)
        law, gain = self.learning, y[4]
        if law.learns and not law.discrete:
            if (
                law.points
            ):  # the state and the extrapolation points in one evaluation (Γ_i included there)
                (residual, u, regressor, cost), points = self.at_points(
                    x, params, x0, x0_rate, u_ff, hat
                )
            else:
                residual, u, regressor, cost = self.learning_terms(
                    error, params, F, G, x0_rate, self.gamma(bound), self.regressor, u_ff
                )
                points = None
            params_rate, gain_rate = law.rates(residual, regressor, gain, points)
            params_rate, gain_rate = law.robust(params_rate, gain_rate, params, residual, points)
            if self._mask is not None:  # the frozen elements of the ablation
                params_rate, gain_rate = (
                    scale(self._mask, params_rate),
                    tuple(self._mask * g for g in gain_rate),
                )
            params_rate = _full(params_rate, like)
        else:  # frozen, or a discrete law (its update is applied between steps): θ̇ = 0
            residual, u, _, cost = self.residual(
                error, params, F, G, x0_rate, self.gamma(bound), u_ff=u_ff
            )
            regressor = None
            params_rate = _full(scale(torch.zeros_like(like), params), like)
            gain_rate = tuple(torch.zeros_like(g) for g in gain)
        probe = self.excitation.value(t)
        if self.plant is not None:  # model error: the real plant's own F and G
            F, G = self.plant.drift_sf(x), self.plant.input_matrix_sf(x)
        # the real plant (1): Π, the probe and a plant that differs from the model enter here only
        x_rate = tuple(
            full(add(f, g), like)
            for f, g in zip(F, lin(G, [add(add(uj, probe), pj) for uj, pj in zip(u, pi)]))
        )
        q_rate = (
            torch.sqrt(dot(error, error)),
            full(dot(u, u), like),
            full(cost, like),
        )  # the metrics' integrals
        signals = Signals(
            x0, error, u, residual, self.uncertainty.bounded_norm(x, x0, pi), bound, regressor
        )
        return (x_rate, params_rate, z_rate, q_rate, gain_rate), signals

    def residual_gradient(self, t: float | torch.Tensor, y: State) -> Vec:
        """``∂(½ e_i²)/∂θ_i = e_i Φ_i`` at the joint state ``y`` (the discrete laws' gradient), ``p`` components."""
        x, params, x0, x0_rate, _, error, F, G, u_ff, _ = self._at(t, y)
        residual, _, regressor, _ = self.learning_terms(
            error,
            params,
            F,
            G,
            x0_rate,
            self.gamma(self.uncertainty.bound_at(x, x0)),
            self.regressor,
            u_ff,
        )
        return scale(residual, regressor)

    def regressor_at(self, t: float | torch.Tensor, y: State, mode: str) -> Vec:
        """``Φ`` at the joint state ``y`` by ``mode`` (``analytic`` | ``autograd``), without ``Γ``; for tests and tools."""
        x, params, x0, x0_rate, _, error, F, G, u_ff, _ = self._at(t, y)
        return self.learning_terms(error, params, F, G, x0_rate, None, mode, u_ff)[2]
