"""``sim.compile=auto``: compile a run's chunks where the compiled run, its compilation included, is predicted
to finish well before the eager one.

The prediction prices what one eager step of the run does, counted by a dispatch mode over one probe step from
the start state (deterministic for a config, unlike a timing): its tensor operations, the elements they write,
and the multiply-adds of its matrix products (:class:`Cost`); the prices are constants fitted to timings on the
CPU in float64 (docs/decisions/2026-12-22-autocompile-cost-model.md,
docs/decisions/2026-12-22-autocompile-sizes.md):

- eager step: ``ops · EAGER_OP_S + elements · EAGER_ELEMENT_S + flops · FLOP_S`` (per-operation overhead,
  then the arithmetic); replayed from its trace (``sim.trace``, :mod:`~drcc_torch.sim.engine.traced`)
  ``TRACED_OP_S`` per operation instead, after :data:`TRACE_S` to trace and check it;
- compiled step: ``COMPILED_STEP_S + elements · COMPILED_ELEMENT_S + flops · FLOP_S`` (one loop iteration of
  generated code: fused elementwise work, the same matrix products);
- compilation: ``COMPILE_BASE_S + ops · COMPILE_OP_S`` cold (exporting the chunk and building its package),
  :data:`WARM_S` where the package is on disk (:mod:`~drcc_torch.sim.engine.packaged`: loading it and checking its
  first call against the eager step).

For the paper run (B = 2 with its ablation) a cold compilation costs more than the whole eager run, traced
or not, and a package on disk costs a small part of it; so ``auto`` runs it eagerly (traced) until a compiled
run of the same field and shapes has built the package, and compiled from then on. A network critic's step is
dominated by its elements and products (a least-squares gain of ``p × p`` per follower), which a count of
operations alone does not see.
A chunk compiles only where it saves at least :data:`MARGIN` of the eager time, so a misprediction costs
little either way.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import torch
from torch.utils._python_dispatch import TorchDispatchMode

__all__ = [
    "Choice",
    "choose",
    "count_ops",
    "EAGER_OP_S",
    "TRACED_OP_S",
    "TRACE_S",
    "EAGER_ELEMENT_S",
    "COMPILED_STEP_S",
    "COMPILED_ELEMENT_S",
    "FLOP_S",
    "Cost",
    "count_cost",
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
#: per element an eager step's operations write (matrix products aside): the arithmetic, at large batch
EAGER_ELEMENT_S = 6e-10
COMPILED_STEP_S = 2.5e-5  # one iteration of the compiled loop beside its arithmetic: the generated driver's overhead
COMPILED_ELEMENT_S = 1.35e-10  # per element of a compiled step: its elementwise work fused
#: per multiply-add of a matrix product (``mm``, ``bmm``, ``addmm``, ...), eager or compiled alike
FLOP_S = 1e-10
COMPILE_BASE_S, COMPILE_OP_S = (
    16.0,
    0.05,
)  # a cold compilation (export and package build): fixed, and per operation
WARM_S = 0.3  # the package on disk: loading it and checking its first call against the eager steps
#: compile only where the compiled run is predicted to take at most this share of the eager one
MARGIN = 0.75


#: the ATen operations whose arithmetic is a product of matrices: priced by their multiply-adds, not their outputs
_PRODUCTS = {"mm", "bmm", "addmm", "baddbmm", "addbmm", "mv", "addmv", "dot", "vdot"}


class _Counter(TorchDispatchMode):
    """Counts the ATen operations run under it, the elements of their outputs, and the multiply-adds of the
    matrix products among them (:data:`_PRODUCTS`)."""

    def __init__(self) -> None:
        super().__init__()
        self.count = self.elements = self.flops = 0

    @classmethod
    def _should_skip_dynamo(cls) -> bool:
        # torch wraps a dispatch mode's __torch_dispatch__ to keep Dynamo out of it, and that wrapper imports
        # Dynamo on its first call (seconds: on a cold cache, the whole of auto's extra time); this counter never
        # runs under compilation, so it goes without the wrapper
        return False

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        out = func(*args, **(kwargs or {}))
        self.count += 1
        name = func.__name__.split(".")[0]
        if name in _PRODUCTS:  # output elements × the contracted length
            if name in ("mm", "bmm", "mv", "dot", "vdot"):
                inner = args[0].shape[-1]
            else:  # addmm(self, a, b), baddbmm(self, a, b), ...: the first factor is the second argument
                inner = args[1].shape[-1]
            self.flops += sum(o.numel() for o in _tensors(out)) * int(inner)
        else:
            self.elements += sum(o.numel() for o in _tensors(out))
        return out


def _tensors(out: object) -> list[torch.Tensor]:
    if torch.is_tensor(out):
        return [out]
    if isinstance(out, (tuple, list)):
        return [o for o in out if torch.is_tensor(o)]
    return []


@dataclass(frozen=True)
class Cost:
    """What one eager step does: its tensor operations, the elements they write (all but the matrix products),
    and the multiply-adds of its matrix products."""

    ops: int
    elements: int
    flops: int

    #: the names of the three, as the package keeps them beside itself
    KEYS: ClassVar[tuple[str, ...]] = ("ops", "elements", "flops")


def count_cost(step, state) -> Cost:
    """The :class:`Cost` of ``step(state)`` (its result is discarded)."""
    with torch.no_grad(), _Counter() as counter:
        step(state)
    return Cost(counter.count, counter.elements, counter.flops)


def count_ops(step, state) -> int:
    """The number of tensor operations ``step(state)`` runs (its result is discarded)."""
    return count_cost(step, state).ops


@dataclass(frozen=True)
class Choice:
    """What ``auto`` chose, and the predictions it chose from (seconds)."""

    compile: bool
    cost: Cost
    eager_s: float
    compiled_s: float
    warm: bool
    traced: bool = False

    def describe(self) -> str:
        how = "compiled" if self.compile else ("eager, traced" if self.traced else "eager")
        cache = "warm" if self.warm else "cold"
        return (
            f"sim.compile=auto: {how} ({self.cost.ops} operations, {_short(self.cost.elements)} elements and "
            f"{_short(self.cost.flops)} multiply-adds per step; predicted {self.eager_s:.1f} s eager, "
            f"{self.compiled_s:.1f} s compiled with a {cache} cache)"
        )


def choose(cost: Cost, steps: int, warm: bool, traced: bool = False) -> Choice:
    """The choice for a run of ``steps`` steps of ``cost`` each, ``warm`` when its compiled chunk's package is
    on disk, ``traced`` when an eager run would replay its step's trace."""
    per_op = TRACED_OP_S if traced else EAGER_OP_S
    products = cost.flops * FLOP_S  # the same arithmetic, eager or compiled
    eager_step = cost.ops * per_op + cost.elements * EAGER_ELEMENT_S + products
    eager = (TRACE_S if traced else 0.0) + steps * eager_step
    compile_s = WARM_S if warm else (COMPILE_BASE_S + cost.ops * COMPILE_OP_S)
    compiled = compile_s + steps * (COMPILED_STEP_S + cost.elements * COMPILED_ELEMENT_S + products)
    return Choice(compiled <= MARGIN * eager, cost, eager, compiled, warm, traced)


def _short(n: int) -> str:
    """``n`` in a few characters: ``950``, ``12k``, ``3.4M``."""
    for scale, unit in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if n >= scale:
            return f"{n / scale:.2g}{unit}"
    return str(n)
