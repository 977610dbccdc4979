"""Fixed-step integrators over a state of tensors (DESIGN §3, §4).

A vector field is ``f(t, y) -> (dy, aux)`` with ``y`` and ``dy`` tuples of the same structure — each item a
tensor or a tuple of tensors (a vector's components) — advanced tensor by tensor with the same lines
(as diffrax's schemes step any PyTree);
``aux`` is whatever ``f`` computed on the way (controls, errors, residuals). ``step`` returns the new
state and the ``aux`` of the first evaluation, i.e. at the start of the step, so that a recorder needs
no extra evaluation.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch

from drcc_torch.sim.tree import flatten, unflatten

__all__ = ["Integrator", "Euler", "RK4"]

State = tuple[torch.Tensor, ...]
VectorField = Callable[[torch.Tensor, State], tuple[State, Any]]


def _axpy(y: State, a: float, k: State) -> State:
    """``y + a k`` tensor by tensor, as one foreach call (one dispatch for the whole state when eager)."""
    leaves, spec = flatten(y)
    return unflatten(torch._foreach_add(leaves, flatten(k)[0], alpha=a), spec)


class Integrator:
    """Base class of fixed-step schemes; subclasses implement :meth:`step`."""

    order: int
    name: str
    stages: int  # vector-field evaluations per step

    def step(self, f: VectorField, t: torch.Tensor, y: State, dt: float) -> tuple[State, Any]:
        raise NotImplementedError


class Euler(Integrator):
    """Forward Euler, first order: ``y ← y + dt f(t, y)``."""

    order = 1
    name = "euler"
    stages = 1

    def step(self, f: VectorField, t: torch.Tensor, y: State, dt: float) -> tuple[State, Any]:
        k1, aux = f(t, y)
        return _axpy(y, dt, k1), aux


class RK4(Integrator):
    """The classical fourth-order Runge–Kutta scheme."""

    order = 4
    name = "rk4"
    stages = 4

    def step(self, f: VectorField, t: torch.Tensor, y: State, dt: float) -> tuple[State, Any]:
        h = 0.5 * dt
        k1, aux = f(t, y)
        k2, _ = f(t + h, _axpy(y, h, k1))
        k3, _ = f(t + h, _axpy(y, h, k2))
        k4, _ = f(t + dt, _axpy(y, dt, k3))
        slope = _axpy(_axpy(_axpy(k1, 2.0, k2), 2.0, k3), 1.0, k4)  # k1 + 2 k2 + 2 k3 + k4
        return _axpy(y, dt / 6.0, slope), aux
