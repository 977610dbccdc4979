"""The one state type of a run: what a step changes, what a checkpoint holds (DESIGN §3, §6)."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import torch

from drcc_torch.models.layout import as_vec, flip, join, split
from drcc_torch.sim.tree import tree_map

__all__ = ["RunState", "joint_internal", "joint_public", "take", "concat"]


def take(v: object, index: slice) -> object:
    """The batch elements ``index`` of every tensor in ``v`` (a tensor, tuples and named tuples of them,
    dicts, nested; 0-d tensors and anything else kept): the batch is the first axis (public layout)."""
    return tree_map(lambda t: t[index] if t.ndim else t, v)


def concat(a: object, b: object) -> object:
    """``a``'s batch followed by ``b``'s, tensor by tensor, for two values of the same structure (as
    :func:`take`; 0-d tensors and anything else taken from ``a``)."""
    return tree_map(lambda u, w: torch.cat((u, w)) if u.ndim else u, a, b)


def _has_canonical_strides(v: torch.Tensor) -> bool:
    strides, step = [], 1
    for size in reversed(v.shape):
        strides.append(step)
        step *= max(size, 1)
    return v.stride() == tuple(reversed(strides))


def _canonical(v: torch.Tensor) -> torch.Tensor:
    return v if _has_canonical_strides(v) else v.clone(memory_format=torch.contiguous_format)


def joint_internal(y: tuple) -> tuple:
    """The joint state ``(x (B, N, n), θ (B, N, p), z (B, k), q (B, N, 2), h)`` state-first: the components of
    ``x``, ``θ`` and ``q`` (``(N, B)`` views; ``θ`` as one ``(p, N, B)`` tensor for a long vector,
    :func:`~drcc_torch.models.layout.as_vec`), ``z`` as ``(k, B)`` and each tensor of the learning law's
    state ``h`` with its axes reversed (the gain's factor ``(B, N, p, p)`` -> ``(p, p, N, B)``, which transposes it:
    :meth:`~drcc_torch.models.learning.LeastSquares.gain_of`)."""
    x, params, z, q, law = y
    return (
        split(flip(x)),
        as_vec(flip(params)),
        flip(z),
        split(flip(q)),
        tuple(flip(h) for h in law),
    )


def joint_public(y: tuple) -> tuple:
    """The inverse of :func:`joint_internal` (views where it can)."""
    *parts, law = y
    return (
        *(flip(v if torch.is_tensor(v) else join(v)) for v in parts),
        tuple(flip(h) for h in law),
    )


class RunState(NamedTuple):
    """Everything a run needs to continue exactly: the integrator step it has reached, the joint state
    ``y = (x, θ, z, q, h)`` (``h`` the learning law's own state, :func:`joint_internal`), the running metrics and
    the divergence flags.

    In public layout (checkpoints, :class:`~drcc_torch.sim.rollout.Rollout`) ``x`` is ``(B, N, n)``, the
    metrics ``(B, N)``; inside the loop (:meth:`internal`) everything is state-first: ``x``, ``θ`` and ``q``
    as their components ``(N, B)``, ``z`` as ``(k, B)``, the metrics ``(N, B)``, each tensor of the law's
    state with its axes reversed (Adam's moments ``(p, N, B)``).
    """

    step: int | torch.Tensor
    y: tuple[torch.Tensor, ...]
    track_max: torch.Tensor  # max over t ≥ settle of ‖x_i − x0‖
    violations: torch.Tensor  # steps with ‖Π_i‖ > Π̄_i
    excess_max: torch.Tensor  # max of ‖Π_i‖ − Π̄_i
    active: torch.Tensor  # (B,) bool: not diverged
    diverged_at: torch.Tensor  # (B,), NaN while active
    clipped: (
        torch.Tensor
    )  # steps at which a safeguard (projection, weight bound) changed θ_i, (B, N); empty without

    @classmethod
    def initial(cls, y0: tuple[torch.Tensor, ...], safeguarded: bool = False) -> "RunState":
        """Step 0 at the public joint state ``y0``; ``safeguarded``: the law has safeguards to count (else
        ``clipped`` is empty, which the loop carries for free)."""
        x = y0[0]
        B, N = x.shape[:2]
        zeros = x.new_zeros(B, N)
        return cls(
            0,
            tree_map(torch.clone, tuple(y0)),
            zeros,
            zeros.clone(),
            zeros.clone(),
            torch.ones(B, dtype=torch.bool, device=x.device),
            torch.full((B,), math.nan, dtype=x.dtype, device=x.device),
            zeros.clone() if safeguarded else x.new_zeros(0),
        )

    def cat(self, other: "RunState") -> "RunState":
        """This public state's batch followed by ``other``'s (the same step; 0-d tensors, e.g. a step
        count, taken from this one)."""
        return concat(self, other)

    @property
    def batch_size(self) -> int:
        """``B`` of a public state."""
        return int(self.active.shape[0])

    def map(self, fn: Callable[[torch.Tensor], torch.Tensor]) -> "RunState":
        """``fn`` applied to every tensor (the step number kept)."""
        return tree_map(fn, self)

    def internal(self) -> "RunState":
        """This public state in the state-first layout of the loop (contiguous copies)."""
        return self._replace(y=()).map(flip)._replace(y=joint_internal(self.y)).dense()

    def public(self) -> "RunState":
        """The inverse of :meth:`internal`."""
        return self._replace(y=()).map(flip)._replace(y=joint_public(self.y)).dense()

    def dense(self) -> "RunState":
        """Every tensor with the canonical strides of its shape (what a compiled chunk's inputs must look
        like to reuse its compilation; a copy only where they differ, e.g. on size-1 axes)."""
        return self.map(_canonical)

    def is_dense(self) -> bool:
        """Whether :meth:`dense` would return this state unchanged."""
        flags: list[bool] = []
        self.map(lambda v: flags.append(_has_canonical_strides(v)) or v)
        return all(flags)

    def to(self, device: torch.device | str, dtype: torch.dtype | None = None) -> "RunState":
        """Moved to ``device``, floating tensors cast to ``dtype`` when given."""
        return self.map(
            lambda v: v.to(
                device=device,
                dtype=dtype if (dtype is not None and v.is_floating_point()) else v.dtype,
            )
        )

    def to_dict(self) -> dict:
        """Plain data for a checkpoint: tensors, lists of tensors, the step as an int."""
        d = self._asdict()
        return {**d, "y": [list(v) if isinstance(v, tuple) else v for v in d["y"]]}

    @classmethod
    def from_dict(
        cls, d: dict, device: torch.device | str = "cpu", dtype: torch.dtype | None = None
    ) -> "RunState":
        """The inverse of :meth:`to_dict` (the current checkpoint format:
        :func:`~drcc_torch.workflow.io.migrate` brings older ones to it), moved to ``device``."""
        y = tuple(tuple(v) if isinstance(v, list) else v for v in d["y"])
        parts = [d[k] for k in ("track_max", "violations", "excess_max", "active", "diverged_at")]
        return cls(int(d["step"]), y, *parts, d["clipped"]).to(device, dtype)
