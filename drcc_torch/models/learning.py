"""The critic learning law (23): normalised gradient descent on ``½ e_ic²`` of the residual (22)."""

from __future__ import annotations

import torch

from drcc_torch.errors import ConfigError
from drcc_torch.models.layout import Vec, dot, scale
from drcc_torch.models.matrices import is_number

__all__ = ["LearningLaw", "NormalizedGradient", "Adam", "Frozen", "REGRESSORS"]

REGRESSORS = ("auto", "analytic", "autograd")


class LearningLaw:
    """Base of the learning laws. Continuous laws (``discrete = False``) give ``θ̇`` to the integrator;
    discrete ones update ``θ`` between integrator steps from the gradient ``e_i Φ_i`` of ``½ e_i²``; a law
    with ``learns = False`` holds ``θ`` fixed (:class:`Frozen`). Everything is state-first
    (:mod:`drcc_torch.models.layout`): the residual ``(N, B)``, ``θ`` and ``Φ`` as ``p`` components ``(N, B)``
    (a discrete law's update sees them stacked, ``(p, N, B)``)."""

    discrete: bool = False
    learns: bool = True
    include_gamma: bool = True
    regressor: str = "auto"

    def _common(self, include_gamma: bool, regressor: str) -> None:
        if not isinstance(include_gamma, bool):
            raise ConfigError("include_gamma", f"must be true or false, got {include_gamma!r}")
        if regressor not in REGRESSORS:
            raise ConfigError("regressor", f"must be one of {REGRESSORS}, got {regressor!r}")
        self.include_gamma = include_gamma
        self.regressor = regressor

    def param_rate(self, residual: torch.Tensor, regressor: Vec) -> Vec:
        """A continuous law's ``θ̇`` (``p`` components) from the residual ``e (N, B)`` and the regressor ``Φ``."""
        raise NotImplementedError


class NormalizedGradient(LearningLaw):
    """``θ̇_i = −α e_i Φ_i / (1 + Φ_iᵀ Φ_i)²`` (23).

    Args:
        alpha: the learning rate ``α_c > 0`` (the paper uses 1).
        include_gamma: add ``Γ_i`` to the residual (22) — the robust problem the value function
            describes (DESIGN §7.4); ``False`` is (22) as printed.
        regressor: ``analytic`` (``Φ = ∇σ(E) Ė``, linear-in-parameter critics only), ``autograd``
            (``∂e_i/∂θ_i`` by one backward pass with the neighbours' controls detached) or ``auto``
            (analytic where the critic has it, else autograd).
    """

    def __init__(self, alpha: float = 1.0, include_gamma: bool = True, regressor: str = "auto") -> None:
        if not is_number(alpha) or not alpha > 0:
            raise ConfigError("alpha", f"must be a positive number, got {alpha!r}")
        self._common(include_gamma, regressor)
        self.alpha = float(alpha)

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

    def __init__(
        self, lr: float = 1e-3, betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-8,
        include_gamma: bool = True, regressor: str = "auto", alpha: float | None = None,
    ) -> None:
        # ``alpha`` belongs to (23); accepted and unused so that experiments that set learning.alpha
        # (experiment=vl2010) still compose with learning=adam
        if not is_number(lr) or not lr > 0:
            raise ConfigError("lr", f"must be a positive number, got {lr!r}")
        try:
            b1, b2 = (float(b) for b in betas)
        except (TypeError, ValueError):
            raise ConfigError("betas", f"must be two numbers in [0, 1), got {betas!r}") from None
        if not (0 <= b1 < 1 and 0 <= b2 < 1):
            raise ConfigError("betas", f"must be two numbers in [0, 1), got {betas!r}")
        if not is_number(eps) or not eps > 0:
            raise ConfigError("eps", f"must be a positive number, got {eps!r}")
        self._common(include_gamma, regressor)
        self.lr, self.betas, self.eps = float(lr), (b1, b2), float(eps)

    def init_state(self, params: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """``(m, v, count)``: first and second moments and the number of updates so far."""
        return (torch.zeros_like(params), torch.zeros_like(params), params.new_zeros(()))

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
