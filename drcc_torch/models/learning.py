"""The critic learning laws: (23), normalised gradient descent on ``½ e_ic²`` of the residual (22); Adam; least
squares with a gain matrix and Bellman-error extrapolation (LEARNING.md §3, docs/learning.md)."""

from __future__ import annotations

from typing import NamedTuple

import torch

from drcc_torch.errors import ConfigError
from drcc_torch.models.layout import COMPONENTS, Vec, dot, scale, shape
from drcc_torch.checks import boolean, non_negative, one_of, positive

__all__ = [
    "LearningLaw",
    "NormalizedGradient",
    "Adam",
    "Frozen",
    "LeastSquares",
    "Extrapolation",
    "REGRESSORS",
    "Points",
]

REGRESSORS = ("auto", "analytic", "autograd")


class LearningLaw:
    """Base of the learning laws, one protocol: a law's own state ``h`` (:meth:`init_state`: least squares'
    gain, Adam's moments, ``()`` for (23)) lives in the joint state's last slot, ``y = (x, θ, z, q, h)``.
    Continuous laws (``discrete = False``) give ``θ̇`` and ``ḣ`` to the integrator (:meth:`rates`); discrete
    ones update ``θ`` and ``h`` between integrator steps from the gradient ``e_i Φ_i`` of ``½ e_i²``
    (:meth:`update`; the integrator holds both over the step); a law with ``learns = False`` holds ``θ`` fixed
    (:class:`Frozen`). Everything is state-first (:mod:`drcc_torch.models.layout`): the residual ``(N, B)``,
    ``θ`` and ``Φ`` as ``p`` components ``(N, B)`` (a discrete law's update sees them stacked, ``(p, N, B)``)."""

    discrete: bool = False
    learns: bool = True
    #: whether the law integrates a ``p × p`` gain matrix per follower and batch element (:meth:`init_state`;
    #: the memory preflight counts it)
    has_gain: bool = False
    include_gamma: bool = True
    regressor: str = "auto"

    #: safeguards applied after every step (:meth:`safeguarded`): ``P(θ_i) ⪰ projection·I`` for a quadratic
    #: critic, ``‖θ_i‖ ≤ weight_bound``; ``None``: off
    projection: float | None = None
    weight_bound: float | None = None

    #: robust-adaptive modifications of a continuous law (Ioannou & Sun, *Robust Adaptive Control*, §8.5):
    #: σ-modification ``θ̇_i −= sigma·θ_i``, e-modification ``θ̇_i −= e_sigma·|e_i|·θ_i`` (leakage that vanishes
    #: with the residual), and a dead zone: no adaptation (``θ̇_i`` and the gain's rate 0) while every residual
    #: the law fits (the trajectory's and each extrapolation point's) is below ``dead_zone``; ``None``: off
    sigma: float | None = None
    e_sigma: float | None = None
    dead_zone: float | None = None
    modified: bool = False

    def _common(
        self,
        include_gamma: bool,
        regressor: str,
        projection: float | None = None,
        weight_bound: float | None = None,
        sigma: float | None = None,
        e_sigma: float | None = None,
        dead_zone: float | None = None,
    ) -> None:
        boolean("include_gamma", include_gamma)
        one_of("regressor", regressor, REGRESSORS)
        self.include_gamma = include_gamma
        self.regressor = regressor
        self.projection = None if projection is None else non_negative("projection", projection)
        self.weight_bound = None if weight_bound is None else positive("weight_bound", weight_bound)
        self.sigma = None if sigma is None else positive("sigma", sigma)
        self.e_sigma = None if e_sigma is None else positive("e_sigma", e_sigma)
        self.dead_zone = None if dead_zone is None else positive("dead_zone", dead_zone)
        #: whether a modification changes the rates (set once: :meth:`robust` runs at every evaluation)
        self.modified = self.learns and any(v is not None for v in (sigma, e_sigma, dead_zone))

    def robust(
        self,
        theta_rate: Vec,
        gain_rate: tuple[torch.Tensor, ...],
        params: Vec,
        residual: torch.Tensor,
        at_points: "Points | None",
    ) -> tuple[Vec, tuple[torch.Tensor, ...]]:
        """The rates of :meth:`rates` with the modifications of :attr:`sigma`, :attr:`e_sigma` and
        :attr:`dead_zone` (state-first: ``θ`` as ``p`` components ``(N, B)`` or stacked, the trajectory's residual
        ``e (N, B)``, the gain's rates ``(p, p, N, B)``)."""
        if not self.modified:
            return theta_rate, gain_rate
        if self.dead_zone is not None:
            e = residual.abs()
            if at_points is not None:  # the trajectory's and every point's residual
                N, B = shape(residual)
                e = at_points.residual.view(N, at_points.count + 1, B).abs().amax(1)
            on = (e > self.dead_zone).to(residual.dtype)
            theta_rate, gain_rate = scale(on, theta_rate), tuple(on * g for g in gain_rate)
        leak = self.sigma
        if self.e_sigma is not None:
            leak = self.e_sigma * residual.abs() + (0.0 if leak is None else leak)
        if leak is not None:
            pull = scale(leak, params)
            theta_rate = (
                (theta_rate - pull)
                if torch.is_tensor(theta_rate)
                else tuple(r - q for r, q in zip(theta_rate, pull))
            )
        return theta_rate, gain_rate

    @property
    def safeguarded(self) -> bool:
        """Whether a safeguard (projection, weight bound) acts after each step."""
        return self.learns and (self.projection is not None or self.weight_bound is not None)

    #: extrapolation points per follower (``M``): the field evaluates the residual and the regressor there too
    points: int = 0

    def param_rate(self, residual: torch.Tensor, regressor: Vec) -> Vec:
        """A continuous law's ``θ̇`` (``p`` components) from the residual ``e (N, B)`` and the regressor ``Φ``."""
        raise NotImplementedError

    def init_state(self, params: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """The law's own state ``h`` at ``t = 0`` from the initial parameters ``(B, N, p)``, public (batch
        first, each tensor's axes reversed inside the loop): ``()`` for laws without one; the gain's factor
        ``(B, N, p, p)`` of least squares; Adam's moments."""
        return ()

    def gain_metrics(self, state: tuple[torch.Tensor, ...]) -> dict[str, torch.Tensor]:
        """Diagnostics of the law's own state at the end of a run (public), each ``(B, N)``: none here."""
        return {}

    def rates(
        self,
        residual: torch.Tensor,
        regressor: Vec,
        gain: tuple[torch.Tensor, ...],
        at_points: "Points | None",
    ) -> tuple[Vec, tuple[torch.Tensor, ...]]:
        """``(θ̇, rate of the law's own state)``; ``at_points``: the residual and regressor at the
        extrapolation points (laws with :attr:`points`). The default: :meth:`param_rate`, no state."""
        return self.param_rate(residual, regressor), ()


class NormalizedGradient(LearningLaw):
    """``θ̇_i = −α e_i Φ_i / (1 + Φ_iᵀ Φ_i)²`` (23).

    Args:
        alpha: the learning rate ``α_c > 0`` (the paper uses 1).
        include_gamma: add ``Γ_i`` to the residual (22) — the robust problem the value function
            describes (DESIGN §7.4); ``False`` is (22) as printed.
        regressor: ``analytic`` (``Φ = ∇σ(E) Ė``, linear-in-parameter critics only), ``autograd``
            (``∂e_i/∂θ_i`` by one backward pass with the neighbours' controls detached) or ``auto``
            (analytic where the critic has it, else autograd).
        projection: keep a quadratic critic's ``P(θ_i) ⪰ projection·I`` (eigenvalues clipped after each
            step); ``None``: off.
        weight_bound: keep ``‖θ_i‖ ≤ weight_bound`` (scaled back after each step); ``None``: off.
        sigma: σ-modification ``θ̇_i −= σ θ_i`` (:class:`LearningLaw`); ``None``: off.
        e_sigma: e-modification ``θ̇_i −= σ_e |e_i| θ_i``; ``None``: off.
        dead_zone: no adaptation while every residual the law fits is below it; ``None``: off.
    """

    #: constants that may hold one value per batch element (:mod:`drcc_torch.models.per_element`)
    per_element = ("alpha",)

    def __init__(
        self,
        alpha: float = 1.0,
        include_gamma: bool = True,
        regressor: str = "auto",
        projection: float | None = None,
        weight_bound: float | None = None,
        sigma: float | None = None,
        e_sigma: float | None = None,
        dead_zone: float | None = None,
    ) -> None:
        self.alpha = positive("alpha", alpha)
        self._common(include_gamma, regressor, projection, weight_bound, sigma, e_sigma, dead_zone)

    def param_rate(self, residual: torch.Tensor, regressor: Vec) -> Vec:
        """(23)."""
        norm = 1.0 + dot(regressor, regressor)
        return scale(-self.alpha * residual / norm**2, regressor)


class Adam(LearningLaw):
    """``learning=adam``: one Adam step on ``½ e_i²`` per integrator step, the plant integrated with the
    critic held fixed over the step. Elementwise, so every ``(b, i)`` has its own moments; the update is
    ``torch.optim.Adam``'s (no weight decay, no amsgrad), written functionally so that it runs inside the
    compiled step and its moments live in the run's checkpoint.

    Args:
        lr: step size; betas: moment decay rates; eps: denominator offset.
    """

    discrete = True
    #: constants that may hold one value per batch element (:mod:`drcc_torch.models.per_element`)
    per_element = ("lr", "eps")

    def __init__(
        self,
        lr: float = 1e-3,
        betas: tuple[float, float] = (0.9, 0.999),
        eps: float = 1e-8,
        include_gamma: bool = True,
        regressor: str = "auto",
        projection: float | None = None,
        weight_bound: float | None = None,
    ) -> None:
        lr = positive("lr", lr)
        try:
            b1, b2 = (float(b) for b in betas)
        except (TypeError, ValueError):
            raise ConfigError("betas", f"must be two numbers in [0, 1), got {betas!r}") from None
        if not (0 <= b1 < 1 and 0 <= b2 < 1):
            raise ConfigError("betas", f"must be two numbers in [0, 1), got {betas!r}")
        eps = positive("eps", eps)
        self._common(include_gamma, regressor, projection, weight_bound)
        self.lr, self.betas, self.eps = lr, (b1, b2), eps

    def init_state(self, params: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """``(m, v, count)``: first and second moments ``(B, N, p)`` and the number of updates so far
        ``(B, N, 1)`` (one per element and follower, so that the state stacks, slices and masks as any other)."""
        return (
            torch.zeros_like(params),
            torch.zeros_like(params),
            params.new_zeros(*params.shape[:-1], 1),
        )

    def update(
        self, params: torch.Tensor, grad: torch.Tensor, state: tuple[torch.Tensor, ...]
    ) -> tuple[torch.Tensor, tuple[torch.Tensor, ...]]:
        m, v, count = state
        b1, b2 = self.betas
        count = count + 1
        m = b1 * m + (1 - b1) * grad
        v = b2 * v + (1 - b2) * grad * grad
        m_hat = m / (1 - b1**count)
        v_hat = v / (1 - b2**count)
        return params - self.lr * m_hat / (v_hat.sqrt() + self.eps), (m, v, count)


class Frozen(LearningLaw):
    """No learning: ``θ`` stays at its initial value (a frozen evaluation of a learned or initial critic).
    The residual (22) is still computed, with ``Γ_i`` as ``include_gamma`` says, for the record."""

    learns = False

    def __init__(self, include_gamma: bool = True) -> None:
        self._common(include_gamma, "auto")

    @classmethod
    def like(cls, law: LearningLaw) -> "Frozen":
        """The frozen counterpart of ``law`` (the same residual)."""
        return cls(include_gamma=law.include_gamma)


class Points(NamedTuple):
    """The residual and the regressor at the state and at ``M`` extrapolation points per follower: the batch
    axis holds ``M + 1`` tiles of ``B``, the state's first (element ``m·B + b``), ``residual (N, (M+1)·B)``,
    ``regressor`` ``p`` components alike."""

    residual: torch.Tensor
    regressor: Vec
    count: int


def _stack(v: Vec, like: torch.Tensor) -> torch.Tensor:
    return v if torch.is_tensor(v) else torch.stack([c.expand_as(like) for c in v])


class LeastSquares(LearningLaw):
    """Least squares with a gain matrix per follower (Bhasin et al. 2013; Kamalapurkar et al. 2016):

    ``θ̇_i = −η Γ_i Φ_i e_i / ρ_i``, ``ρ_i = 1 + ν Φ_iᵀ Γ_i Φ_i``,
    ``Γ̇_i = β Γ_i − η Γ_i Φ_i Φ_iᵀ Γ_i / ρ_i²``, ``Γ_i(0) = Γ0 I``.

    The integrated state is a factor ``L_i`` of the gain, ``Γ_i = L_i L_iᵀ``, advanced by
    ``L̇_i = (β/2) L_i − (η/2) Γ_i Φ_i (L_iᵀ Φ_i)ᵀ / ρ_i²``, whose ``L̇Lᵀ + LL̇ᵀ`` is the ``Γ̇_i`` above. The gain
    the law applies, ``Γ_i Φ_i = L_i (L_iᵀ Φ_i)``, is then symmetric positive semi-definite by construction at any
    horizon and ``ρ_i = 1 + ν ‖L_iᵀ Φ_i‖² ≥ 1``. Integrating ``Γ_i`` itself is not: the rounding of ``Γ̇_i``
    leaves an antisymmetric part ``A`` that obeys ``Ȧ = β A``, so that with forgetting on ``Γ_i`` turns indefinite
    after some tens of seconds, ``ρ_i`` crosses 0 and the weights blow up (docs/learning.md, "Gains that stay
    positive definite"). The forgetting term is switched off while ``tr Γ_i = ‖L_i‖_F² > Γ̄`` (``gain_bound``),
    which keeps every eigenvalue of ``Γ_i`` below ``Γ̄``. Checkpoints hold the factor (public layout:
    :meth:`gain_of`).

    Args:
        eta: the gain ``η`` on the trajectory's own residual.
        nu: the normalisation ``ν`` of ``ρ_i``.
        beta: the forgetting rate ``β``.
        gain_init: ``Γ0``, the initial gain ``Γ0 I``.
        gain_bound: ``Γ̄``, the trace above which forgetting is off.

    The other arguments (``include_gamma``, ``regressor``, ``projection``, ``weight_bound``, ``sigma``,
    ``e_sigma``, ``dead_zone``) are those of :class:`NormalizedGradient` (23).
    """

    eta_points: float = 0.0  # the extrapolated residuals' gain (:class:`Extrapolation`)
    has_gain = True
    #: constants that may hold one value per batch element (:mod:`drcc_torch.models.per_element`)
    per_element = ("eta", "nu", "beta", "gain_bound")

    def __init__(
        self,
        eta: float = 1.0,
        nu: float = 0.005,
        beta: float = 1.0,
        gain_init: float = 1.0,
        gain_bound: float = 10.0,
        include_gamma: bool = True,
        regressor: str = "auto",
        projection: float | None = None,
        weight_bound: float | None = None,
        sigma: float | None = None,
        e_sigma: float | None = None,
        dead_zone: float | None = None,
    ) -> None:
        self._common(include_gamma, regressor, projection, weight_bound, sigma, e_sigma, dead_zone)
        self.eta = non_negative("eta", eta)
        self.nu = non_negative("nu", nu)
        self.beta = non_negative("beta", beta)
        self.gain_init = positive("gain_init", gain_init)
        self.gain_bound = positive("gain_bound", gain_bound)

    def init_state(self, params: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """The factor ``√Γ0 I`` of ``Γ_i(0) = Γ0 I``, public ``(B, N, p, p)`` (:meth:`gain_of`)."""
        p = params.shape[-1]
        eye = torch.eye(p, dtype=params.dtype, device=params.device)
        return ((self.gain_init**0.5 * eye).expand(*params.shape[:-1], p, p).clone(),)

    def _normalised(
        self, factor: torch.Tensor, phi: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``(Γ Φ / ρ, Lᵀ Φ / ρ)`` for ``Φ (p, N, …, B)`` (``…``: the points' axis, if any) and the factor
        ``L (p, p, N, B)`` of ``Γ = L Lᵀ`` (rows first), ``ρ = 1 + ν ‖LᵀΦ‖²``."""
        if (
            shape(phi)[0] <= COMPONENTS
        ):  # small p: elementwise products (a few operations, fused when compiled)
            f = factor.view(*factor.shape[:3], *([1] * (phi.ndim - 3)), factor.shape[-1])
            v = (f * phi.unsqueeze(1)).sum(0)  # Lᵀ Φ
            g = (f * v.unsqueeze(0)).sum(1)  # L Lᵀ Φ = Γ Φ
        else:  # a network's hundreds of weights: batched matrix products
            v = torch.einsum("abnz,an...z->bn...z", factor, phi)
            g = torch.einsum("abnz,bn...z->an...z", factor, v)
        rho = 1.0 + self.nu * (v * v).sum(0)
        return g / rho, v / rho

    def rates(
        self,
        residual: torch.Tensor,
        regressor: Vec,
        gain: tuple[torch.Tensor, ...],
        at_points: Points | None,
    ) -> tuple[Vec, tuple[torch.Tensor, ...]]:
        """``(θ̇_i, (L̇_i,))`` of the class docstring (with :class:`Extrapolation`'s points where given)."""
        (L,) = gain  # (p, p, N, B)
        N, B = residual.shape
        if at_points is None:  # the trajectory alone
            g, v = self._normalised(L, _stack(regressor, residual))  # Γ Φ / ρ, Lᵀ Φ / ρ
            theta_rate = -self.eta * g * residual
            factor_rate = (-0.5 * self.eta) * g.unsqueeze(1) * v.unsqueeze(0)  # ½ η Γ Φ (LᵀΦ)ᵀ / ρ²
        else:  # the state's tile and the points', one tensor each
            M = at_points.count
            e = at_points.residual.view(N, M + 1, B)
            g, v = self._normalised(
                L, _stack(at_points.regressor, at_points.residual).view(-1, N, M + 1, B)
            )
            # the state's residual weighs η, each point's η_points / M (built without an in-place write: inside
            # a compiled loop, torch.export 2.13 cannot functionalize the constant such a write assigns)
            weight = torch.cat(
                (e.new_full((1, 1), self.eta), e.new_full((M, 1), self.eta_points / M))
            )
            theta_rate = -(g * (e * weight)).sum(2)
            if shape(g)[0] <= COMPONENTS:
                factor_rate = -0.5 * ((g * weight).unsqueeze(1) * v.unsqueeze(0)).sum(
                    3
                )  # ½ Σ w Γ Φ (LᵀΦ)ᵀ / ρ²
            else:
                factor_rate = -0.5 * torch.einsum("anmz,bnmz->abnz", g * weight, v)
        trace = (L * L).sum((0, 1))  # tr Γ = ‖L‖_F²
        factor_rate = factor_rate + (0.5 * self.beta * (trace <= self.gain_bound).to(L.dtype)) * L
        return (theta_rate if torch.is_tensor(regressor) else tuple(theta_rate.unbind(0))), (
            factor_rate,
        )

    @staticmethod
    def gain_of(factor: torch.Tensor) -> torch.Tensor:
        """The gain ``Γ = Uᵀ U`` from its factor in the public layout, ``U (…, p, p)``: the public layout reverses
        the state-first axes (:func:`~drcc_torch.sim.state.joint_internal`), so it holds ``U = Lᵀ``, an upper
        factor in the sense of ``torch.linalg.cholesky(Γ, upper=True)``."""
        return factor.mT @ factor

    def gain_metrics(self, state: tuple[torch.Tensor, ...]) -> dict[str, torch.Tensor]:
        """Diagnostics of the law's state (public, :meth:`gain_of`) at the end of a run, each ``(B, N)``:
        ``gain_min_eig``, the smallest eigenvalue of ``Γ_i`` (the square of the factor's smallest singular
        value: ``≥ 0`` by construction; near 0, the law has stopped learning in some direction), and
        ``gain_asymmetry``, ``‖Γ_i − Γ_iᵀ‖_F / ‖Γ_i‖_F`` of the gain it applies (rounding level)."""
        (U,) = state
        G = self.gain_of(U)
        norm = torch.linalg.matrix_norm(G).clamp_min(1e-300)
        return {
            "gain_min_eig": torch.linalg.svdvals(U)[..., -1] ** 2,
            "gain_asymmetry": torch.linalg.matrix_norm(G - G.mT) / norm,
        }


class Extrapolation(LeastSquares):
    """Bellman-error extrapolation (concurrent learning; Kamalapurkar, Walters & Dixon, Automatica 64, 2016):
    least squares on the trajectory's residual plus the residuals at ``M`` points of the joint follower
    state, evaluated under the current policies (the model is known), so that no probing signal is needed:

    ``θ̇_i = −Γ_i (η Φ_i e_i / ρ_i + (η_points / M) Σ_k Φ_i^k e_i^k / ρ_i^k)``, ``Γ̇_i`` (advanced as its factor)
    with the same extrapolated terms (:class:`LeastSquares` otherwise).

    The points are fixed for the run: ``M`` draws of an unscrambled Sobol sequence in the box
    ``[−radius, radius]^(N·n)`` of offsets of every follower's state, around the leader (``center=leader``:
    ``x_j = x_0 + δ_j``) or the followers' current states (``center=state``). One evaluation of the
    field at all ``M`` points is one batched call with ``M·B`` elements.

    Args:
        points: ``M``; radius: the box's half-width; center: ``leader`` | ``state``; eta_points: the gain
            ``η_points`` on the extrapolated residuals; the others as :class:`LeastSquares`.
    """

    #: per element as for :class:`LeastSquares`, but ``eta`` (it weighs the state's tile of the points)
    per_element = ("nu", "beta", "gain_bound")

    def __init__(
        self,
        points: int = 25,
        radius: float = 1.0,
        center: str = "leader",
        eta_points: float = 5.0,
        eta: float = 1.0,
        nu: float = 0.005,
        beta: float = 1.0,
        gain_init: float = 1.0,
        gain_bound: float = 10.0,
        include_gamma: bool = True,
        regressor: str = "auto",
        projection: float | None = None,
        weight_bound: float | None = None,
        sigma: float | None = None,
        e_sigma: float | None = None,
        dead_zone: float | None = None,
    ) -> None:
        super().__init__(
            eta,
            nu,
            beta,
            gain_init,
            gain_bound,
            include_gamma,
            regressor,
            projection,
            weight_bound,
            sigma,
            e_sigma,
            dead_zone,
        )
        if isinstance(points, bool) or not isinstance(points, int) or points < 1:
            raise ConfigError("points", f"must be an integer >= 1, got {points!r}")
        if center not in ("leader", "state"):
            raise ConfigError("center", f"must be leader or state, got {center!r}")
        self.points = points
        self.radius = positive("radius", radius)
        self.center = center
        self.eta_points = non_negative("eta_points", eta_points)

    def offsets(
        self, num_agents: int, state_dim: int, dtype: torch.dtype, device: torch.device | str
    ) -> torch.Tensor:
        """The points' offsets ``δ``, state-first ``(n, N, M)``."""
        draw = torch.quasirandom.SobolEngine(num_agents * state_dim, scramble=False).draw(
            self.points, dtype=torch.float64
        )
        offsets = self.radius * (2.0 * draw - 1.0)  # (M, N·n) in [−r, r]
        return (
            offsets.view(self.points, num_agents, state_dim)
            .permute(2, 1, 0)
            .to(dtype=dtype, device=device)
            .contiguous()
        )
