"""``sim.compile=auto``: compile a run's chunks where the compiled run, its compilation included, is predicted
to finish well before the eager one.

The prediction counts the tensor operations of one eager step of the run (a dispatch mode over one probe
step from the start state: deterministic for a config, unlike a timing) and prices them with constants
measured on a 2-core x86 CPU with torch 2.13, float64 (the paper run: 526 operations per step):

- eager step: ``ops · (EAGER_OP_S + B · EAGER_ELEMENT_OP_S)`` (per-operation overhead, then the arithmetic);
- compiled step: ``COMPILED_STEP_S + ops · B · COMPILED_ELEMENT_OP_S`` (one loop iteration of generated code);
- compilation: ``COMPILE_BASE_S + ops · COMPILE_OP_S`` cold, ``WARM_BASE_S + ops · WARM_OP_S`` when torch's
  on-disk caches hold the chunk (Dynamo still traces it; :func:`~drcc_torch.sim.stepper.cacheable_loops`).

Measured: the paper run (B = 2 with its ablation, 6000 steps) takes 14–19 s eager, 36–38 s compiled from a cold
cache and 6–7 s from a warm one; the model predicts 14 s, 36 s and 6.5 s, so ``auto`` runs it eagerly until a
compiled run of the same config has filled the cache, and compiled from then on. A chunk compiles only
where it saves at least :data:`MARGIN` of the eager time, so a misprediction costs little either way.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch.utils._python_dispatch import TorchDispatchMode

__all__ = ["Choice", "choose", "count_ops", "EAGER_OP_S", "EAGER_ELEMENT_OP_S", "COMPILED_STEP_S",
           "COMPILED_ELEMENT_OP_S", "COMPILE_BASE_S", "COMPILE_OP_S", "WARM_BASE_S", "WARM_OP_S", "MARGIN"]

EAGER_OP_S = 4.5e-6  # per operation at small batch, Python included (measured 4.5 µs for the paper step)
EAGER_ELEMENT_OP_S = 3e-9  # per operation and batch element (B = 1024: 6.4 µs per operation; B = 16384: 62)
COMPILED_STEP_S = 4e-5  # one step of the compiled loop at B = 1 (37–75 µs measured)
COMPILED_ELEMENT_OP_S = 5e-10  # B = 16384: 4.7 ms per compiled step
COMPILE_BASE_S, COMPILE_OP_S = 10.0, 0.05  # cold: 36–38 s for the paper step
WARM_BASE_S, WARM_OP_S = 2.0, 0.008  # the chunk in torch's caches: 5–7 s for the paper step
#: compile only where the compiled run is predicted to take at most this share of the eager one
MARGIN = 0.75


class _Counter(TorchDispatchMode):
    """Counts the ATen operations run under it."""

    def __init__(self) -> None:
        super().__init__()
        self.count = 0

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

    def describe(self) -> str:
        how = "compiled" if self.compile else "eager"
        cache = "warm" if self.warm else "cold"
        return (f"sim.compile=auto: {how} ({self.ops} operations per step; predicted {self.eager_s:.1f} s eager, "
                f"{self.compiled_s:.1f} s compiled with a {cache} cache)")


def choose(ops: int, steps: int, batch: int, warm: bool) -> Choice:
    """The choice for a run of ``steps`` steps of ``ops`` operations each over ``batch`` elements, ``warm``
    when torch's caches hold its compiled chunk."""
    eager = steps * ops * (EAGER_OP_S + batch * EAGER_ELEMENT_OP_S)
    compile_s = (WARM_BASE_S + ops * WARM_OP_S) if warm else (COMPILE_BASE_S + ops * COMPILE_OP_S)
    compiled = compile_s + steps * (COMPILED_STEP_S + ops * batch * COMPILED_ELEMENT_OP_S)
    return Choice(compiled <= MARGIN * eager, ops, eager, compiled, warm)
