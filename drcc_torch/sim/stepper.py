"""The hot path: ``n`` integrator steps of the joint system as pure tensor functions (DESIGN §3).

A step advances the state-first :class:`~drcc_torch.sim.state.RunState` with the integrator, updates the
running metrics, and masks diverged batch elements, all with tensor operations (no host synchronisation), so
that a chunk of steps can be handed to ``torch.compile`` as one graph (``sim.compile``) and gives the same
numbers eagerly. The batch is the last axis of every tensor, so one ``torch.where`` per tensor masks them all.
"""

from __future__ import annotations

import os

import torch
from torch._higher_order_ops.while_loop import while_loop
from torch.utils._pytree import tree_flatten, tree_unflatten

from drcc_torch.models.layout import abs_max, as_vec, join

from drcc_torch.sim.field import ClosedLoop, Signals, tracking_error
from drcc_torch.sim.integrators import Integrator, flatten, unflatten
from drcc_torch.sim.state import RunState

__all__ = ["Stepper", "RECOMPILE_LIMIT", "WHILE_LOOP", "cacheable_loops"]

#: torch.compile keeps one cache of graphs per function, and every experiment whose numbers differ as
#: Python constants (``learning.alpha``, ``sim.dt``, a system parameter, …) adds a graph to it. Past
#: dynamo's default of 8, ``fullgraph=True`` fails the run; a sweep inside one process (a reused joblib
#: worker, a notebook) gets there quickly, so ``sim.compile`` raises the limit to this.
RECOMPILE_LIMIT = 256

#: the compiled chunk's loop: torch's on-disk FX-graph and AOT caches skip every graph holding a higher-order
#: op not marked cacheable, and ``while_loop`` is not marked in torch 2.13, so each process compiled the chunk
#: afresh (about 35 s for the paper run). Both caches hash a graph module with its submodules' code, which
#: for ``while_loop`` are its condition and body with their constants (``learning.alpha``, ``sim.dt``, …), so
#: a changed equation misses the cache as any other graph does; :func:`cacheable_loops` marks the op.
WHILE_LOOP = "torch.ops.higher_order.while_loop"


def cacheable_loops() -> None:
    """Lets the FX-graph and AOT caches keep graphs with a ``while_loop`` (keyed by torch's version as well),
    so that a second process with the same shapes and constants loads the compiled chunk instead of
    compiling it (:data:`WHILE_LOOP`). Set once, process-wide, when ``sim.compile`` first compiles."""
    import torch._inductor.config as inductor

    marked = inductor.unsafe_marked_cacheable_functions
    if WHILE_LOOP not in marked:
        inductor.unsafe_marked_cacheable_functions = {**marked, WHILE_LOOP: torch.__version__}


def _touch(path: str) -> None:
    """Creates ``path`` (and its folder); a cache folder that cannot be written is no error."""
    try:
        os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
        with open(path, "a"):
            pass
    except OSError:
        pass


