"""``sim.trace``: an eager run's step recorded once by TorchScript's tracer and replayed by its interpreter.

At small batches an eager step costs Python's time more than the arithmetic's: the paper step's 414 tensor
operations on ``(3, 1)`` tensors take 1.8 ms from Python and 0.64 ms replayed from a trace (``B = 1``, one thread,
2-core x86, torch 2.13; docs/design.md §9). A trace is the step's operations with the Python between them
left out: the branches it took on Python values (a number's zero folded, a component's form) are fixed, which
is what the step's code is for a run's config and shapes, and its constants (the field's tensors, ``sim.dt``) are
baked in. So a trace is made per run, from the run's first state, in about 0.05-0.1 s, and used only where
it is exact:

- a ``TracerWarning`` while tracing refuses it: a component that turns a tensor into a Python bool, number or
  sequence would have its branch frozen at the first state's value (the library reads shapes through
  :func:`~drcc_torch.models.layout.shape`, which the tracer leaves alone);
- its first steps are compared with the eager steps (:func:`~drcc_torch.sim.packaged.disagreement`, to 1e-9),
  and one that disagrees is refused.

A refused trace leaves the run eager, with an info message saying why. Only fields whose derivatives are all
analytic are traced (the autograd regressor's backward pass is not the tracer's to record). ``torch.jit.trace``
is deprecated in torch 2.13 in favour of ``torch.compile`` and ``torch.export``, which compile (seconds to
minutes, :mod:`~drcc_torch.sim.packaged`) rather than replay; the project pins torch 2.13, and its
deprecation warning is not repeated to users.
"""

from __future__ import annotations

import logging
import time
import warnings
from collections.abc import Callable

import torch
from torch.utils._pytree import tree_flatten, tree_unflatten

from drcc_torch.sim.field import Signals
from drcc_torch.sim.packaged import disagreement
from drcc_torch.sim.state import RunState

__all__ = ["Replay", "replay_of", "TRIAL_STEPS"]

log = logging.getLogger("drcc_torch.sim")

#: steps of a new trace compared with the eager steps from the same state
TRIAL_STEPS = 2


class Replay:
    """``run(s, n)``: ``n`` steps from ``s`` (its ``step`` a number) by the traced step ``fn`` on the flat state."""

    def __init__(self, fn: Callable[..., tuple[torch.Tensor, ...]], spec) -> None:
        self.fn, self.spec = fn, spec

    def run(self, s: RunState, n: int) -> RunState:
        flat, _ = _flat(s)
        for _ in range(n):
            flat = self.fn(*flat)
        return tree_unflatten(list(flat), self.spec)._replace(step=s.step + n)


def _flat(s: RunState) -> tuple[tuple[torch.Tensor, ...], object]:
    """The traced step's inputs, the state's tensors (its step as a 0-d int64 tensor first), and their pytree spec."""
    leaves, spec = tree_flatten(s._replace(step=torch.tensor(s.step, dtype=torch.int64, device=s.active.device)))
    return tuple(leaves), spec


def replay_of(step: Callable[[RunState], tuple[RunState, Signals]], s: RunState) -> Replay | None:
    """The replay of ``step`` traced from the state-first ``s`` (its ``step`` a number), or ``None`` where the
    trace is refused (module docstring); the reason is logged."""
    leaves, spec = _flat(s)

    def flat_step(*flat: torch.Tensor) -> tuple[torch.Tensor, ...]:
        return tuple(tree_flatten(step(tree_unflatten(list(flat), spec))[0])[0])

    began = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", torch.jit.TracerWarning)
        warnings.filterwarnings("ignore", message=r".*torch\.jit\.trace. is deprecated", category=DeprecationWarning)
        try:
            fn = torch.jit.trace(flat_step, leaves, check_trace=False)
        except Exception as exc:  # an operation the tracer does not take
            log.info("sim.trace: the step cannot be traced (%s: %s); this run steps from Python", type(exc).__name__,
                     str(exc).splitlines()[0] if str(exc) else "")
            return None
    frozen = [w for w in caught if issubclass(w.category, torch.jit.TracerWarning)]
    for w in caught:  # the step's own warnings, said as they would be eagerly
        if not issubclass(w.category, torch.jit.TracerWarning):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if frozen:
        w = frozen[0]
        log.info("sim.trace: the tracer warned at %s:%d (%s); this run steps from Python",
                 w.filename, w.lineno, str(w.message).split(".")[0])
        return None
    replay = Replay(fn, spec)
    want = s
    for _ in range(TRIAL_STEPS):
        want, _ = step(want)
    try:
        got = replay.run(s, TRIAL_STEPS)
    except Exception as exc:  # e.g. the interpreter's passes on tensors without data (the meta device)
        log.info("sim.trace: the traced step does not run (%s: %s); this run steps from Python", type(exc).__name__,
                 str(exc).splitlines()[0] if str(exc) else "")
        return None
    differs = disagreement(tree_flatten(got._replace(step=0))[0], tree_flatten(want._replace(step=0))[0])
    if differs is not None:
        log.info("sim.trace: the traced step disagrees with the eager one (%s); this run steps from Python", differs)
        return None
    log.debug("sim.trace: step traced and checked in %.3f s", time.perf_counter() - began)
    return replay
