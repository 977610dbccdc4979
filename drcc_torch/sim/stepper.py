"""The hot path: integrator steps of the joint system as pure tensor functions (DESIGN §3).

A step advances the state-first :class:`~drcc_torch.sim.state.RunState` with the integrator, updates the
running metrics, and masks diverged batch elements, all with tensor operations (no host synchronisation), so
that a chunk of steps can be handed to ``torch.compile`` as one graph (``sim.compile``) and gives the same
numbers eagerly. The batch is the last axis of every tensor, so one ``torch.where`` per tensor masks them all.
"""

from __future__ import annotations

import torch

from drcc_torch.models.layout import abs_max, as_vec, join, shape

from drcc_torch.sim.diagnostics import note
from drcc_torch.sim.field import ClosedLoop, Signals, tracking_error
from drcc_torch.sim.integrators import Integrator
from drcc_torch.sim.engine.chain import chain_for
from drcc_torch.sim.engine.compiled import CompiledSegments
from drcc_torch.sim.recorder import put
from drcc_torch.sim.state import RunState
from drcc_torch.sim.tree import flatten, unflatten

__all__ = ["Stepper"]


class Stepper:
    """What a step computes (:meth:`step`) and the eager reference of a segment of steps (:meth:`segment_eager`);
    :meth:`segment` hands a segment to the run's engines (:mod:`~drcc_torch.sim.engine.chain`).

    Args:
        field: the closed-loop vector field; integrator: the fixed-step scheme; dt: the step;
        divergence_bound: the ∞-norm bound on states and weights; settle_time: start of the
        ``tracking_error_max_after_settle`` window.
        compile: the segments run compiled where they can (:mod:`~drcc_torch.sim.engine.compiled`), else as
            ``trace`` says (:mod:`~drcc_torch.sim.engine.chain`).
        slice_bytes: those slices' share of the loop state at most (``"auto"``:
            :data:`~drcc_torch.sim.engine.slices.SLICE_BYTES`; ``None``: the whole batch in one call).
        trace: an uncompiled segment replays the step traced once from the run's first state
            (:mod:`~drcc_torch.sim.engine.traced`) where the field's derivatives are analytic and the trace is
            exact; false: every step runs from Python (for a debugger inside a component).
    """

    def __init__(
        self,
        field: ClosedLoop,
        integrator: Integrator,
        dt: float,
        divergence_bound: float,
        settle_time: float,
        compile: bool = False,
        slice_bytes: int | str | None = "auto",
        trace: bool = False,
    ) -> None:
        self.field = field
        self.integrator = integrator
        self.dt = float(dt)
        self.bound = float(divergence_bound)
        self.settle = float(settle_time)
        self.slice_bytes = slice_bytes
        # a recorded point's weight in the diagnostics' sums, and an unrecorded one's, as compiled and traced inputs
        self.weights = {
            flag: torch.tensor(float(flag), dtype=field.dtype, device=field.device)
            for flag in (False, True)
        }
        self.compiled = CompiledSegments(
            self
        )  # made here: a compiled run's package is named before the run
        self.trace = bool(trace) and field.regressor == "analytic"
        #: the engines this stepper's segments go to, best first (:mod:`~drcc_torch.sim.engine.chain`)
        self.engines = chain_for(self, compile, self.trace)

    def time(self, step: int | torch.Tensor) -> float | torch.Tensor:
        """``t = k·dt``: a number for an eager step, a float64 0-d tensor inside a compiled graph (which the
        float32 state it meets does not promote, as the eager path's Python floats)."""
        return step * self.dt if isinstance(step, int) else step.to(torch.float64) * self.dt

    def step(self, s: RunState) -> tuple[RunState, Signals]:
        """One step from ``s`` (whose ``step`` is a number, or a 0-d tensor inside a compiled graph)."""
        t = self.time(s.step)
        y_new, sig = self.integrator.step(self.field, t, s.y, self.dt)
        law = self.field.learning
        if (
            law.learns and law.discrete
        ):  # e.g. Adam: θ and h were held over the step; update them now
            params, own = law.update(
                join(s.y[1]), join(self.field.residual_gradient(t, s.y)), s.y[4]
            )
            if (
                self.field._mask is not None
            ):  # the frozen elements of the ablation keep their parameters
                params = torch.where(self.field._mask > 0, params, join(s.y[1]))
            y_new = (y_new[0], as_vec(params, s.y[1]), *y_new[2:4], tuple(own))
        clipped = s.clipped
        if law.safeguarded:  # projection, weight bound: after the step, counted where they acted
            params = join(y_new[1])
            guarded = self.field.safeguard(params)
            acted = (guarded - params).abs().amax(0) > 1e-12 * (1.0 + params.abs().amax(0))
            if self.field._mask is not None:
                acted = acted & (self.field._mask > 0)
            guarded = torch.where(acted, guarded, params)
            y_new = (y_new[0], as_vec(guarded, s.y[1]), *y_new[2:])
            clipped = (clipped if shape(clipped)[0] else torch.zeros_like(params[0])) + acted.to(
                params.dtype
            )
        track = tracking_error(s.y[0], sig.x0)
        # NaN fails `<=`, so one reduction also catches non-finite values
        ok = torch.maximum(abs_max(y_new[0]), abs_max(y_new[1])).amax(0) <= self.bound
        after = t >= self.settle - 1e-12
        active = s.active & ok
        (new, spec), (old, _) = flatten(y_new), flatten(s.y)
        diverged_at = torch.where(
            s.active & ~ok, torch.full_like(s.diverged_at, 0.0) + (t + self.dt), s.diverged_at
        )
        y_next = unflatten(
            [torch.where(active, vn, vo) for vn, vo in zip(new, old)], spec
        )  # a diverged element stays frozen
        return RunState(
            s.step + 1,
            y_next,
            torch.maximum(s.track_max, track * after),
            s.violations + (sig.uncertainty > sig.bound).to(track.dtype),
            torch.maximum(s.excess_max, sig.uncertainty - sig.bound),
            active,
            diverged_at,
            clipped,
        ), sig

    # ------------------------------------------------------------------ segments: recorded points and their chunks
    def note(self, s: RunState, rows: dict, sums: tuple, i, weight) -> None:
        """The point at ``s`` into row ``i`` of ``rows`` and into the diagnostics' ``sums`` (``weight`` 0: not
        a recorded point's, left out of the sums)."""
        self.record(s, self.field(self.time(s.step), s.y)[1], rows, sums, i, weight)

    def recording_step(self, s: RunState, rows: dict, sums: tuple, i, weight) -> RunState:
        """One step from ``s``, the point at ``s`` written first as :meth:`note` writes it, from the signals of
        the step's first evaluation (the field at ``s``: the integrator returns them), so that a recorded point
        costs no evaluation of its own."""
        out, sig = self.step(s)
        self.record(s, sig, rows, sums, i, weight)
        return out

    def record(self, s: RunState, sig: Signals, rows: dict, sums: tuple, i, weight) -> None:
        """The point at ``s`` with its signals ``sig`` into row ``i`` of ``rows`` and into ``sums`` (an empty
        tensor or ``None``: a sum not kept)."""
        put(rows, i, s.y, sig)
        note(
            self.field,
            self.time(s.step),
            s.y,
            sig,
            *(v if v is not None and 0 not in shape(v) else None for v in sums),
            weight,
        )

    @property
    def compile(self) -> bool:
        """Whether this stepper's segments run compiled (false once a compiled segment was refused)."""
        return self.engines.current.name == "compiled"

    @property
    def traced(self) -> bool:
        """Whether this stepper's segments replay a trace of the step (made at the first one)."""
        engine = self.engines.current
        return engine.name == "traced" and engine.replay is not None

    def segment_eager(
        self,
        s: RunState,
        points: int,
        every: int,
        last: int,
        recorded: bool,
        rows: dict,
        sums: tuple,
    ) -> RunState:
        """The eager reference: the segment (:meth:`segment`) with every step from Python, which every engine
        computes and is checked against."""
        weight = 1.0 if recorded else 0.0

        def chunk(s: RunState, n: int, j: int) -> RunState:
            s = self.recording_step(s, rows, sums, j, weight)
            for _ in range(n - 1):
                s, _ = self.step(s)
            return s

        return self.points(s, points, every, last, recorded, rows, sums, chunk)

    def points(
        self,
        s: RunState,
        points: int,
        every: int,
        last: int,
        recorded: bool,
        rows: dict,
        sums: tuple,
        chunk,
    ) -> RunState:
        """A segment's loop over its points, for the engines that run it from Python: point ``j``'s chunk of
        ``n ≥ 1`` steps by ``chunk(s, n, j)`` (which writes the point), a point without steps only noted."""
        for j in range(points):
            n = every if j < points - 1 else last
            if n == 0:
                self.note(s, rows, sums, j, 1.0 if recorded else 0.0)
            else:
                s = chunk(s, n, j)
        return s

    def segment(
        self,
        s: RunState,
        points: int,
        every: int,
        last: int,
        recorded: bool,
        rows: dict,
        sums: tuple,
    ) -> RunState:
        """``points`` chunks from ``s``: ``every`` steps each, the last ``last`` steps; before each, the point at
        its first step is written into row ``j`` of ``rows`` (:func:`~drcc_torch.sim.recorder.put`) and, where
        ``recorded``, into the diagnostics' ``sums`` (:func:`~drcc_torch.sim.diagnostics.note`), by the first
        engine of :attr:`engines` that can run it."""
        return self.engines.segment(s, points, every, last, recorded, rows, sums)

    def package(
        self,
        s: RunState,
        points: int,
        every: int,
        last: int,
        recorded: bool,
        rows: dict,
        sums: tuple,
    ):
        """The package a compiled run of this stepper runs its segments with (:meth:`CompiledSegments.package
        <drcc_torch.sim.engine.compiled.CompiledSegments.package>`)."""
        return self.compiled.package(s, points, every, last, recorded, rows, sums)
