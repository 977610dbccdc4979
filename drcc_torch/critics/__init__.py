"""Critics: value-function approximators that learn online by (23)."""

from drcc_torch.critics.base import Critic
from drcc_torch.critics.quadratic import QuadraticCritic

__all__ = ["Critic", "QuadraticCritic"]
