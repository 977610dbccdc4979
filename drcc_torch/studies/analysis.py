"""Quantities for reading a run against the paper: Theorem 1's ϱ, definiteness of V̂, settling, LQR gains."""

from __future__ import annotations

import numpy as np
import scipy.linalg

__all__ = [
    "theorem1_rho",
    "quadratic_matrix",
    "min_eigenvalue",
    "settling_time",
    "lqr_gain",
    "to_reported_order",
]


def quadratic_matrix(w: np.ndarray) -> np.ndarray:
    """``P`` with ``V̂ = Eᵀ P E`` for weights in our order ``[E1², E2², E1E2]``: ``(..., 3) -> (..., 2, 2)``."""
    w = np.asarray(w, dtype=float)
    P = np.empty(w.shape[:-1] + (2, 2))
    P[..., 0, 0], P[..., 1, 1] = w[..., 0], w[..., 1]
    P[..., 0, 1] = P[..., 1, 0] = 0.5 * w[..., 2]
    return P


def min_eigenvalue(w: np.ndarray) -> np.ndarray:
    """Smallest eigenvalue of ``P`` (``> 0``: ``V̂`` positive definite)."""
    return np.linalg.eigvalsh(quadratic_matrix(w))[..., 0]


def to_reported_order(w: np.ndarray) -> np.ndarray:
    """Our ``[E1², E2², E1E2]`` to the order ``[E1², E1E2, E2²]`` in which the paper's weights are PD (DESIGN §7.1)."""
    w = np.asarray(w, dtype=float)
    return w[..., [0, 2, 1]]


def theorem1_rho(error: np.ndarray, params: np.ndarray, q_min: float) -> np.ndarray:
    """The smallest ``ϱ`` with ``ϱ² λ_min(Q) ‖E‖² ≥ ‖∇V̂(E)‖²`` (11) at each recorded point.

    ``error (T, N, 2)``, quadratic ``params (T, N, 3)``; ``∇V̂ = 2 P E``. Points with ``E = 0`` give NaN.
    Theorem 1 needs ``ϱ < 1``.
    """
    grad = 2 * np.einsum("tnij,tnj->tni", quadratic_matrix(params), error)
    num = np.linalg.norm(grad, axis=-1)
    den = np.sqrt(q_min) * np.linalg.norm(error, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / den, np.nan)


def settling_time(t: np.ndarray, err: np.ndarray, level: float) -> np.ndarray:
    """Per column of ``err (T, N)``: the first time after which ``err`` stays below ``level`` (inf if never)."""
    out = np.full(err.shape[1], np.inf)
    for i in range(err.shape[1]):
        above = np.flatnonzero(err[:, i] >= level)
        if above.size == 0:
            out[i] = t[0]
        elif above[-1] + 1 < len(t):
            out[i] = t[above[-1] + 1]
    return out


def lqr_gain(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(K, P)`` of the continuous-time LQR: ``AᵀP + PA − PBR⁻¹BᵀP + Q = 0``, ``K = R⁻¹BᵀP``."""
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ P), P
