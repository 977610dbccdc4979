"""The two tensor conventions of the components, and the one adapter between them (docs/design.md).

*Public* (DESIGN §2): the feature axis last, ``x`` of shape ``(..., n)``; with per-agent parameters the
agent axis just before it, ``(..., N, n)`` (a run's state is ``(B, N, n)``).

*State-first* (the simulation's internal layout): the feature axes first, then agents, then the batch
innermost — ``x`` as ``(n, N, B)``, ``θ`` as ``(p, N, B)``, a per-agent scalar as ``(N, B)``, an input
matrix as ``(n, m, N, B)`` — so that ``x1, x2 = x`` unpacks the state and every operation of the vector
field runs elementwise over scenarios (compiled code loops over the batch in SIMD vectors). A per-agent
parameter ``(N,)`` then broadcasts as ``(N, 1)`` (:func:`per_agent`), a per-scenario one ``(B,)`` as it is.
Outputs may have size-1 axes where they do not vary (e.g. a constant input matrix ``(n, m, 1, 1)``).

A component implements its maps in one convention; its base class derives the other through
:func:`public_call` or :func:`state_first_call` (torchdiffeq's normalise-once idea: the core sees one layout).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch

__all__ = ["per_agent", "public_call", "state_first_call", "flip"]


def per_agent(v: torch.Tensor | float) -> torch.Tensor | float:
    """A scalar or per-agent ``(N,)`` parameter shaped to broadcast against state-first ``(N, B)`` tensors."""
    if not torch.is_tensor(v):
        return v
    return v.view(-1, 1) if v.ndim == 1 else v.view(1, 1)


def flip(v: torch.Tensor) -> torch.Tensor:
    """All axes reversed: a run's ``(B, N, c)`` tensors ⇄ state-first ``(c, N, B)`` (also ``(B, N)`` ⇄ ``(N, B)``,
    ``(B, k)`` ⇄ ``(k, B)``, 0-d and ``(B,)`` unchanged). A view; its own inverse."""
    return v.permute(tuple(range(v.ndim - 1, -1, -1)))


def _to_state_first(v: torch.Tensor, lead: tuple[int, ...]) -> torch.Tensor:
    """``(*lead, c)`` with ``lead = (..., N)`` -> ``(c, N, L)``, ``L`` the product of the axes before ``N``."""
    agents = lead[-1] if lead else 1
    return v.reshape(-1, agents, v.shape[-1]).permute(2, 1, 0)


def public_call(fn: Callable[..., torch.Tensor], *args: torch.Tensor, out_axes: int) -> torch.Tensor:
    """``fn`` of the state-first convention applied to public ``(..., c)`` arguments (all with the same leading
    shape); its result, with ``out_axes`` feature axes (0 for a scalar per point, 1 for a vector, 2 for a
    matrix), comes back as ``(..., *features)``. The arguments' leading axes broadcast."""
    lead = tuple(torch.broadcast_shapes(*(a.shape[:-1] for a in args)))
    out = fn(*(_to_state_first(a.expand(*lead, a.shape[-1]), lead) for a in args))
    agents, rest = (lead[-1] if lead else 1), math.prod(lead[:-1])
    out = out.expand(*out.shape[:out_axes], agents, rest)
    return out.movedim((out_axes, out_axes + 1), (1, 0)).reshape(*lead, *out.shape[:out_axes])


def state_first_call(fn: Callable[..., torch.Tensor], *args: torch.Tensor, out_axes: int) -> torch.Tensor:
    """``fn`` of the public convention applied to state-first ``(c, N, B)`` arguments; the result comes back
    state-first with its ``out_axes`` feature axes first."""
    out = fn(*(a.movedim((0, 1, 2), (2, 1, 0)) for a in args))  # (B, N, c): views
    return out.movedim((1, 0), (out_axes, out_axes + 1))
