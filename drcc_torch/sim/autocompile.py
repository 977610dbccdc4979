"""``sim.compile=auto``: compile a run's chunks where the compiled run, its compilation included, is predicted
to finish well before the eager one.

The prediction counts the tensor operations of one eager step of the run (a dispatch mode over one probe
step from the start state: deterministic for a config, unlike a timing) and prices them with constants
measured on a 2-core x86 CPU with torch 2.13, float64 (the paper run with its ablation: 426 operations per step):

- eager step: ``ops · (EAGER_OP_S + B · EAGER_ELEMENT_OP_S)`` (per-operation overhead, then the arithmetic);
  replayed from its trace (``sim.trace``, :mod:`~drcc_torch.sim.traced`) ``TRACED_OP_S`` per operation instead,
  after :data:`TRACE_S` to trace and check it;
- compiled step: ``COMPILED_STEP_S + ops · B · COMPILED_ELEMENT_OP_S`` (one loop iteration of generated code);
- compilation: ``COMPILE_BASE_S + ops · COMPILE_OP_S`` cold (exporting the chunk and building its package),
  :data:`WARM_S` where the package is on disk (:mod:`~drcc_torch.sim.packaged`: loading it and checking its
  first call against the eager step).

Measured: the paper run (B = 2 with its ablation, 6000 steps) takes 10–12 s eager from Python (19–20 s on a slower
day), 5.7 s replayed from its trace on that day, 48–67 s compiled with the package to build and under 1 s with it
on disk; the model predicts 11.5 s, 4.2 s, 37 s and 0.45 s, so ``auto`` runs it eagerly (traced) until a compiled
run of the same field and shapes has built the package, and compiled from then on.
A chunk compiles only where it saves at least :data:`MARGIN` of the eager time, so a misprediction costs
little either way.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch.utils._python_dispatch import TorchDispatchMode

__all__ = ["Choice", "choose", "count_ops", "EAGER_OP_S", "TRACED_OP_S", "TRACE_S", "EAGER_ELEMENT_OP_S", "COMPILED_STEP_S",
           "COMPILED_ELEMENT_OP_S", "COMPILE_BASE_S", "COMPILE_OP_S", "WARM_S", "MARGIN"]

EAGER_OP_S = 4.5e-6  # per operation at small batch, Python included (measured 4.5 µs for the paper step)
#: per operation of a traced step: the paper step replayed in 0.64 ms (1.55 µs per operation) where Python ran it
#: in 1.81 ms (4.4 µs), in the same process
TRACED_OP_S = 1.6e-6
TRACE_S = 0.1  # tracing the step and checking it against the eager steps (0.05-0.1 s for the paper run)
EAGER_ELEMENT_OP_S = 3e-9  # per operation and batch element (B = 1024: 6.4 µs per operation; B = 16384: 62)
COMPILED_STEP_S = 2.5e-5  # one step of the compiled loop at B = 1 (22–24 µs measured)
COMPILED_ELEMENT_OP_S = 5e-10  # B = 16384: 4.7 ms per compiled step
COMPILE_BASE_S, COMPILE_OP_S = 16.0, 0.05  # cold: 43–44 s for the paper step (export and package build)
WARM_S = 0.3  # the package on disk: loaded in 5 ms, its first call checked against 10 eager steps
#: compile only where the compiled run is predicted to take at most this share of the eager one
MARGIN = 0.75


class _Counter(TorchDispatchMode):
    """Counts the ATen operations run under it."""

    def __init__(self) -> None:
        super().__init__()
        self.count = 0

    @classmethod
    def _should_skip_dynamo(cls) -> bool:
        # torch wraps a dispatch mode's __torch_dispatch__ to keep Dynamo out of it, and that wrapper imports
        # Dynamo on its first call (1.5-2 s, the whole of auto's extra time on a cold cache); this counter never
        # runs under compilation, so it goes without the wrapper
        return False

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        self.count += 1
        return func(*args, **(kwargs or {}))


def count_ops(step, state) -> int:
    """The number of tensor operations ``step(state)`` runs (its result is discarded)."""
    with torch.no_grad(), _Counter() as counter:
        step(state)
    return counter.count


@dataclass(frozen=True)
class Choice:
    """What ``auto`` chose, and the predictions it chose from (seconds)."""

    compile: bool
    ops: int
    eager_s: float
    compiled_s: float
    warm: bool
    traced: bool = False

    def describe(self) -> str:
        how = "compiled" if self.compile else ("eager, traced" if self.traced else "eager")
        cache = "warm" if self.warm else "cold"
        return (f"sim.compile=auto: {how} ({self.ops} operations per step; predicted {self.eager_s:.1f} s eager, "
                f"{self.compiled_s:.1f} s compiled with a {cache} cache)")


def choose(ops: int, steps: int, batch: int, warm: bool, traced: bool = False) -> Choice:
    """The choice for a run of ``steps`` steps of ``ops`` operations each over ``batch`` elements, ``warm``
    when its compiled chunk's package is on disk, ``traced`` when an eager run would replay its step's trace."""
    per_op = TRACED_OP_S if traced else EAGER_OP_S
    eager = (TRACE_S if traced else 0.0) + steps * ops * (per_op + batch * EAGER_ELEMENT_OP_S)
    compile_s = WARM_S if warm else (COMPILE_BASE_S + ops * COMPILE_OP_S)
    compiled = compile_s + steps * (COMPILED_STEP_S + ops * batch * COMPILED_ELEMENT_OP_S)
    return Choice(compiled <= MARGIN * eager, ops, eager, compiled, warm, traced)