class Stepper:
    """``chunk(state, n) -> (state, signals at its first step)``: ``n`` consecutive steps.

    Args:
        field: the closed-loop vector field; integrator: the fixed-step scheme; dt: the step;
        divergence_bound: the ∞-norm bound on states and weights; settle_time: start of the
        ``tracking_error_max_after_settle`` window.
        compile: run each chunk as one ``torch.compile`` graph: the signals at the chunk's first step
            (one extra evaluation of the vector field, for the recorder) and a ``while_loop`` over its
            steps, with the step count and the step index as 0-d tensors, so one compilation serves every
            chunk length and the loop runs inside the generated code (no guard check and no Python per
            step). The generated code's driver is C++ as well (``cpp_wrapper``). An unrolled chunk was
            measured before: about 4 minutes to compile 10 RK4 steps. Experiments that differ only in
            tensors (initial states and weights, seeds) reuse the compiled graph; see :data:`RECOMPILE_LIMIT`.
            Torch's on-disk caches keep the compiled chunk for the next process (:func:`cacheable_loops`).
        marker: a file created once the first compiled chunk has run (``sim.compile=auto`` reads it as "the
            caches hold this chunk").
    """

    def __init__(
        self, field: ClosedLoop, integrator: Integrator, dt: float, divergence_bound: float, settle_time: float,
        compile: bool = False, marker: str | None = None,
    ) -> None:
        self.field = field
        self.integrator = integrator
        self.dt = float(dt)
        self.bound = float(divergence_bound)
        self.settle = float(settle_time)
        self.compile = compile
        self.marker = marker
        self._compiled = None
        self._counts: dict[int, torch.Tensor] = {}  # chunk lengths as device tensors, made once
        self._dense_outputs: bool | None = None

    def time(self, step: int | torch.Tensor) -> float | torch.Tensor:
        """``t = k·dt``: a number for an eager step, a float64 0-d tensor inside a compiled graph (which the
        float32 state it meets does not promote, as the eager path's Python floats)."""
        return step * self.dt if isinstance(step, int) else step.to(torch.float64) * self.dt

    def step(self, s: RunState) -> tuple[RunState, Signals]:
        """One step from ``s`` (whose ``step`` is a number, or a 0-d tensor inside a compiled graph)."""
        t = self.time(s.step)
        y_new, sig = self.integrator.step(self.field, t, s.y, self.dt)
        opt = s.opt
        law = self.field.learning
        if law.learns and law.discrete:  # e.g. Adam: θ was held over the step; update it now
            params, opt = law.update(join(s.y[1]), join(self.field.residual_gradient(t, s.y)), s.opt)
            if self.field._mask is not None:  # the frozen elements of the ablation keep their parameters
                params = torch.where(self.field._mask > 0, params, join(s.y[1]))
            y_new = (y_new[0], as_vec(params, s.y[1]), *y_new[2:])
        clipped = s.clipped
        if law.safeguarded:  # projection, weight bound: after the step, counted where they acted
            params = join(y_new[1])
            guarded = self.field.safeguard(params)
            acted = (guarded - params).abs().amax(0) > 1e-12 * (1.0 + params.abs().amax(0))
            if self.field._mask is not None:
                acted = acted & (self.field._mask > 0)
            guarded = torch.where(acted, guarded, params)
            y_new = (y_new[0], as_vec(guarded, s.y[1]), *y_new[2:])
            clipped = (clipped if clipped.numel() else torch.zeros_like(params[0])) + acted.to(params.dtype)
        track = tracking_error(s.y[0], sig.x0)
        # NaN fails `<=`, so one reduction also catches non-finite values
        ok = torch.maximum(abs_max(y_new[0]), abs_max(y_new[1])).amax(0) <= self.bound
        after = t >= self.settle - 1e-12
        active = s.active & ok
        (new, spec), (old, _) = flatten(y_new), flatten(s.y)
        diverged_at = torch.where(s.active & ~ok, torch.full_like(s.diverged_at, 0.0) + (t + self.dt), s.diverged_at)
        y_next = unflatten([torch.where(active, vn, vo) for vn, vo in zip(new, old)], spec)  # a diverged element stays frozen
        return RunState(
            s.step + 1,
            y_next,
            torch.maximum(s.track_max, track * after),
            s.violations + (sig.uncertainty > sig.bound).to(track.dtype),
            torch.maximum(s.excess_max, sig.uncertainty - sig.bound),
            active, diverged_at, clipped, opt,
        ), sig

    def _chunk(self, s: RunState, n: int) -> tuple[RunState, Signals]:
        s, first = self.step(s)
        for _ in range(1, n):
            s, _ = self.step(s)
        return s, first

    def _loop(self, s: RunState, n: torch.Tensor) -> tuple[RunState, Signals]:
        """The compiled chunk: signals at ``s.step``, then ``n`` steps in a ``while_loop``."""
        _, first = self.field(self.time(s.step), s.y)
        leaves, spec = tree_flatten(s)

        def cond(left, *flat):
            return left > 0

        def body(left, *flat):
            new = tree_flatten(self.step(tree_unflatten(list(flat), spec))[0])[0]
            # while_loop requires the carry's strides unchanged (they differ at most on size-1 axes) and no output
            # that is its input (a metric a step leaves alone, e.g. the safeguard count without safeguards)
            return (left - 1, *(v if v.stride() == old.stride() and v is not old
                                else v.clone(memory_format=torch.contiguous_format) for v, old in zip(new, flat)))

        out = while_loop(cond, body, (n.clone(), *leaves))
        return tree_unflatten(list(out[1:]), spec), first

    def chunk(self, s: RunState, n: int) -> tuple[RunState, Signals]:
        """``n`` steps from ``s``; with ``compile``, the whole chunk is one compiled graph."""
        if not self.compile:
            return self._chunk(s, n)
        if self._compiled is None:
            cfg = torch._dynamo.config
            cfg.recompile_limit = max(cfg.recompile_limit, RECOMPILE_LIMIT)
            cfg.accumulated_recompile_limit = max(cfg.accumulated_recompile_limit, RECOMPILE_LIMIT)
            cacheable_loops()
            self._compiled = torch.compile(self._loop, dynamic=False, fullgraph=True, options={"cpp_wrapper": True})
        device = s.y[0][0].device
        k = s.step
        if n not in self._counts:
            self._counts[n] = torch.tensor(n, dtype=torch.int64, device=device)
        out, first = self._compiled(s._replace(step=torch.tensor(k, dtype=torch.int64, device=device)), self._counts[n])
        # canonical strides, as the chunk's inputs had: the next chunk then reuses this compilation (the graph's
        # outputs have the same strides at every call, so they are checked once)
        if self._dense_outputs is None:
            self._dense_outputs = out.is_dense()
            if self.marker is not None:
                _touch(self.marker)
        return (out if self._dense_outputs else out.dense())._replace(step=k + n), first
