"""The engines a run's segments go to, and the one place a run chooses among them (:func:`chain_for`).

An engine runs a segment of :class:`~drcc_torch.sim.stepper.Stepper`: ``segment(s, points, every, last,
recorded, rows, sums) -> RunState``, ``points`` chunks of steps from ``s`` (``every`` each, the last ``last``),
the point at each chunk's first step written into the recorder's ``rows`` and, where ``recorded``, into the
diagnostics' ``sums``. Every engine computes what the stepper's eager reference computes
(:meth:`~drcc_torch.sim.stepper.Stepper.segment_eager`) and is checked against it at its first call
(:mod:`~drcc_torch.sim.engine.check`). Three engines:

- ``compiled`` (``sim.compile``, :mod:`~drcc_torch.sim.engine.compiled`): the segment as one compiled graph;
- ``traced`` (``sim.trace``, :mod:`~drcc_torch.sim.engine.traced`): the step replayed from a trace;
- ``eager``: the reference itself, every step from Python.

A run's :class:`Chain` holds the engines it may use, best first, and ends with ``eager``. An engine that cannot
run the run's segments raises :class:`Unavailable` before it writes anything; the chain then says why, once,
and gives that segment and every later one to the next engine. A new engine is a class with ``name``,
``level`` and ``segment``, and one line in :func:`chain_for`.
"""

from __future__ import annotations

import logging
from drcc_torch.sim.engine.base import Engine, Unavailable
from drcc_torch.sim.engine.traced import Traced
from drcc_torch.sim.state import RunState

__all__ = ["Eager", "Chain", "chain_for"]

log = logging.getLogger("drcc_torch.sim")


class Eager:
    """The stepper's eager reference as the chain's last engine: it always runs."""

    name, level = "eager", logging.INFO

    def __init__(self, stepper) -> None:  # a Stepper (which imports this module)
        self.stepper = stepper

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
        return self.stepper.segment_eager(s, points, every, last, recorded, rows, sums)


class Chain:
    """The engines of one run, best first (module docstring); :attr:`current` runs the next segment."""

    def __init__(self, engines: list[Engine]) -> None:
        if not engines or engines[-1].name != "eager":
            raise ValueError("an engine chain ends with the eager engine")
        self.engines = list(engines)

    @property
    def current(self) -> Engine:
        return self.engines[0]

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
        while True:
            engine = self.engines[0]
            try:
                return engine.segment(s, points, every, last, recorded, rows, sums)
            except Unavailable as why:
                self.engines.pop(0)
                nxt = self.engines[0].name
                log.log(
                    logging.INFO if why.known else engine.level,
                    "sim.%s: %s; this run goes on %s",
                    "compile" if engine.name == "compiled" else "trace",
                    why,
                    "eagerly" if nxt == "eager" else nxt,
                )


def chain_for(stepper, compiled: bool, traced: bool) -> Chain:
    """The chain of a run: ``compiled`` first where asked for (``sim.compile``, or ``auto``'s choice,
    :mod:`~drcc_torch.sim.engine.autocompile`), then ``traced`` where the stepper traces
    (:attr:`~drcc_torch.sim.stepper.Stepper.trace`: ``sim.trace`` and a field whose derivatives are all
    analytic, the autograd regressor's backward pass not being the tracer's to record), then ``eager``."""
    engines: list[Engine] = []
    if compiled:
        engines.append(stepper.compiled)
    if traced:
        engines.append(Traced(stepper))
    return Chain([*engines, Eager(stepper)])
