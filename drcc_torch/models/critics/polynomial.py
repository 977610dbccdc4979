"""A polynomial critic ``V̂ = Wᵀσ(E)``: every monomial of even total degree ``2, 4, …, degree``.

Basis order (what :meth:`PolynomialCritic.basis_names` returns):

1. the degree-2 block, exactly the :class:`~drcc_torch.models.critics.QuadraticCritic` order: the squares
   ``E_k²`` for ``k = 1..n``, then the cross terms ``E_k E_l`` (``k < l``) in lexicographic order;
2. then, for each even degree ``d = 4, 6, …, degree`` in turn, every monomial ``Π_k E_k^{a_k}`` with
   ``Σ a_k = d``, its exponent tuples ``(a_1, …, a_n)`` in *descending lexicographic* order, i.e.
   ``E_1^d`` first and ``E_n^d`` last.

For ``n = 2``, ``degree = 4``: ``[E1², E2², E1E2, E1⁴, E1³E2, E1²E2², E1E2³, E2⁴]``; the names are
``E1^2 E2^2 E1E2 E1^4 E1^3E2 E1^2E2^2 E1E2^3 E2^4`` (an exponent of 1 is not written).

``p = Σ_{d even, 2 ≤ d ≤ degree} C(n + d − 1, d)``. ``degree = 2`` is the quadratic critic: the degree-2
block is evaluated by a :class:`QuadraticCritic` (same operations, bit-identical numbers), the higher
blocks from exponent tables through a table of integer powers ``E_k^e`` built by repeated multiplication
(no ``pow`` with a float exponent, no division, exact at ``E_k = 0``).
"""

from __future__ import annotations

import math
import operator
from collections.abc import Iterator, Sequence

import torch

from drcc_torch.models.critics.base import Critic
from drcc_torch.models.critics.quadratic import QuadraticCritic, _weights_table
from drcc_torch.errors import ConfigError

__all__ = ["PolynomialCritic", "exponent_tuples", "num_monomials"]


def exponent_tuples(num_vars: int, degree: int) -> Iterator[tuple[int, ...]]:
    """Every ``(a_1, …, a_n)`` with ``a_k ≥ 0``, ``Σ a_k = degree``, in descending lexicographic order."""
    if num_vars == 1:
        yield (degree,)
        return
    for first in range(degree, -1, -1):
        for rest in exponent_tuples(num_vars - 1, degree - first):
            yield (first, *rest)


def num_monomials(num_vars: int, degree: int) -> int:
    """Monomials of total degree exactly ``degree`` in ``num_vars`` variables: ``C(n + d − 1, d)``."""
    return math.comb(num_vars + degree - 1, degree)


def _monomial_name(exponents: Sequence[int]) -> str:
    return "".join(
        f"E{k + 1}" + (f"^{a}" if a > 1 else "") for k, a in enumerate(exponents) if a > 0
    )


