"""Vectors as tuples of their components ("parts"), the layout of the compiled fast path (DESIGN §3).

A ``(B, N, n)`` tensor becomes ``n`` tensors of shape ``(N, B)``: agents first, the batch innermost. In that
layout every operation of the vector field is elementwise over scenarios, and the code ``torch.compile``
generates loops over the batch in SIMD vectors (per-agent constants, shaped ``(N, 1)``, and the leader's
``(B,)`` values broadcast without breaking that loop); the ``(B, N, n)`` layout makes it loop over the
short state axis instead. Matrix entries that are Python numbers are folded into the generated code, and
zeros skipped.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

__all__ = ["Parts", "split", "join", "per_agent", "full", "times", "add", "lin", "quad", "total"]

#: the components of a vector: tensors (or numbers) that broadcast to one shape, usually ``(N, B)``
Parts = tuple[torch.Tensor, ...]


def split(v: torch.Tensor) -> Parts:
    """``(B, N, n) -> n × (N, B)`` (views)."""
    return tuple(v.transpose(0, 1).unbind(-1))


def join(parts: Sequence[torch.Tensor | float]) -> torch.Tensor:
    """``n × (N, B) -> (B, N, n)`` (numbers, ``(N, 1)`` and ``(B,)`` parts broadcast)."""
    ref = torch.broadcast_tensors(*[p for p in parts if torch.is_tensor(p)])[0]
    return torch.stack([full(p, ref) for p in parts], -1).transpose(0, 1)


def per_agent(v: torch.Tensor | float) -> torch.Tensor | float:
    """A scalar or per-agent ``(N,)`` parameter shaped to broadcast against ``(N, B)`` parts."""
    return v[:, None] if torch.is_tensor(v) and v.ndim == 1 else v


def full(v: torch.Tensor | float, like: torch.Tensor) -> torch.Tensor:
    """``v`` (a number or a broadcastable tensor) as a tensor of ``like``'s shape."""
    if not torch.is_tensor(v):
        return torch.full_like(like, v)
    return v.expand_as(like) if v.shape != like.shape else v


def times(a: torch.Tensor | float, v: torch.Tensor | float) -> torch.Tensor | float:
    """``a v`` with ``a = 0`` and ``a = 1`` folded."""
    if isinstance(a, (int, float)):
        if a == 0:
            return 0.0
        if a == 1:
            return v
    return a * v


def add(a: torch.Tensor | float, b: torch.Tensor | float) -> torch.Tensor | float:
    """``a + b`` with numeric zeros folded."""
    if isinstance(a, (int, float)) and a == 0:
        return b
    if isinstance(b, (int, float)) and b == 0:
        return a
    return a + b


def total(terms: Sequence[torch.Tensor | float]) -> torch.Tensor | float:
    """The sum of ``terms`` (``0.0`` for none)."""
    acc: torch.Tensor | float = 0.0
    for term in terms:
        acc = add(acc, term)
    return acc


def lin(M: Sequence[Sequence[torch.Tensor | float]], v: Sequence[torch.Tensor | float]) -> Parts:
    """``M v`` for a matrix given as rows of entries, e.g. ``G(x) u`` of (1) (numbers become constants of
    the compiled code)."""
    return tuple(total([times(a, vi) for a, vi in zip(row, v)]) for row in M)


def quad(v: Sequence[torch.Tensor | float], M: Sequence[Sequence[float]]) -> torch.Tensor | float:
    """``vᵀ M v`` for a constant matrix ``M``."""
    n = len(v)
    coef = {(k, l): M[k][l] + (M[l][k] if l != k else 0.0) for k in range(n) for l in range(k, n)}  # k ≤ l
    return total([times(a, v[k] * v[l]) for (k, l), a in coef.items() if a != 0])
