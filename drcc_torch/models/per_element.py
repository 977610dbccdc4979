"""Constants with one value per batch element: a batched sweep's jobs side by side in one program.

A component (system, leader, uncertainty, excitation, learning law, cost) names in its class attribute
``per_element`` the constants that its maps use elementwise over the batch; each name is both the attribute and
the constructor's keyword, so also the config key (``system.gravity``, ``cost.Q``). Such a constant may hold one
value per batch element, with the batch axis last as everything in the state-first layout
(:mod:`drcc_torch.models.layout`):

- a number becomes a ``(B,)`` tensor, which broadcasts against ``(N, B)`` components and ``(B,)`` leader terms;
- a tensor ``v`` becomes ``(*atleast_1d(v).shape, B)``: a scalar parameter ``(1, B)``, a per-agent ``(N,)`` one
  ``(N, B)`` (both passed through by :func:`~drcc_torch.models.layout.per_agent`), a matrix ``(n, n, B)``.

:func:`side_by_side` builds the component of a batch from the jobs' components (the constants that are the same
in every job stay as they are, numbers folded into compiled code); :func:`tile` repeats its per-element constants
for copies of the batch side by side (the frozen ablation, extrapolation points). The names whose values hold
the batch axis are in the component's ``_stacked``. Any other difference between the jobs' components raises
:class:`NotStackable`.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from typing import TypeVar

import torch
from torch import nn

__all__ = [
    "NotStackable",
    "declared",
    "stacked",
    "side_by_side",
    "tile",
    "entries",
    "inverse",
    "scalar",
]

T = TypeVar("T")

#: the attributes every ``nn.Module`` has (its registries and hooks), not constants of the model
_MODULE_INTERNALS = frozenset(vars(nn.Module())) | {"_stacked"}


class NotStackable(Exception):
    """The components differ in something that cannot hold one value per batch element."""


def declared(component: object) -> tuple[str, ...]:
    """The constants ``component``'s class declares elementwise over the batch (its ``per_element``)."""
    return tuple(getattr(type(component), "per_element", ()))


def stacked(component: object) -> frozenset[str]:
    """The constants of ``component`` that hold one value per batch element now."""
    return frozenset(getattr(component, "_stacked", ()))


def side_by_side(
    components: Sequence[T], sizes: Sequence[int], dtype: torch.dtype, device: torch.device | str
) -> T:
    """One component for the jobs' components side by side (job ``j``'s ``sizes[j]`` elements after those of the
    jobs before it): every declared constant that differs between them per element, in ``dtype`` on ``device``.
    :class:`NotStackable` where the classes or any other attribute differ."""
    first = components[0]
    name = type(first).__name__
    if any(type(c) is not type(first) for c in components):
        raise NotStackable(f"the classes differ ({sorted({type(c).__name__ for c in components})})")
    names = declared(first)
    own = _constants(first, names)
    for c in components[1:]:
        other = _constants(c, names)
        for key in sorted(set(own) | set(other)):
            if key not in own or key not in other or not _same(own[key], other[key]):
                raise NotStackable(
                    f"{name}.{key} differs and is not a per-element constant "
                    f"(per_element = {names or '()'})"
                )
    changes = {}
    for key in names:
        values = [getattr(c, key) for c in components]
        flags = [key in stacked(c) for c in components]
        if any(flags) or not all(_same(v, values[0]) for v in values[1:]):
            changes[key] = _elements(values, flags, sizes, dtype, device, f"{name}.{key}")
    return _with(first, changes) if changes else first


def tile(component: T, count: int) -> T:
    """``component`` for ``count`` copies of the batch side by side (element ``m·B + b`` is ``b``): its
    per-element constants repeated along their last axis; the component itself where it has none."""
    names = stacked(component)
    if not names or count == 1:
        return component
    return _with(component, {k: torch.cat([getattr(component, k)] * count, -1) for k in names})


def entries(matrix: torch.Tensor) -> list[list]:
    """A matrix's entries as rows of numbers (constants of the equations); of a per-element matrix
    ``(n, m, B)``, an entry that differs between elements as its ``(B,)`` tensor, each with its own storage
    (compiled loops reject aliased constants)."""
    if matrix.ndim == 2:
        return matrix.tolist()
    return [
        [scalar(matrix[i, j].clone()) for j in range(matrix.shape[1])]
        for i in range(matrix.shape[0])
    ]