class PolynomialCritic(Critic):
    """Even polynomial basis over an ``n``-dimensional error (see the module docstring for the order).

    Args:
        state_dim: ``n``.
        degree: the highest total degree, an even integer ``≥ 2`` (``critic.degree``).
        init_weights: initial weights, a scalar (the quadratic block's weights), a list of length ``p``
            (every agent) or a ``(N, p)`` nested list (one row per agent), as for the quadratic critic.
        init_higher: with a scalar ``init_weights``, the initial weight of every degree ≥ 4 monomial.
    """

    linear_in_params = True

    def __init__(
        self,
        state_dim: int,
        degree: int = 4,
        init_weights: float | Sequence = 1.0,
        init_higher: float = 0.0,
    ) -> None:
        super().__init__()
        try:
            if isinstance(degree, bool):
                raise TypeError
            deg = operator.index(degree)
        except TypeError:
            raise ConfigError("degree", f"must be an even integer >= 2, got {degree!r}") from None
        if deg < 2 or deg % 2:
            raise ConfigError("degree", f"must be an even integer >= 2, got {degree!r}")
        self._quadratic = QuadraticCritic(state_dim)  # validates state_dim; the degree-2 block
        n = self.state_dim = self._quadratic.state_dim
        self.degree = deg
        self.num_quadratic = self._quadratic.num_params

        high = [a for d in range(4, deg + 1, 2) for a in exponent_tuples(n, d)]
        self._high_exponents = high
        self.num_params = self.num_quadratic + len(high)
        self.init_weights = init_weights
        if (
            isinstance(init_higher, bool)
            or not isinstance(init_higher, (int, float))
            or not math.isfinite(init_higher)
        ):
            raise ConfigError("init_higher", f"must be a finite number, got {init_higher!r}")
        self.init_higher = float(init_higher)

        # Exponent tables of the degree >= 4 block: A[j, l] = a_l of monomial j; for ∂σ_j/∂E_k the
        # exponent of E_l is D[j, k, l] = a_l − [l = k] (clamped at 0 where a_k = 0, whose coefficient
        # C[j, k] = a_k is 0 anyway).
        A = torch.tensor(high, dtype=torch.long).reshape(len(high), n)
        D = A[:, None, :].repeat(1, n, 1)
        idx = torch.arange(n)
        D[:, idx, idx] = (A - 1).clamp(min=0)
        self.register_buffer("_exp", A, persistent=False)
        self.register_buffer("_dexp", D, persistent=False)
        self.register_buffer("_coef", A.to(torch.float64), persistent=False)  # follows .to(dtype)
        self.register_buffer("_var", idx, persistent=False)

    def extra_repr(self) -> str:
        return f"state_dim={self.state_dim}, degree={self.degree}, num_params={self.num_params}"

    def basis_names(self) -> list[str]:
        """Names of ``σ`` in order: ``E1^2``, …, ``E1E2``, …, then ``E1^4``, ``E1^3E2``, …, ``E2^4``, …"""
        return self._quadratic.basis_names() + [_monomial_name(a) for a in self._high_exponents]

    def initial_params(self, batch_size: int, num_agents: int) -> torch.Tensor:
        """A scalar ``init.weights`` sets the quadratic block; the higher blocks then start at ``init_higher``
        (0 by default: a quartic weight of the quadratic's size makes (21) huge far from the origin).
        A list or nested list sets every weight."""
        w = _weights_table(self.init_weights, num_agents, self.num_params)
        if torch.as_tensor(self.init_weights).ndim == 0:
            w = w.clone()
            w[:, self.num_quadratic :] = self.init_higher
        return w.expand(batch_size, num_agents, self.num_params).clone()

    # -- the degree >= 4 block ------------------------------------------------------------------------
    def _powers(self, error: torch.Tensor) -> torch.Tensor:
        """``P[..., k, e] = E_k^e`` for ``e = 0..degree``, by repeated multiplication: ``(..., n, degree + 1)``."""
        pw = [torch.ones_like(error), error]
        for _ in range(2, self.degree + 1):
            pw.append(pw[-1] * error)
        return torch.stack(pw, dim=-1)

    def _high_features(self, powers: torch.Tensor) -> torch.Tensor:
        return powers[..., self._var, self._exp].prod(-1)  # (..., q, n) -> (..., q)

    def _high_jacobian(self, powers: torch.Tensor) -> torch.Tensor:
        """``∂σ_j/∂E_k`` of the degree >= 4 block: ``(..., q, n)``."""
        coef = self._coef.to(powers.dtype)
        return coef * powers[..., self._var, self._dexp].prod(-1)  # (..., q, n, n) -> (..., q, n)

    # -- the contract ---------------------------------------------------------------------------------
    def features(self, error: torch.Tensor) -> torch.Tensor:
        """``σ(E)``: ``(..., n) -> (..., p)``."""
        quad = self._quadratic.features(error)
        if not self._high_exponents:
            return quad
        return torch.cat((quad, self._high_features(self._powers(error))), dim=-1)

    def feature_jacobian(self, error: torch.Tensor) -> torch.Tensor:
        """``∇σ(E)`` with rows ``∂σ_j/∂E``: ``(..., p, n)`` (for tools and tests; the hot path does not use it)."""
        n = self.state_dim
        eye = torch.eye(n, dtype=error.dtype, device=error.device)
        quad = self._quadratic.feature_jvp(error[..., None, :], eye).transpose(-1, -2)
        if not self._high_exponents:
            return quad
        return torch.cat((quad, self._high_jacobian(self._powers(error))), dim=-2)

    def value(self, error: torch.Tensor, params: torch.Tensor) -> torch.Tensor:
        return (self.features(error) * params).sum(-1)

    def grad(self, error: torch.Tensor, params: torch.Tensor) -> torch.Tensor:
        q = self.num_quadratic
        g = self._quadratic.grad(error, params[..., :q])
        if not self._high_exponents:
            return g
        jac = self._high_jacobian(self._powers(error))  # (..., q_high, n)
        return g + (params[..., q:, None] * jac).sum(-2)

    def feature_jvp(self, error: torch.Tensor, error_rate: torch.Tensor) -> torch.Tensor:
        quad = self._quadratic.feature_jvp(error, error_rate)
        if not self._high_exponents:
            return quad
        jac = self._high_jacobian(self._powers(error))
        return torch.cat((quad, (jac * error_rate[..., None, :]).sum(-1)), dim=-1)
