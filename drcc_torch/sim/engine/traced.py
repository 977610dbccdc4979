"""``sim.trace``: an eager run's step recorded once by TorchScript's tracer and replayed by its interpreter.

At small batches an eager step costs Python's time more than the arithmetic's: the paper step's few hundred
tensor operations on ``(3, 1)`` tensors at ``B = 1`` replay from a trace in about a third of the time they take
from Python (docs/design.md §9, docs/decisions/2026-12-22-traced-steps.md). A trace is the step's operations
with the Python between them left out: the branches it took on Python values (a number's zero folded, a
component's form) are fixed, which is what the step's code is for a run's config and shapes, and its constants
(the field's tensors, ``sim.dt``) are baked in. So a trace is made per run, from the run's first state, in a
fraction of a second, and used only where it is exact:

- a ``TracerWarning`` while tracing refuses it: a component that turns a tensor into a Python bool, number or
  sequence would have its branch frozen at the first state's value (the library reads shapes through
  :func:`~drcc_torch.models.layout.shape`, which the tracer leaves alone);
- its first steps are compared with the eager steps (:mod:`~drcc_torch.sim.engine.check`), and one that
  disagrees is refused.

A recorded point is the first step of its chunk traced apart, the recording step
(:meth:`~drcc_torch.sim.stepper.Stepper.recording_step`), which also writes the point into the recorder's rows
and the diagnostics' sums in place, from the signals of the step's first evaluation; both traces are checked.
A refused trace leaves the run to the next engine of its chain, eager (:mod:`~drcc_torch.sim.engine.chain`), with
an info message saying why. Only fields whose derivatives are all
analytic are traced (the autograd regressor's backward pass is not the tracer's to record). ``torch.jit.trace``
is deprecated in torch 2.13 in favour of ``torch.compile`` and ``torch.export``, which compile (seconds to
minutes, :mod:`~drcc_torch.sim.engine.packaged`) rather than replay; the project pins torch 2.13, and its
deprecation warning is not repeated to users.
"""

from __future__ import annotations

import contextlib
import logging
import time
import warnings
from collections.abc import Callable, Iterator

import torch
from torch.utils._pytree import tree_flatten, tree_unflatten

from drcc_torch.models import layout
from drcc_torch.sim.field import Signals
from drcc_torch.sim.engine.base import Unavailable
from drcc_torch.sim.engine.check import disagreement
from drcc_torch.sim.recorder import ROWS
from drcc_torch.sim.state import RunState

__all__ = ["Traced", "Replay", "replay_of", "plain_shapes", "TRIAL_STEPS"]

log = logging.getLogger("drcc_torch.sim")

#: steps of a new trace compared with the eager steps from the same state
TRIAL_STEPS = 2


class Replay:
    """``run(s, n, rows, sums, i, weight)``: ``n ≥ 1`` steps from ``s`` (its ``step`` a number), the first of them
    the traced recording step (``record``: the point at ``s`` written into row ``i`` of ``rows`` and into the
    diagnostics' ``sums``), the others the traced step ``step``, both on the flat state."""

    def __init__(
        self,
        step: Callable[..., tuple[torch.Tensor, ...]],
        record: Callable[..., tuple[torch.Tensor, ...]],
        spec,
    ) -> None:
        self.step, self.record, self.spec = step, record, spec
        self._index: dict[
            int, torch.Tensor
        ] = {}  # row indices as 0-d int64 tensors, made once each

    def run(
        self, s: RunState, n: int, rows: dict, sums: tuple, i: int, weight: torch.Tensor
    ) -> RunState:
        flat, _ = _flat(s)
        if i not in self._index:
            self._index[i] = torch.tensor(i, dtype=torch.int64, device=s.active.device)
        flat = self.record(*flat, *_point_inputs(rows, sums, self._index[i], weight))
        for _ in range(n - 1):
            flat = self.step(*flat)
        return tree_unflatten(list(flat), self.spec)._replace(step=s.step + n)


def _reason(exc: Exception) -> str:
    return f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"


def _flat(s: RunState) -> tuple[tuple[torch.Tensor, ...], object]:
    """The traced step's inputs, the state's tensors (its step as a 0-d int64 tensor first), and their pytree spec."""
    leaves, spec = tree_flatten(
        s._replace(step=torch.tensor(s.step, dtype=torch.int64, device=s.active.device))
    )
    return tuple(leaves), spec


def _point_inputs(
    rows: dict, sums: tuple, i: torch.Tensor, weight: torch.Tensor
) -> tuple[torch.Tensor, ...]:
    """The recording step's inputs after the state: the row index, the weight, the rows (in :data:`ROWS`
    order), the sums kept."""
    return (i, weight, *(rows[name] for name in ROWS), *(v for v in sums if v is not None))


def _scratch(rows: dict, sums: tuple) -> tuple[dict, tuple]:
    """Copies of ``rows`` and ``sums`` to write into (a trace and its check run the step for real)."""
    return {k: v.clone() for k, v in rows.items()}, tuple(
        None if v is None else v.clone() for v in sums
    )


def _untraced_shape(v: torch.Tensor) -> torch.Size:
    """``v.shape`` read with the tracer paused: plain numbers, not traced tensors."""
    state = torch._C._get_tracing_state()
    if state is None:
        return v.shape
    torch._C._set_tracing_state(None)
    try:
        return v.shape
    finally:
        torch._C._set_tracing_state(state)


