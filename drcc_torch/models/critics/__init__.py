"""Critics: value-function approximators that learn online by (23)."""

from drcc_torch.models.critics.base import Critic
from drcc_torch.models.critics.mlp import MLPCritic
from drcc_torch.models.critics.module import ModuleCritic
from drcc_torch.models.critics.polynomial import PolynomialCritic
from drcc_torch.models.critics.quadratic import QuadraticCritic

__all__ = ["Critic", "QuadraticCritic", "PolynomialCritic", "MLPCritic", "ModuleCritic"]
