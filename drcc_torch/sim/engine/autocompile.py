"""``sim.compile=auto``: compile a run's chunks where the compiled run, its compilation included, is predicted
to finish well before the eager one.

The prediction counts the tensor operations of one eager step of the run (a dispatch mode over one probe
step from the start state: deterministic for a config, unlike a timing) and prices them with constants
fitted to timings of the paper run on the CPU in float64 (see docs/decisions/2026-12-22-autocompile-cost-model.md):

- eager step: ``ops · (EAGER_OP_S + B · EAGER_ELEMENT_OP_S)`` (per-operation overhead, then the arithmetic);
  replayed from its trace (``sim.trace``, :mod:`~drcc_torch.sim.engine.traced`) ``TRACED_OP_S`` per operation instead,
  after :data:`TRACE_S` to trace and check it;
- compiled step: ``COMPILED_STEP_S + ops · B · COMPILED_ELEMENT_OP_S`` (one loop iteration of generated code);
- compilation: ``COMPILE_BASE_S + ops · COMPILE_OP_S`` cold (exporting the chunk and building its package),
  :data:`WARM_S` where the package is on disk (:mod:`~drcc_torch.sim.engine.packaged`: loading it and checking its
  first call against the eager step).

For the paper run (B = 2 with its ablation) a cold compilation costs more than the whole eager run, traced
or not, and a package on disk costs a small part of it; so ``auto`` runs it eagerly (traced) until a compiled
run of the same field and shapes has built the package, and compiled from then on.
A chunk compiles only where it saves at least :data:`MARGIN` of the eager time, so a misprediction costs
little either way.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch.utils._python_dispatch import TorchDispatchMode

__all__ = [
    "Choice",
    "choose",
    "count_ops",
    "EAGER_OP_S",
    "TRACED_OP_S",
    "TRACE_S",
    "EAGER_ELEMENT_OP_S",
    "COMPILED_STEP_S",
    "COMPILED_ELEMENT_OP_S",
    "COMPILE_BASE_S",
    "COMPILE_OP_S",
    "WARM_S",
    "MARGIN",
]

# the prices, in seconds; the timings they are fitted to: docs/decisions/2026-12-22-autocompile-cost-model.md
EAGER_OP_S = (
    4.5e-6  # per operation of an eager step at small batch: Python's and the dispatcher's overhead
)
#: per operation of a traced step: the same operations replayed by TorchScript's interpreter, without Python
TRACED_OP_S = 1.6e-6
TRACE_S = 0.1  # tracing the step once and checking its first steps against the eager steps
EAGER_ELEMENT_OP_S = (
    3e-9  # per operation and batch element of an eager step: the arithmetic, at large batch
)
COMPILED_STEP_S = 2.5e-5  # one iteration of the compiled loop beside its arithmetic: the generated driver's overhead
COMPILED_ELEMENT_OP_S = 5e-10  # per operation and batch element of a compiled step
COMPILE_BASE_S, COMPILE_OP_S = (
    16.0,
    0.05,
)  # a cold compilation (export and package build): fixed, and per operation
WARM_S = 0.3  # the package on disk: loading it and checking its first call against the eager steps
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
        # Dynamo on its first call (seconds: on a cold cache, the whole of auto's extra time); this counter never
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
        return (
            f"sim.compile=auto: {how} ({self.ops} operations per step; predicted {self.eager_s:.1f} s eager, "
            f"{self.compiled_s:.1f} s compiled with a {cache} cache)"
        )


def choose(ops: int, steps: int, batch: int, warm: bool, traced: bool = False) -> Choice:
    """The choice for a run of ``steps`` steps of ``ops`` operations each over ``batch`` elements, ``warm``
    when its compiled chunk's package is on disk, ``traced`` when an eager run would replay its step's trace."""
    per_op = TRACED_OP_S if traced else EAGER_OP_S
    eager = (TRACE_S if traced else 0.0) + steps * ops * (per_op + batch * EAGER_ELEMENT_OP_S)
    compile_s = WARM_S if warm else (COMPILE_BASE_S + ops * COMPILE_OP_S)
    compiled = compile_s + steps * (COMPILED_STEP_S + ops * batch * COMPILED_ELEMENT_OP_S)
    return Choice(compiled <= MARGIN * eager, ops, eager, compiled, warm, traced)