@contextlib.contextmanager
def plain_shapes() -> Iterator[None]:
    """:func:`~drcc_torch.models.layout.shape` reads shapes with the tracer paused while a trace is made."""
    previous = layout.shape_while_tracing
    layout.shape_while_tracing = _untraced_shape
    try:
        yield
    finally:
        layout.shape_while_tracing = previous


def _traced(
    fn: Callable[..., tuple[torch.Tensor, ...]], inputs: tuple[torch.Tensor, ...], what: str
):
    """``fn`` traced on ``inputs``; :class:`~drcc_torch.sim.engine.base.Unavailable` where the tracer fails or
    warns."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", torch.jit.TracerWarning)
        warnings.filterwarnings(
            "ignore", message=r".*torch\.jit\.trace. is deprecated", category=DeprecationWarning
        )
        try:
            with plain_shapes():
                traced = torch.jit.trace(fn, inputs, check_trace=False)
        except Exception as exc:  # an operation the tracer does not take
            raise Unavailable(f"the {what} cannot be traced ({_reason(exc)})") from exc
    frozen = [w for w in caught if issubclass(w.category, torch.jit.TracerWarning)]
    for w in caught:  # the step's own warnings, said as they would be eagerly
        if not issubclass(w.category, torch.jit.TracerWarning):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if frozen:
        w = frozen[0]
        raise Unavailable(
            f"the tracer warned at {w.filename}:{w.lineno} ({str(w.message).split('.')[0]})"
        )
    return traced


def replay_of(
    step: Callable[[RunState], tuple[RunState, Signals]],
    record: Callable[..., RunState],
    s: RunState,
    rows: dict,
    sums: tuple,
    weight: torch.Tensor,
) -> Replay:
    """The replay of ``step`` and of the recording step ``record(s, rows, sums, i, weight)`` (one step from ``s``
    that first writes the point at ``s``), traced from the state-first ``s`` (its ``step`` a number) and segment
    buffers shaped as ``rows`` and ``sums`` (left as they are); :class:`~drcc_torch.sim.engine.base.Unavailable`
    where a trace is refused (module docstring)."""
    leaves, spec = _flat(s)
    kept = tuple(v is not None for v in sums)
    count = len(leaves)

    def flat_step(*flat: torch.Tensor) -> tuple[torch.Tensor, ...]:
        return tuple(tree_flatten(step(tree_unflatten(list(flat), spec))[0])[0])

    def flat_record(*flat: torch.Tensor) -> tuple[torch.Tensor, ...]:
        state, (i, w), rest = (
            tree_unflatten(list(flat[:count]), spec),
            flat[count : count + 2],
            flat[count + 2 :],
        )
        row_of = dict(zip(ROWS, rest[: len(ROWS)]))
        given = iter(rest[len(ROWS) :])
        return tuple(
            tree_flatten(
                record(state, row_of, tuple(next(given) if k else None for k in kept), i, w)
            )[0]
        )

    began = time.perf_counter()
    traced_step = _traced(flat_step, leaves, "step")
    index = torch.zeros((), dtype=torch.int64, device=s.active.device)
    traced_record = _traced(
        flat_record,
        (*leaves, *_point_inputs(*_scratch(rows, sums), index, weight)),
        "recording step",
    )
    replay = Replay(traced_step, traced_record, spec)
    want_rows, want_sums = _scratch(rows, sums)
    want = record(s, want_rows, want_sums, 0, weight)
    for _ in range(TRIAL_STEPS - 1):
        want, _ = step(want)
    got_rows, got_sums = _scratch(rows, sums)
    try:
        got = replay.run(s, TRIAL_STEPS, got_rows, got_sums, 0, weight)
    except (
        Exception
    ) as exc:  # e.g. the interpreter's passes on tensors without data (the meta device)
        raise Unavailable(f"the traced step does not run ({_reason(exc)})") from exc

    def written(state: RunState, rows_: dict, sums_: tuple) -> list[torch.Tensor]:
        return [
            *tree_flatten(state._replace(step=0))[0],
            *(rows_[name] for name in ROWS),
            *(v for v in sums_ if v is not None),
        ]

    differs = disagreement(written(got, got_rows, got_sums), written(want, want_rows, want_sums))
    if differs is not None:
        raise Unavailable(f"the traced step disagrees with the eager one ({differs})")
    log.debug(
        "sim.trace: step and recording step traced and checked in %.3f s",
        time.perf_counter() - began,
    )
    return replay


class Traced:
    """The ``traced`` engine (:mod:`~drcc_torch.sim.engine.chain`): a segment's steps replayed from the traces
    made at its first segment (:func:`replay_of`)."""

    name, level = "traced", logging.INFO

    def __init__(self, stepper) -> None:
        self.stepper = stepper
        self.replay: Replay | None = None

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
        st = self.stepper
        given = st.weights[recorded]  # the weight as the traces' input
        if self.replay is None:
            self.replay = replay_of(st.step, st.recording_step, s, rows, sums, given)
        replay = self.replay
        return st.points(
            s,
            points,
            every,
            last,
            recorded,
            rows,
            sums,
            lambda s, n, j: replay.run(s, n, rows, sums, j, given),
        )