def inverse(matrix: torch.Tensor) -> torch.Tensor:
    """``matrix⁻¹``; of a per-element ``(m, m, B)`` matrix, each element's inverse computed as its own
    (the same numbers as a separate run's)."""
    if matrix.ndim == 2:
        return torch.linalg.inv(matrix)
    return torch.stack([torch.linalg.inv(matrix[..., b]) for b in range(matrix.shape[-1])], -1)


def scalar(value: float | torch.Tensor) -> float | torch.Tensor:
    """A per-element ``(B,)`` value as one number where every element has the same, else the tensor; a number
    as it is."""
    if not torch.is_tensor(value):
        return value
    flat = value.reshape(-1)
    return float(flat[0]) if bool((flat == flat[0]).all()) else value


def _is_number(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _elements(
    values: list,
    flags: list[bool],
    sizes: Sequence[int],
    dtype: torch.dtype,
    device: torch.device | str,
    key: str,
) -> torch.Tensor:
    parts = []
    for v, is_stacked, B in zip(values, flags, sizes):
        if is_stacked:
            t = torch.as_tensor(v)
            if t.shape[-1] != B:
                raise NotStackable(
                    f"{key}: {t.shape[-1]} per-element values for a job of {B} elements"
                )
        elif _is_number(v):
            t = torch.full((B,), float(v), dtype=torch.float64)
        elif torch.is_tensor(v):
            t = torch.atleast_1d(v)
            t = t.unsqueeze(-1).expand(*t.shape, B)
        else:
            raise NotStackable(f"{key} is {type(v).__name__}, not a number or a tensor")
        parts.append(t.to(dtype=dtype, device=device))
    try:
        shape = torch.broadcast_shapes(*(p.shape[:-1] for p in parts))
    except RuntimeError:
        raise NotStackable(
            f"{key}: the jobs' values have shapes {[tuple(p.shape[:-1]) for p in parts]}"
        ) from None
    return torch.cat([p.expand(*shape, p.shape[-1]) for p in parts], -1).contiguous()


def _constants(obj: object, skip: Sequence[str]) -> dict[str, object]:
    """What defines ``obj`` besides ``skip``: its attributes, a module's buffers, parameters and submodules."""
    out = (
        {k: v for k, v in vars(obj).items() if k not in _MODULE_INTERNALS and k not in skip}
        if hasattr(obj, "__dict__")
        else {}
    )
    if isinstance(obj, nn.Module):
        out.update({k: v for k, v in obj._buffers.items() if k not in skip})
        out.update({k: v for k, v in obj._parameters.items() if k not in skip})
        out.update(
            {f"{k}.{j}": w for k, m in obj._modules.items() for j, w in _constants(m, ()).items()}
        )
    return out


def _same(a: object, b: object) -> bool:
    if torch.is_tensor(a) or torch.is_tensor(b):
        if not (torch.is_tensor(a) and torch.is_tensor(b)):
            return False
        return a.shape == b.shape and a.dtype == b.dtype and bool(torch.equal(a.cpu(), b.cpu()))
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(_same(u, v) for u, v in zip(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    try:
        return bool(a == b)
    except Exception:  # noqa: BLE001 - objects that do not compare: the same object only
        return a is b


def _with(component: T, changes: dict[str, torch.Tensor]) -> T:
    """A copy of ``component`` (its registries copied, the rest shared) with ``changes`` per element."""
    new = copy.copy(component)
    if isinstance(new, nn.Module):
        for registry in ("_buffers", "_parameters", "_modules"):
            new.__dict__[registry] = dict(component.__dict__[registry])
    for key, value in changes.items():
        if isinstance(new, nn.Module) and not hasattr(type(new), key):
            new.__dict__.pop(key, None)
            new._parameters.pop(key, None)
            new._buffers[key] = value  # a buffer: moved with the module (``.to``)
        else:
            object.__setattr__(new, key, value)
    object.__setattr__(new, "_stacked", stacked(component) | frozenset(changes))
    return new
