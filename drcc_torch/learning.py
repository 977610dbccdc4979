"""The critic learning law (23): normalised gradient descent on ``½ e_ic²`` of the residual (22)."""

from __future__ import annotations

import torch

from drcc_torch.errors import ConfigError
from drcc_torch.matrices import is_number

__all__ = ["NormalizedGradient", "REGRESSORS"]

REGRESSORS = ("auto", "analytic", "autograd")


class NormalizedGradient:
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
            raise ConfigError("learning.alpha", f"must be a positive number, got {alpha!r}")
        if not isinstance(include_gamma, bool):
            raise ConfigError("learning.include_gamma", f"must be true or false, got {include_gamma!r}")
        if regressor not in REGRESSORS:
            raise ConfigError("learning.regressor", f"must be one of {REGRESSORS}, got {regressor!r}")
        self.alpha = float(alpha)
        self.include_gamma = include_gamma
        self.regressor = regressor

    def param_rate(self, residual: torch.Tensor, regressor: torch.Tensor) -> torch.Tensor:
        """``(B, N), (B, N, p) -> (B, N, p)``."""
        norm = 1.0 + (regressor * regressor).sum(-1)
        return (-self.alpha * residual / norm**2)[..., None] * regressor
