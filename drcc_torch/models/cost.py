"""The utility (7): ``C_i = E_iᵀ Q E_i + u_iᵀ R_ii u_i + Σ_{j∈N_i} u_jᵀ R_ij u_j``."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from drcc_torch.models.matrices import as_matrix, require_positive_definite

__all__ = ["Cost"]


@dataclass
class Cost:
    """Cost weights shared by all followers: ``Q (n, n)``, ``R_self (m, m)``, ``R_neighbor (m, m)``.

    The paper's numbers are ``Q = 10 I_2`` (printed as ``10 I_4``, DESIGN §7.3), ``R_ii = 0.01``,
    ``R_ij = 0.05``. All three must be symmetric positive definite.
    """

    Q: torch.Tensor
    R_self: torch.Tensor
    R_neighbor: torch.Tensor

    @classmethod
    def from_spec(cls, Q: object, R_self: object, R_neighbor: object, state_dim: int, input_dim: int) -> "Cost":
        """Builds the matrices from scalars, flat lists (diagonals) or nested lists and validates them."""
        return cls(
            Q=require_positive_definite(as_matrix(Q, "Q", state_dim), "Q"),
            R_self=require_positive_definite(as_matrix(R_self, "R_self", input_dim), "R_self"),
            R_neighbor=require_positive_definite(
                as_matrix(R_neighbor, "R_neighbor", input_dim), "R_neighbor"
            ),
        )
