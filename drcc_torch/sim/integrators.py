"""Fixed-step integrators over a tuple of tensors (DESIGN §3, §4).

A vector field is ``f(t, y) -> (dy, aux)`` with ``y`` and ``dy`` tuples of tensors of the same shapes;
``aux`` is whatever ``f`` computed on the way (controls, errors, residuals). ``step`` returns the new
state and the ``aux`` of the first evaluation, i.e. at the start of the step, so that a recorder needs
no extra evaluation.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch

from drcc_torch.errors import ConfigError

__all__ = ["Integrator", "Euler", "RK4", "INTEGRATORS", "make_integrator"]

State = tuple[torch.Tensor, ...]
VectorField = Callable[[torch.Tensor, State], tuple[State, Any]]


def _axpy(y: State, a: float, k: State) -> State:
    return tuple(yi + a * ki for yi, ki in zip(y, k))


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
        c = dt / 6.0
        out = tuple(yi + c * (a + 2.0 * b + 2.0 * cc + d) for yi, a, b, cc, d in zip(y, k1, k2, k3, k4))
        return out, aux


INTEGRATORS: dict[str, type[Integrator]] = {"euler": Euler, "rk4": RK4}


def make_integrator(name: str) -> Integrator:
    """The integrator registered under ``name`` (``rk4`` or ``euler``)."""
    if not isinstance(name, str) or name not in INTEGRATORS:
        raise ConfigError("integrator.name", f"unknown integrator {name!r}; choose one of {sorted(INTEGRATORS)}")
    return INTEGRATORS[name]()
