"""A segment compiled (``sim.compile``): the stepper's segment as one graph of ``while_loop`` s, exported and built
into a package on disk (:mod:`~drcc_torch.sim.engine.packaged`), or compiled by ``torch.compile`` in the process
where it cannot be exported; every first call checked against the stepper's eager reference
(:mod:`~drcc_torch.sim.engine.check`).

:class:`~drcc_torch.sim.stepper.Stepper` computes a step; :class:`CompiledSegments`, the chain's ``compiled``
engine (:mod:`~drcc_torch.sim.engine.chain`), runs its segments compiled, and is
:class:`~drcc_torch.sim.engine.base.Unavailable` where the compiled segment disagrees with the eager one.
The compiled segment is a ``while_loop`` over the points, each writing its row into the recorder's buffers and
the diagnostics' sums in place, with an inner ``while_loop`` over the chunk's steps; the counts and the step
index are 0-d tensors, so one compilation serves every segment, and the loops run inside the generated C++ code
(no Python per step or point). An unrolled chunk's compilation grows with its steps, to minutes for ten RK4
steps (docs/decisions/2026-12-22-compiled-loops.md). The graph is exported and compiled into a package on disk
(:mod:`~drcc_torch.sim.engine.packaged`) named by its content, so a later process with the same field,
settings and shapes loads it without tracing; runs that differ only in their initial states and weights
(seeds) or their length share it. Within the engine, a segment that cannot be packaged is compiled by ``torch.compile`` in the process, and one
too large for the CPU's caches runs in batch slices (:mod:`~drcc_torch.sim.engine.slices`).
"""

from __future__ import annotations

import logging

import torch
from torch._higher_order_ops.while_loop import while_loop
from torch.utils._pytree import tree_flatten, tree_unflatten

from drcc_torch.sim.engine import slices
from drcc_torch.sim.engine.base import Unavailable, compiling
from drcc_torch.sim.engine.check import check, expected
from drcc_torch.sim.engine.fingerprint import fingerprint
from drcc_torch.sim.engine.packaged import Packaged, inductor_configs, source_digest
from drcc_torch.sim.state import RunState

__all__ = ["CompiledSegments", "RECOMPILE_LIMIT", "WHILE_LOOP", "cacheable_loops"]

log = logging.getLogger("drcc_torch.sim")

_FALLBACKS: dict[
    str, object
] = {}  # torch.compile'd segments that could not be packaged, by package name
_CHECKED: dict[
    str, str | None
] = {}  # of those, how their first call compared with the eager steps (None: agreed)

#: (the fallback of a segment that cannot be packaged) torch.compile keeps one cache of graphs per function, and every experiment whose numbers differ as
#: Python constants (``learning.alpha``, ``sim.dt``, a system parameter, …) adds a graph to it. Past
#: dynamo's default of 8, ``fullgraph=True`` fails the run; a sweep inside one process (a reused joblib
#: worker, a notebook) gets there quickly, so ``sim.compile`` raises the limit to this.
RECOMPILE_LIMIT = 256

#: (the fallback) the compiled chunk's loop: torch's on-disk FX-graph and AOT caches skip every graph holding a higher-order
#: op not marked cacheable, and ``while_loop`` is not marked in torch 2.13, so each process compiled the chunk
#: afresh, which for the paper run takes far longer than the compiled loop itself
#: (docs/decisions/2026-12-22-compiled-loops.md). Both caches hash a graph module with its submodules' code, which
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


