"""The hot path: ``n`` integrator steps of the joint system as pure tensor functions (DESIGN §3).

A step advances ``y = (x, θ, z, q)`` with the integrator, updates the running metrics, and masks
diverged batch elements, all with tensor operations (no host synchronisation), so that a step can be handed
to ``torch.compile`` as one graph (``sim.compile``) and gives the same numbers eagerly.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import torch
from torch._higher_order_ops.while_loop import while_loop
from torch.utils._pytree import tree_flatten, tree_unflatten

from drcc_torch.dynamics import ClosedLoop, Signals
from drcc_torch.integrators import Integrator
from drcc_torch.parts import total
from drcc_torch.split_loop import SplitField

__all__ = ["Carry", "Stepper", "RECOMPILE_LIMIT"]

#: torch.compile keeps one cache of graphs per function, and every experiment whose numbers differ as
#: Python constants (``learning.alpha``, ``sim.dt``, a system parameter, …) adds a graph to it. Past
#: dynamo's default of 8, ``fullgraph=True`` fails the run; a sweep inside one process (a reused joblib
#: worker, a notebook) gets there quickly, so ``sim.compile`` raises the limit to this.
RECOMPILE_LIMIT = 256


_METRICS = ("track_max", "violations", "excess_max")  # the (B, N) fields of a Carry


class Carry(NamedTuple):
    """What changes from step to step."""

    y: tuple[torch.Tensor, ...]
    track_max: torch.Tensor  # max over t ≥ settle of ‖x_i − x0‖, (B, N)
    violations: torch.Tensor  # steps with ‖Π_i‖ > Π̄_i, (B, N)
    excess_max: torch.Tensor  # max of ‖Π_i‖ − Π̄_i, (B, N)
    active: torch.Tensor  # (B,) bool: not diverged
    diverged_at: torch.Tensor  # (B,), NaN while active
    opt: tuple[torch.Tensor, ...] = ()  # a discrete learning law's state (Adam's moments); () for (23)


class Stepper:
    """``chunk(k, carry, n) -> (carry, signals at step k)``: ``n`` consecutive steps from step ``k``.

    Args:
        field: the closed-loop vector field; integrator: the fixed-step scheme; dt: the step;
        divergence_bound: the ∞-norm bound on states and weights; settle_time: start of the
        ``tracking_error_max_after_settle`` window.
        compile: run each chunk as one ``torch.compile`` graph: the signals at the chunk's first step
            (one extra evaluation of the vector field, for the recorder) and a ``while_loop`` over its
            steps, with the step count and the step index as 0-d tensors, so one compilation serves every
            chunk length and the loop runs inside the generated code (no guard check and no Python per
            step). The generated code's driver is C++ as well (``cpp_wrapper``; it took the earlier
            one-step graph from 590 to 330 µs per step at B = 1). An unrolled chunk was measured before:
            about 4 minutes to compile 10 RK4 steps. Experiments that differ only in tensors (initial
            states and weights, seeds) reuse the compiled graph; see :data:`RECOMPILE_LIMIT`. Where
            :meth:`SplitField.applies <drcc_torch.split_loop.SplitField.applies>`, the loop runs on the
            component layout (:meth:`step_split`), 3–4× faster at large batches.
    """

    def __init__(
        self, field: ClosedLoop, integrator: Integrator, dt: float, divergence_bound: float, settle_time: float,
        compile: bool = False,
    ) -> None:
        self.field = field
        self.integrator = integrator
        self.dt = float(dt)
        self.bound = float(divergence_bound)
        self.settle = float(settle_time)
        self.compile = compile
        self._compiled = None
        #: the compiled chunk's component layout, where it applies (built here: it reads matrices' numbers)
        self.split = SplitField(field) if compile and SplitField.applies(field) else None

    def step(self, t: float | torch.Tensor, c: Carry) -> tuple[Carry, Signals]:
        """One step from time ``t`` (a number, or a 0-d tensor inside a compiled graph)."""
        y_new, s = self.integrator.step(self.field, t, c.y, self.dt)
        opt = c.opt
        law = self.field.learning
        if law.discrete and not self.field.frozen:  # e.g. Adam: θ was held over the step; update it now
            params, opt = law.update(c.y[1], self.field.residual_gradient(t, c.y), c.opt)
            y_new = (y_new[0], params, *y_new[2:])
        track = torch.linalg.vector_norm(c.y[0] - s.x0[:, None, :], dim=-1)
        # NaN fails `<=`, so one reduction per tensor also catches non-finite values
        ok = (y_new[0].abs().flatten(1).amax(1) <= self.bound) & (y_new[1].abs().flatten(1).amax(1) <= self.bound)
        return self._advance(t, c, y_new, track, s.uncertainty, s.bound, ok, (0,) * len(y_new))._replace(opt=opt), s

    def step_split(self, t: torch.Tensor, c: Carry, split: SplitField) -> Carry:
        """:meth:`step` with ``c.y`` in the component layout of :class:`~drcc_torch.split_loop.SplitField`."""
        y_new, (x0, *_, uncertainty, bound) = self.integrator.step(split, t, c.y, self.dt)
        x, _ = split.states(c.y)
        track = torch.sqrt(total([(xk - x0k) ** 2 for xk, x0k in zip(x, x0)]))
        largest = functools.reduce(torch.maximum, [v.abs() for v in sum(split.states(y_new), ())])
        return self._advance(t, c, y_new, track, uncertainty, bound, largest.amax(0) <= self.bound, split.batch_axes())

    def _advance(self, t: float | torch.Tensor, c: Carry, y_new: tuple[torch.Tensor, ...], track: torch.Tensor,
                 uncertainty: torch.Tensor, bound: torch.Tensor, ok: torch.Tensor, batch_axes: tuple[int, ...]) -> Carry:
        """The running metrics, and ``y_new`` kept where ``ok`` (else the element is frozen at ``c.y``);
        ``batch_axes``: where each tensor of ``y`` has its batch axis."""
        after = t >= self.settle - 1e-12
        track_max = torch.maximum(c.track_max, track * after)
        violations = c.violations + (uncertainty > bound).to(track.dtype)
        excess_max = torch.maximum(c.excess_max, uncertainty - bound)
        newly = c.active & ~ok
        active = c.active & ok
        diverged_at = torch.where(newly, torch.full_like(c.diverged_at, 0.0) + (t + self.dt), c.diverged_at)
        shape = [[1] * a + [-1] + [1] * (vn.ndim - a - 1) for vn, a in zip(y_new, batch_axes)]
        y = tuple(torch.where(active.view(sh), vn, vo) for vn, vo, sh in zip(y_new, c.y, shape))
        return Carry(y, track_max, violations, excess_max, active, diverged_at, c.opt)

    def _chunk(self, k: int | torch.Tensor, c: Carry, n: int) -> tuple[Carry, Signals]:
        c, first = self.step(k * self.dt, c)
        for j in range(1, n):
            c, _ = self.step((k + j) * self.dt, c)
        return c, first

    def _loop(self, k: torch.Tensor, n: torch.Tensor, c: Carry) -> tuple[Carry, Signals]:
        """The compiled chunk: signals at step ``k``, then steps ``k .. k + n − 1`` in a ``while_loop``;
        in the component layout of :class:`~drcc_torch.split_loop.SplitField` where that applies."""
        # time in float64 whatever sim.dtype is, as the eager path's Python floats (a 0-d tensor does not
        # promote the float32 state it meets)
        dtype = torch.float64
        split = self.split
        if split is None:
            _, first = self.field(k.to(dtype) * self.dt, c.y)
        else:  # components (N, B): the state, and the running metrics of shape (B, N) transposed
            c = c._replace(y=split.split(c.y),
                           **{key: getattr(c, key).T.clone(memory_format=torch.contiguous_format) for key in _METRICS})
            first = split.signals(split(k.to(dtype) * self.dt, c.y)[1])
        leaves, spec = tree_flatten(c)

        def cond(j, left, *flat):
            return left > 0

        def body(j, left, *flat):
            t, carry = j.to(dtype) * self.dt, tree_unflatten(list(flat), spec)
            carry = self.step(t, carry)[0] if split is None else self.step_split(t, carry, split)
            return (j + 1, left - 1, *tree_flatten(carry)[0])

        out = while_loop(cond, body, (k.clone(), n.clone(), *leaves))
        c = tree_unflatten(list(out[2:]), spec)
        if split is not None:
            # contiguous, as the chunk's inputs were: the next chunk then reuses this compilation
            c = c._replace(y=tuple(v.contiguous() for v in split.join(c.y)),
                           **{key: getattr(c, key).T.contiguous() for key in _METRICS})
        return c, first

    def chunk(self, k: int, c: Carry, n: int) -> tuple[Carry, Signals]:
        """``n`` steps from step ``k``; with ``compile``, the whole chunk is one compiled graph."""
        if not self.compile:
            return self._chunk(k, c, n)
        if self._compiled is None:
            cfg = torch._dynamo.config
            cfg.recompile_limit = max(cfg.recompile_limit, RECOMPILE_LIMIT)
            cfg.accumulated_recompile_limit = max(cfg.accumulated_recompile_limit, RECOMPILE_LIMIT)
            self._compiled = torch.compile(self._loop, dynamic=False, fullgraph=True, options={"cpp_wrapper": True})
        device = c.y[0].device
        kt = torch.tensor(k, dtype=torch.int64, device=device)
        nt = torch.tensor(n, dtype=torch.int64, device=device)
        return self._compiled(kt, nt, c)
