"""A compiled segment of a large batch run as cache-sized batch slices, one compiled call each.

A compiled RK4 step writes the stage values of every state component to memory and reads them back at other
agents' indices (the neighbour sums): 53 buffers per step for the paper run (docs/design.md §9). At large
batches they outgrow the cache, and the step waits on memory. The batch elements are independent, so a
segment may run slice by slice: the same numbers, one package for every slice (built for the slice's
shapes), and each slice's buffers stay in the cache. On the CPU, the paper segment's time per element-step
is least at a batch of a few thousand and grows on either side of it, so a large batch runs fastest as slices
of about that size (:data:`SLICE_BYTES`), the slices' copies in and out included (they take about a tenth of a
sliced run); the timings: docs/decisions/2026-12-22-batch-slices.md.

Only a field without per-element constants is sliced: those are baked into the package, so every slice would
need a package of its own. Everything a segment takes and returns holds the batch on its last axis
(:class:`~drcc_torch.sim.state.RunState` inside the loop, the recorder's rows, the diagnostics' sums); 0-d
tensors (counts, the step) and anything else pass through.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

from drcc_torch.models.per_element import stacked
from drcc_torch.sim.field import TILED, ClosedLoop
from drcc_torch.sim.tree import leaves, tree_map

__all__ = ["SLICE_BYTES", "bounds", "cut", "paste", "join", "uniform"]

#: a slice's share of the loop's state (the joint state and the running metrics), in bytes, at most: the paper
#: run's state takes 273 bytes an element in float64, so a batch of 16384 runs as four slices of 4096 (1.1 MB
#: each), the fastest of the slice sizes compared (docs/decisions/2026-12-22-batch-slices.md)
SLICE_BYTES = 5 << 18


def uniform(field: ClosedLoop) -> bool:
    """Whether no constant of ``field`` differs between batch elements (no batched sweep's per-element
    constant, no frozen-ablation mask): one package then serves any slice of its batch."""
    return field._mask is None and not any(stacked(getattr(field, name)) for name in TILED)


def _batched(v: object, batch: int) -> bool:
    return torch.is_tensor(v) and v.ndim > 0 and v.shape[-1] == batch


def _element_bytes(tree: object, batch: int) -> int:
    """The bytes one batch element takes in the batch-last tensors of ``tree`` (nested tuples)."""
    return sum(v.numel() // batch * v.element_size() for v in leaves(tree) if _batched(v, batch))


def bounds(
    field: ClosedLoop, state: tuple, batch: int, limit: int = SLICE_BYTES
) -> list[tuple[int, int]] | None:
    """The batch slices ``[start, stop)`` of a compiled segment from the loop's ``state`` (nested tuples of
    batch-last tensors), as equal as can be: the fewest whose share of ``state`` is at most ``limit`` bytes
    each (default :data:`SLICE_BYTES`); ``None`` for one piece: a state within it, a field with per-element
    constants, or a run off the CPU (a GPU wants the whole batch in each kernel; not measured on a GPU yet)."""
    count = math.ceil(batch * _element_bytes(state, batch) / limit)
    if count < 2 or not uniform(field) or torch.device(field.device).type != "cpu":
        return None
    size = -(-batch // count)
    return [(a, min(a + size, batch)) for a in range(0, batch, size)]


def cut(tree: object, start: int, stop: int, size: int, batch: int, blank: bool = False) -> object:
    """Batch elements ``[start, stop)`` of every batch-last tensor in ``tree`` (tensors, nested tuples, named tuples
    and dicts), as contiguous copies padded to ``size`` elements with copies of the last one (every slice then
    has one shape, so one package); anything else as it is. ``blank``: uninitialised tensors of the slice's shape
    instead of copies (buffers the segment only writes: the recorder's rows)."""

    def one(v: torch.Tensor) -> torch.Tensor:
        if not _batched(v, batch):
            return v
        if blank:
            return v.new_empty(*v.shape[:-1], size)
        part = v[..., start:stop]
        if stop - start < size:
            part = torch.cat(
                (part, part[..., -1:].expand(*part.shape[:-1], size - (stop - start))), -1
            )
        return part.clone(
            memory_format=torch.contiguous_format
        )  # canonical strides, also of an empty (0, B) part

    return tree_map(one, tree)


def paste(into: object, part: object, start: int, stop: int, batch: int) -> None:
    """Copies a slice's tensors (:func:`cut`, padding left out) into elements ``[start, stop)`` of ``into``'s, in place."""
    for v, p in zip(leaves(into), leaves(part)):
        if _batched(v, batch):
            v[..., start:stop].copy_(p[..., : stop - start])


def join(
    parts: Sequence[object], spans: Sequence[tuple[int, int]], like: object, batch: int
) -> object:
    """The slices' results ``parts`` (of the same structure as ``like``, a value of the whole batch) as one: each
    batch-last tensor concatenated over the slices, padding left out; anything else taken from the first."""

    def one(v: torch.Tensor, *ps: torch.Tensor) -> torch.Tensor:
        if not _batched(v, batch):
            return ps[0]
        return torch.cat([p[..., : b - a] for p, (a, b) in zip(ps, spans)], -1)

    return tree_map(one, like, *parts)
