"""The paper's quadratic critic ``V̂ = Wᵀσ(E)`` (18) for any state dimension ``n``.

Basis order (DESIGN §4): all squares ``E_k²`` in order, then the cross terms ``E_k E_l`` (``k < l``) in
lexicographic order; for ``n = 2`` exactly ``[E1², E2², E1E2]``. ``V̂ = Eᵀ P E`` with ``P_kk = W_k`` and
``P_kl = P_lk = W_kl / 2``, so ``∇V̂ = 2 P E`` (19).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from drcc_torch.models.critics.base import Critic
from drcc_torch.models.layout import Vec, muladd
from drcc_torch.errors import ConfigError

__all__ = ["QuadraticCritic"]


class QuadraticCritic(Critic):
    """Quadratic basis over an ``n``-dimensional error; ``p = n (n + 1) / 2`` weights.

    Args:
        state_dim: ``n``.
        init_weights: initial weights, a scalar (every weight), a list of length ``p`` (every agent) or a
            ``(N, p)`` nested list (one row per agent).
    """

    linear_in_params = True

    def __init__(self, state_dim: int, init_weights: float | Sequence = 1.0) -> None:
        super().__init__()
        if int(state_dim) < 1:
            raise ConfigError("state_dim", f"must be a positive integer, got {state_dim!r}")
        n = self.state_dim = int(state_dim)
        self.num_params = n + n * (n - 1) // 2
        rows, cols = torch.triu_indices(n, n, offset=1)
        # own storage each (triu_indices returns two views of one tensor; compiled loops reject aliased inputs)
        self.register_buffer("_rows", rows.clone(), persistent=False)
        self.register_buffer("_cols", cols.clone(), persistent=False)
        self._pairs = list(
            zip(rows.tolist(), cols.tolist())
        )  # (k, l), k < l: the order of the cross terms
        self.init_weights = init_weights

    def basis_names(self) -> list[str]:
        """Human-readable names of ``σ``, in order (``E1^2``, …, ``E1E2``, …)."""
        sq = [f"E{k + 1}^2" for k in range(self.state_dim)]
        cross = [f"E{k + 1}E{l + 1}" for k, l in zip(self._rows.tolist(), self._cols.tolist())]
        return sq + cross

    def initial_params(self, batch_size: int, num_agents: int) -> torch.Tensor:
        w = _weights_table(self.init_weights, num_agents, self.num_params)
        return w.expand(batch_size, num_agents, self.num_params).clone()

    def features(self, error: torch.Tensor) -> torch.Tensor:
        """``σ(E)``: ``(..., n) -> (..., p)``."""
        cross = error[..., self._rows] * error[..., self._cols]
        return torch.cat((error**2, cross), dim=-1)

    def value(self, error: torch.Tensor, params: torch.Tensor) -> torch.Tensor:
        return (self.features(error) * params).sum(-1)

    def matrix(self, params: torch.Tensor) -> torch.Tensor:
        """The symmetric ``P`` with ``V̂ = Eᵀ P E``: ``(..., p) -> (..., n, n)``."""
        n = self.state_dim
        P = torch.diag_embed(params[..., :n])
        if n > 1:
            half = 0.5 * params[..., n:]
            P = P.clone()
            P[..., self._rows, self._cols] = half
            P[..., self._cols, self._rows] = half
        return P

    def weights_of(self, P: torch.Tensor) -> torch.Tensor:
        """The inverse of :meth:`matrix`: the weights ``(..., p)`` of a symmetric ``P (..., n, n)``."""
        return torch.cat(
            (torch.diagonal(P, dim1=-2, dim2=-1), 2.0 * P[..., self._rows, self._cols]), -1
        )

    def project(self, params: torch.Tensor, eps: float) -> torch.Tensor:
        """``θ`` with ``P(θ) ⪰ eps·I``: the eigenvalues of ``P`` clipped at ``eps`` (the nearest such matrix in the
        Frobenius norm); stacked state-first ``(p, ...)`` in and out."""
        P = self.matrix(params.movedim(0, -1))
        lam, V = torch.linalg.eigh(P)
        P = (V * lam.clamp_min(eps).unsqueeze(-2)) @ V.transpose(-1, -2)
        return self.weights_of(P).movedim(-1, 0)

    def value_min_eig(self, params: Vec) -> torch.Tensor:
        """``λmin(P(θ))`` state-first, ``(N, B)``: in closed form for ``n ≤ 2``, else by ``eigvalsh``."""
        n = self.state_dim
        if n == 1:
            return params[0]
        if n == 2:
            a, c, b = params[0], params[1], 0.5 * params[2]
            return 0.5 * (a + c) - torch.sqrt((0.5 * (a - c)) ** 2 + b**2)
        stacked = torch.stack(list(params)) if not torch.is_tensor(params) else params
        return torch.linalg.eigvalsh(self.matrix(stacked.permute(1, 2, 0)))[..., 0]

    def grad_sf(self, error: Vec, params: Vec) -> Vec:
        """``∇V̂ = 2 P E`` (19): ``∂V̂/∂E_k = 2 W_k E_k + Σ_l W_kl E_l``."""
        n = self.state_dim
        g = [2.0 * params[k] * error[k] for k in range(n)]
        for w, (k, l) in zip(params[n:], self._pairs):
            g[k] = muladd(g[k], w, error[l])
            g[l] = muladd(g[l], w, error[k])
        return g

    def features_sf(self, error: Vec) -> Vec:
        """``σ(E)`` state-first: ``E_k²``, then ``E_k E_l``."""
        return [*(e * e for e in error), *(error[k] * error[l] for k, l in self._pairs)]

    def value_sf(self, error: Vec, params: Vec) -> torch.Tensor:
        """``V̂ = θᵀσ(E)`` (18) state-first, ``(N, B)``."""
        return sum(w * f for w, f in zip(params, self.features_sf(error)))

    def feature_jvp_sf(self, error: Vec, error_rate: Vec) -> Vec:
        """``∇σ(E) Ė``: ``2 E_k Ė_k``, then ``E_k Ė_l + E_l Ė_k``."""
        sq = [2.0 * e * r for e, r in zip(error, error_rate)]
        return [
            *sq,
            *[muladd(error[k] * error_rate[l], error[l], error_rate[k]) for k, l in self._pairs],
        ]


def _weights_table(value: float | Sequence, num_agents: int, num_params: int) -> torch.Tensor:
    """Reads ``init_weights``: a scalar, a length-``p`` list or an ``(N, p)`` nested list -> ``(N, p)``."""
    try:
        w = torch.as_tensor(value, dtype=torch.float64)
    except (TypeError, ValueError, RuntimeError) as exc:
        raise ConfigError(
            "init_weights", f"expected a number or a list of numbers, got {value!r}"
        ) from exc
    if w.ndim == 0:
        w = w.expand(num_agents, num_params)
    elif w.ndim == 1:
        if w.shape[0] != num_params:
            raise ConfigError(
                "init_weights",
                f"a flat list must have one weight per basis function ({num_params}), got {w.shape[0]}",
            )
        w = w.expand(num_agents, num_params)
    elif w.shape != (num_agents, num_params):
        raise ConfigError(
            "init_weights",
            f"a nested list must have shape ({num_agents}, {num_params}), got {tuple(w.shape)}",
        )
    if not torch.isfinite(w).all():
        raise ConfigError("init_weights", "weights must be finite")
    return w
