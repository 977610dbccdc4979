"""The utility (7): ``C_i = E_iᵀ Q E_i + u_iᵀ R_ii u_i + Σ_{j∈N_i} u_jᵀ R_ij u_j``, and the formulation it
belongs to: discounted or not, with or without a feedforward (docs/learning.md)."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from drcc_torch.errors import ConfigError
from drcc_torch.models.matrices import as_matrix, is_number, require_positive_definite

__all__ = ["Cost", "FEEDFORWARD"]

#: ``cost.feedforward``: ``none`` (the paper's formulation) or ``known`` (the leader's state known to every
#: follower; the penalised control is the learned feedback only)
FEEDFORWARD = ("none", "known")


@dataclass
class Cost:
    """Cost weights shared by all followers: ``Q (n, n)``, ``R_self (m, m)``, ``R_neighbor (m, m)``.

    The paper's numbers are ``Q = 10 I_2`` (printed as ``10 I_4``, DESIGN §7.3), ``R_ii = 0.01``,
    ``R_ij = 0.05``. ``Q`` and ``R_self`` must be symmetric positive definite, ``R_neighbor`` positive
    semidefinite (0 drops the neighbours' control penalty).

    ``discount`` ``γ ≥ 0``: the value ``V_i = ∫ e^{−γ(τ−t)} r_i dτ``, whose Bellman equation adds ``−γ V̂_i``
    to the residual (22) (Modares & Lewis 2014); 0 is the paper's undiscounted cost.
    ``feedforward``: ``none`` (the paper's), or ``known`` — the control is ``u_i = u_ff,i + μ_i`` with
    ``u_ff,i = G_i(x0)⁺(ẋ0 − F_i(x0))`` from the leader's state (assumed known to every follower), and the
    cost penalises the learned feedback ``μ_i`` (21) only, so it vanishes at consensus (Kamalapurkar et al. 2015).
    ``coupling_gain`` ``c > 0``: the plant receives ``c·μ_i`` (plus ``u_ff,i``) while the critic keeps learning
    the HJB of the greedy ``μ_i``; ``c ≥`` :attr:`~drcc_torch.models.topology.Topology.min_coupling_gain`
    gives the network the gain margin a follower's own design assumes (docs/learning.md). 1 is the paper's.
    """

    Q: torch.Tensor
    R_self: torch.Tensor
    R_neighbor: torch.Tensor
    discount: float = 0.0
    feedforward: str = "none"
    coupling_gain: float = 1.0

    def __post_init__(self) -> None:
        if not is_number(self.discount) or not self.discount >= 0:
            raise ConfigError("discount", f"must be a non-negative number, got {self.discount!r}")
        self.discount = float(self.discount)
        if self.feedforward not in FEEDFORWARD:
            raise ConfigError("feedforward", f"must be one of {FEEDFORWARD}, got {self.feedforward!r}")
        if not is_number(self.coupling_gain) or not self.coupling_gain > 0 or self.coupling_gain == float("inf"):
            raise ConfigError("coupling_gain", f"must be a positive finite number, got {self.coupling_gain!r}")
        self.coupling_gain = float(self.coupling_gain)

    @classmethod
    def from_spec(
        cls, Q: object, R_self: object, R_neighbor: object, state_dim: int, input_dim: int,
        discount: float = 0.0, feedforward: str = "none", coupling_gain: float = 1.0,
    ) -> "Cost":
        """Builds the matrices from scalars, flat lists (diagonals) or nested lists and validates them."""
        return cls(
            Q=require_positive_definite(as_matrix(Q, "Q", state_dim), "Q"),
            R_self=require_positive_definite(as_matrix(R_self, "R_self", input_dim), "R_self"),
            R_neighbor=require_positive_definite(as_matrix(R_neighbor, "R_neighbor", input_dim), "R_neighbor", semi=True),
            discount=discount, feedforward=feedforward, coupling_gain=coupling_gain,
        )
