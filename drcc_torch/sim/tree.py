"""The one walk over the run's nested values: tensors inside tuples, named tuples (``RunState``) and dicts.

Everything the library does to a whole state, a recorder's rows or a run's history tensor by tensor goes
through :func:`tree_map` or :func:`leaves`: a batch's elements taken or joined
(:func:`~drcc_torch.sim.state.take`, :func:`~drcc_torch.sim.state.concat`), batch slices cut and pasted
(:mod:`~drcc_torch.sim.engine.slices`), a package's inputs flattened (:mod:`~drcc_torch.sim.engine.packaged`).
Only where torch.export needs torch's own tree specs (the compiled engine) is ``torch.utils._pytree`` used,
in ``sim/engine/`` alone; the integrator's flat view of the joint state (:func:`flatten`), one level deep,
is its fast special case on the hot path.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch

__all__ = ["tree_map", "leaves", "flatten", "unflatten"]


def tree_map(fn: Callable[..., object], tree: object, *rest: object) -> object:
    """``fn`` on every tensor of ``tree`` with the tensors at the same place in ``rest`` (values of the same
    structure), the structure rebuilt around the results; anything else (numbers, ``None``) kept from
    ``tree``. Dicts are walked in ``tree``'s order."""
    if torch.is_tensor(tree):
        return fn(tree, *rest)
    if isinstance(tree, dict):
        return {k: tree_map(fn, v, *(r[k] for r in rest)) for k, v in tree.items()}
    if isinstance(tree, tuple):
        parts = [tree_map(fn, v, *(r[i] for r in rest)) for i, v in enumerate(tree)]
        return type(tree)(*parts) if hasattr(tree, "_fields") else tuple(parts)
    return tree


def leaves(tree: object, out: list | None = None) -> list:
    """The tensors of ``tree`` (and any other non-``None`` leaf) in ``torch.utils._pytree.tree_flatten``'s order,
    without its registry's cost on every call."""
    out = [] if out is None else out
    if isinstance(tree, tuple):
        for item in tree:
            leaves(item, out)
    elif isinstance(tree, dict):  # in insertion order, as tree_flatten
        for item in tree.values():
            leaves(item, out)
    elif tree is not None:
        out.append(tree)
    return out


def flatten(y: tuple) -> tuple[list[torch.Tensor], tuple[int | None, ...]]:
    """The tensors of the joint state ``y`` (tensors and tuples of tensors, one level deep) in order, and its
    structure (``None`` for a tensor, else a tuple's length)."""
    flat: list[torch.Tensor] = []
    spec = []
    for part in y:
        if torch.is_tensor(part):
            flat.append(part)
            spec.append(None)
        else:
            flat.extend(part)
            spec.append(len(part))
    return flat, tuple(spec)


def unflatten(flat: Sequence[torch.Tensor], spec: tuple[int | None, ...]) -> tuple:
    """The inverse of :func:`flatten`."""
    it = iter(flat)
    return tuple(next(it) if n is None else tuple(next(it) for _ in range(n)) for n in spec)