class CompiledSegments:
    """The compiled segments of one :class:`~drcc_torch.sim.stepper.Stepper` (its field, integrator and settings),
    made at the first call and kept for the run.

    ``records_inside``: whether a compiled segment records its points itself: not where the field
    differentiates a network (torch.func inside the loop): torch 2.13 cannot functionalize that beside buffers
    updated in place, so such a segment is one chunk that returns its first point's signals, recorded by the
    stepper; nor can torch.export take it, so it is compiled by torch.compile in the process (Dynamo traces it
    again in every process; torch's on-disk caches then serve its code, :func:`cacheable_loops`).
    """

    name, level = "compiled", logging.WARNING

    def __init__(self, stepper) -> None:
        self.stepper = stepper
        self.field = field = stepper.field
        self.records_inside = field.regressor == "analytic"
        self._compiled = None
        self._compiled_name: str | None = (
            None  # the package name its torch.compile fallback goes by
        )
        self._counts: dict[
            tuple[int, int], torch.Tensor
        ] = {}  # counts as device tensors, made once per position
        self._none = tuple(torch.zeros(0, dtype=field.dtype, device=field.device) for _ in range(2))
        self._dense_outputs: bool | None = None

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
        """:meth:`Stepper.segment <drcc_torch.sim.stepper.Stepper.segment>` compiled: one call where the segment
        records inside the graph (per batch slice, :mod:`~drcc_torch.sim.engine.slices`), else one compiled chunk per
        point, the point recorded from the chunk's first signals; :class:`~drcc_torch.sim.engine.base.Unavailable`
        (nothing written) where the compiled chunk disagrees with the eager steps at its first call."""
        weight = 1.0 if recorded else 0.0
        if self.records_inside:
            out = self._inside(s, rows, sums, points, every, last, recorded)
            if out is not None:
                return out._replace(step=s.step + every * (points - 1) + last)
        for j in range(points):  # one compiled chunk per point, the point recorded here
            n = every if j < points - 1 else last
            out, first = self._call(self._graph_args(s, rows, sums, 1, every, n, recorded))
            self.stepper.record(s, first, rows, sums, j, weight)
            s = self._canonical(out)._replace(step=s.step + n)
        return s

    def _segment_graph(
        self,
        s: RunState,
        points: torch.Tensor,
        every: torch.Tensor,
        last: torch.Tensor,
        weight: torch.Tensor,
        rows: dict,
        sums: tuple,
    ) -> RunState:
        """:meth:`_segment_eager` as the compiled graph: a ``while_loop`` over the points, each recording its
        row (``rows`` and ``sums`` are updated in place) and running its chunk as an inner ``while_loop``."""
        leaves, spec = tree_flatten(s)
        if (
            not self.records_inside
        ):  # one chunk: its first point's signals out, the point recorded by the caller
            _, first = self.field(self.stepper.time(s.step), s.y)

        def fresh(new, flat):
            # while_loop requires the carry's strides unchanged (they differ at most on size-1 axes) and no output
            # that is its input (a metric a step leaves alone, e.g. the safeguard count without safeguards)
            return tuple(
                v
                if v.stride() == old.stride() and v is not old
                else v.clone(memory_format=torch.contiguous_format)
                for v, old in zip(new, flat)
            )

        def steps_left(left, *flat):
            return left > 0

        def one_step(left, *flat):
            return (
                left - 1,
                *fresh(
                    tree_flatten(self.stepper.step(tree_unflatten(list(flat), spec))[0])[0], flat
                ),
            )

        def points_left(left, i, *flat):
            return left > 0

        def one_point(left, i, *flat):
            self.stepper.note(tree_unflatten(list(flat), spec), rows, sums, i, weight)
            out = while_loop(
                steps_left, one_step, (torch.where(left > 1, every, last).clone(), *flat)
            )
            return (left - 1, i + 1, *fresh(out[1:], flat))

        if not self.records_inside:
            out = while_loop(steps_left, one_step, (last.clone(), *leaves))
            return tree_unflatten(list(out[1:]), spec), first
        out = while_loop(
            points_left, one_point, (points.clone(), torch.zeros_like(points), *leaves)
        )
        return tree_unflatten(list(out[2:]), spec)

    def _reference(self, s, points, every, last, weight, rows, sums) -> RunState:
        """What the compiled segment computes, eagerly (a package's first call is checked against it)."""
        k = int(s.step)
        if not self.records_inside:  # one chunk of `last` steps, and the signals at its first
            out = s._replace(step=k)
            for _ in range(int(last)):
                out, _ = self.stepper.step(out)
            return out._replace(
                step=torch.tensor(out.step, dtype=torch.int64, device=s.step.device)
            ), self.field(self.stepper.time(k), s.y)[1]
        out = self.stepper.segment_eager(
            s._replace(step=k), int(points), int(every), int(last), float(weight) > 0, rows, sums
        )
        return out._replace(step=torch.tensor(out.step, dtype=torch.int64, device=s.step.device))

    def _tensors(self, *numbers: int) -> tuple[torch.Tensor, ...]:
        """Integers as 0-d int64 tensors on the run's device, each made once per position (distinct objects even
        where the numbers are equal: torch.export would take one tensor passed twice for one input)."""
        out = []
        for slot, n in enumerate(numbers):
            if (slot, n) not in self._counts:
                self._counts[(slot, n)] = torch.tensor(
                    n, dtype=torch.int64, device=self.field.device
                )
            out.append(self._counts[(slot, n)])
        return tuple(out)

    def _graph_args(
        self,
        s: RunState,
        rows: dict,
        sums: tuple,
        points: int,
        every: int,
        last: int,
        recorded: bool,
    ) -> tuple:
        k = torch.tensor(s.step, dtype=torch.int64, device=self.field.device)
        sums = tuple(
            e if v is None else v for v, e in zip(sums, self._none)
        )  # a sum not kept: an empty graph input
        return (
            s._replace(step=k),
            *self._tensors(points, every, last),
            self.stepper.weights[recorded],
            rows,
            sums,
        )

    def package(
        self,
        s: RunState,
        points: int,
        every: int,
        last: int,
        recorded: bool,
        rows: dict,
        sums: tuple,
    ) -> Packaged:
        """The packaged segment for arguments shaped as these (named by everything it bakes in, see
        :mod:`~drcc_torch.sim.engine.packaged`): the one a compiled run of this stepper uses, the segment that records
        outside the graph where the one recording inside was refused (this stepper then records outside)."""
        package = self._package_for(
            self._graph_args(*self._first_slice(s, rows, sums), points, every, last, recorded)
        )
        if self.records_inside and package.refused:
            self.records_inside = False
            package = self._package_for(
                self._graph_args(s, rows, sums, points, every, last, recorded)
            )
        return package

    def _slices(self, s: RunState) -> tuple[list[tuple[int, int]], int, int] | None:
        """The batch slices ``[start, stop)`` a compiled segment that records inside runs in, with a slice's size and
        the batch's (:mod:`~drcc_torch.sim.engine.slices`); ``None``: one call for the whole batch."""
        if not self.records_inside or self.stepper.slice_bytes is None:
            return None
        batch = int(s.active.shape[-1])
        spans = slices.bounds(
            self.field,
            s,
            batch,
            slices.SLICE_BYTES if self.stepper.slice_bytes == "auto" else self.stepper.slice_bytes,
        )
        return None if spans is None else (spans, spans[0][1], batch)

    def _first_slice(self, s: RunState, rows: dict, sums: tuple) -> tuple[RunState, dict, tuple]:
        """``(s, rows, sums)`` cut to the segment's first batch slice (as they are where it has one piece)."""
        sliced = self._slices(s)
        if sliced is None:
            return s, rows, sums
        _, size, batch = sliced
        return self._part(s, rows, sums, 0, size, size, batch)

    @staticmethod
    def _part(
        s: RunState, rows: dict, sums: tuple, start: int, stop: int, size: int, batch: int
    ) -> tuple[RunState, dict, tuple]:
        """Batch elements ``[start, stop)`` of a segment's arguments, padded to ``size`` (:func:`~drcc_torch.sim.engine.slices.cut`):
        the state and the sums copied, the rows (which the segment only writes) fresh."""
        return (
            slices.cut(s, start, stop, size, batch),
            slices.cut(rows, start, stop, size, batch, blank=True),
            slices.cut(sums, start, stop, size, batch),
        )

    def _package_for(self, args: tuple) -> Packaged:
        leaves, spec = tree_flatten(args)
        shapes = [(v.dtype, tuple(v.shape), tuple(v.stride()), v.device.type) for v in leaves]
        configs = inductor_configs(
            args[0].y[0][0].numel()
        )  # by the size of a state component, (N, B)
        # the thread count too: inductor writes a kernel's loops for it (OpenMP from two threads on), so a package
        # built at one count would run at that count in a process set to another
        name = fingerprint(
            self.field,
            self.stepper.integrator,
            self.stepper.dt,
            self.stepper.bound,
            self.stepper.settle,
            self.records_inside,
            shapes,
            str(spec),
            source_digest(),
            sorted(configs.items()),
            torch.get_num_threads(),
        )
        return Packaged(
            self._segment_graph, name, self._reference, trial=self._trial, configs=configs
        )

    def _trial(self, args: tuple) -> tuple:
        """A package's check: two points of two steps each from the first call's state (the reference runs
        eagerly); one point where the segment records outside the graph."""
        s, _, _, _, weight, rows, sums = args
        return (s, *self._tensors(2 if self.records_inside else 1, 2, 2), weight, rows, sums)

    def _torch_compiled(self, name: str):
        """The fallback: ``torch.compile`` of the segment, one per package name in this process (a later stepper
        with the same name computes the same, so it reuses the first one's compiled code)."""
        self._compiled_name = name
        if name not in _FALLBACKS:
            cfg = torch._dynamo.config
            cfg.recompile_limit = max(cfg.recompile_limit, RECOMPILE_LIMIT)
            cfg.accumulated_recompile_limit = max(cfg.accumulated_recompile_limit, RECOMPILE_LIMIT)
            cacheable_loops()
            _FALLBACKS[name] = torch.compile(
                self._segment_graph, dynamic=False, fullgraph=True, options={"cpp_wrapper": True}
            )
        return _FALLBACKS[name]

    def _inside(self, s: RunState, rows: dict, sums: tuple, *counts) -> RunState | None:
        """A segment that records inside the graph (``counts``: points, every, last, recorded): one compiled call,
        or one per batch slice (:mod:`~drcc_torch.sim.engine.slices`), their rows and sums copied into ``rows`` and
        ``sums`` once every slice has run; ``None`` as :meth:`_call` (nothing written then)."""
        sliced = self._slices(s)
        if sliced is None:
            out = self._call(self._graph_args(s, rows, sums, *counts))
            return None if out is None else self._canonical(out)
        spans, size, batch = sliced
        outs, written = [], []
        for a, b in spans:
            part_s, part_rows, part_sums = self._part(s, rows, sums, a, b, size, batch)
            out = self._call(self._graph_args(part_s, part_rows, part_sums, *counts))
            if out is None:
                return None
            outs.append(self._canonical(out))
            written.append((part_rows, part_sums))
        for (a, b), part in zip(spans, written):
            slices.paste((rows, sums), part, a, b, batch)
        return slices.join(outs, spans, s, batch)

    def _canonical(self, out: RunState) -> RunState:
        """Canonical strides, as the segment's inputs had: the next call then reuses this compilation (the
        graph's outputs have the same strides at every call, so they are checked once)."""
        if self._dense_outputs is None:
            self._dense_outputs = out.is_dense()
        return out if self._dense_outputs else out.dense()

    def _call(self, args: tuple):
        """The compiled segment on ``args``; ``None`` where a segment that records inside the graph cannot be
        packaged or disagrees with the eager one, after which segments record outside it (``records_inside``
        false: a plain loop of steps, the form compiled before segments recorded themselves);
        :class:`~drcc_torch.sim.engine.base.Unavailable` where the torch.compile fallback disagrees
        (:meth:`_checked`)."""
        if self._compiled is None:
            package = self._package_for(args)
            # torch.export does not take torch.func inside a while_loop (torch 2.13): such a field compiles in-process
            self._compiled = (
                package
                if self.field.regressor == "analytic"
                else self._torch_compiled(package.name)
            )
        if not isinstance(self._compiled, Packaged):
            return self._checked(args)
        known = self._compiled.failed  # said before: not warned again
        try:
            return self._compiled(*args)
        except (
            Exception
        ) as exc:  # an operation torch.export or AOTInductor does not take, or a disagreement
            reason = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
            if self.records_inside:
                (log.info if known else log.warning)(
                    "sim.compile: the segment that records its points could not be packaged (%s); compiling chunks "
                    "that return their first point instead",
                    reason,
                )
                self.records_inside, self._compiled, self._dense_outputs = False, None, None
                return None
            if self._compiled.name not in _FALLBACKS:
                log.warning(
                    "sim.compile: the segment could not be packaged (%s); compiling it with torch.compile in "
                    "this process instead",
                    reason,
                )
            self._compiled = self._torch_compiled(self._compiled.name)
        return self._checked(args)

    def _checked(self, args: tuple):
        """The torch.compile fallback on ``args``, its first call in the process checked as a package's is (two
        steps from the state against the eager ones); :class:`~drcc_torch.sim.engine.base.Unavailable` where
        it disagrees (``known`` after the first time in this process for this segment)."""
        name = self._compiled_name
        known = name in _CHECKED
        if not known:
            flat, spec = tree_flatten(self._trial(args))
            want, _, given = expected(self._reference, flat, spec)
            with (
                compiling()
            ):  # the first call compiles, on copies of the inputs: a stop ends it at once
                _CHECKED[name] = check(
                    lambda xs: tree_flatten(self._compiled(*tree_unflatten(xs, spec)))[0],
                    flat,
                    want,
                    given,
                )
        if _CHECKED[name] is not None:
            self._compiled = None
            raise Unavailable(
                f"the compiled chunk disagrees with the eager steps ({_CHECKED[name]})", known
            )
        return self._compiled(*args)
