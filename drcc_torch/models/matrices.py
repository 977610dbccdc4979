"""Reading matrix-valued settings: a scalar (times identity), a flat list (diagonal) or a nested list."""

from __future__ import annotations


import numpy as np
import torch

from drcc_torch.checks import array
from drcc_torch.errors import ConfigError

__all__ = ["as_matrix", "require_positive_definite", "SMALL"]

#: up to this many followers, a dense neighbour sum is a broadcast multiply and a sum: a compiled graph then
#: fuses it with its neighbours instead of calling a library matmul per tiny product
SMALL = 16


def as_matrix(value: object, key: str, dim: int | None = None) -> torch.Tensor:
    """``value`` as a float64 matrix.

    Args:
        value: a number (``value · I_dim``), a flat list (``diag(value)``) or a nested list (full matrix).
        key: the config key, named in errors.
        dim: the required size of a square matrix; ``None`` accepts any shape (a scalar then needs it).
    Raises:
        ConfigError: for non-numbers, non-finite entries or a wrong shape.
    """
    arr = array(key, value)
    if arr.ndim == 0:
        if dim is None:
            raise ConfigError(key, "a scalar needs a known dimension; give a nested list")
        arr = float(arr) * np.eye(dim)
    elif arr.ndim == 1:
        arr = np.diag(arr)
    elif arr.ndim > 2:
        raise ConfigError(key, f"expected at most a 2-D matrix, got shape {arr.shape}")
    if dim is not None and arr.shape != (dim, dim):
        raise ConfigError(key, f"must be {dim}x{dim}, got shape {arr.shape}")
    return torch.as_tensor(arr)


def require_positive_definite(matrix: torch.Tensor, key: str, semi: bool = False) -> torch.Tensor:
    """Checks that ``matrix`` is symmetric positive definite (``semi``: semidefinite); returns it."""
    m = matrix.detach().cpu().numpy()
    if m.shape[0] != m.shape[1] or not np.allclose(m, m.T, rtol=1e-10, atol=1e-12):
        raise ConfigError(key, "must be a symmetric matrix")
    eig = np.linalg.eigvalsh(m)
    if eig.min() < 0 or (eig.min() == 0 and not semi):
        kind = "semidefinite" if semi else "definite"
        raise ConfigError(key, f"must be positive {kind}; smallest eigenvalue is {eig.min():.4g}")
    return matrix
