"""Control-affine follower models ``ẋ = F(x) + G(x)(u + Π(x))`` (1) (DESIGN §4).

A system is an ``nn.Module`` with ``state_dim`` (``n``), ``input_dim`` (``m``), ``input_bound`` (``Ḡ`` of
Assumption 2, a scalar or one value per agent) and the maps ``F`` and ``G`` in one of two conventions
(:mod:`drcc_torch.models.layout`); the base class derives the other:

- public: ``drift(x) -> (..., n)`` and ``input_matrix(x) -> (..., n, m)`` for ``x (..., n)`` — parameters
  given per agent have shape ``(N,)`` and then ``x`` carries the agent axis just before the state axis;
- state-first (what the simulation calls; faster): ``drift_sf(x)`` returns the ``n`` components of ``F`` and
  ``input_matrix_sf(x)`` the ``n`` rows of ``m`` entries of ``G``, for ``x`` given as its ``n`` components
  ``(N, B)`` (``x1, x2 = x``); an entry may be a number (folded into compiled code) or broadcast (a per-agent
  parameter as :func:`~drcc_torch.models.layout.per_agent` ``(N, 1)``).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from drcc_torch.errors import ConfigError
from drcc_torch.checks import array
from drcc_torch.models.layout import Adapted, Vec, lin, per_agent

__all__ = ["System", "SingleLinkArm", "VL2010", "LinearSystem"]

Scalar = float | Sequence[float]


class System(nn.Module):
    """Base class of control-affine follower models: override ``drift``/``input_matrix`` (public) or
    ``drift_sf``/``input_matrix_sf`` (state-first)."""

    state_dim: int
    input_dim: int
    #: the units of the state's and the input's components for the figures' axes (``None``: none shown)
    state_units: tuple[str, ...] | None = None
    input_units: tuple[str, ...] | None = None

    @property
    def input_bound(self) -> torch.Tensor:
        """``Ḡ ≥ ‖G(x)‖`` for all ``x`` (Assumption 2): a scalar or ``(N,)`` tensor."""
        raise NotImplementedError

    drift = Adapted("drift_sf", 1, public=True, doc="``F(x)``: ``(..., n) -> (..., n)``.")
    input_matrix = Adapted(
        "input_matrix_sf", 2, public=True, doc="``G(x)``: ``(..., n) -> (..., n, m)``."
    )
    drift_sf = Adapted(
        "drift", 1, public=False, doc="``F(x)`` state-first: ``n`` components -> ``n`` components."
    )
    input_matrix_sf = Adapted(
        "input_matrix", 2, public=False, doc="``G(x)`` state-first: ``n`` rows of ``m`` entries."
    )


def _param(value: Scalar, key: str) -> torch.Tensor:
    arr = array(key, value, "a number or a list of numbers (one per agent)")
    if arr.ndim > 1:
        raise ConfigError(
            key, f"expected a finite number or a flat list (one per agent), got {value!r}"
        )
    return torch.as_tensor(arr)


class SingleLinkArm(System):
    """The paper's single-link robot arm in its state-space form (Sec. IV, DESIGN §7.6).

    ``ẋ1 = x2``, ``ẋ2 = −gravity sin x1 − damping x2 + gain (u + d)``. The paper's numbers are
    ``gravity = 4.905``, ``damping = 0.2``, ``gain = 0.1``. Each may be a list with one value per agent.
    :meth:`from_physical` builds it from (30) with the constants of Table I instead.
    """

    state_dim = 2
    input_dim = 1
    state_units = ("rad", "rad/s")  # the joint angle q and its rate
    input_units = ("N·m",)  # the motor torque of (30)
    #: constants that may hold one value per batch element (:mod:`drcc_torch.models.per_element`)
    per_element = ("gravity", "damping", "gain")

    def __init__(self, gravity: Scalar = 4.905, damping: Scalar = 0.2, gain: Scalar = 0.1) -> None:
        super().__init__()
        self.register_buffer("gravity", _param(gravity, "gravity"))
        self.register_buffer("damping", _param(damping, "damping"))
        self.register_buffer("gain", _param(gain, "gain"))

    @classmethod
    def from_physical(
        cls, G: float = 10.0, M: float = 10.0, h: float = 0.5, g: float = 9.8, D: float = 2.0
    ) -> "SingleLinkArm":
        """(30) as printed, divided by the inertia: ``q̈ = (Mgh/G) sin q − (D/G) q̇ + (u + d)/G``.

        With Table I this is ``gravity = −4.9`` (the printed ``+4.9 sin q``, DESIGN §7.6), not the
        state-space form's ``4.905`` that the paper simulates and that is the default.
        """
        return cls(gravity=-M * g * h / G, damping=D / G, gain=1.0 / G)

    @property
    def input_bound(self) -> torch.Tensor:
        return self.gain.abs()

    def drift_sf(self, x: Vec) -> Vec:
        x1, x2 = x
        return x2, -per_agent(self.gravity) * torch.sin(x1) - per_agent(self.damping) * x2

    def input_matrix_sf(self, x: Vec) -> tuple[Vec, ...]:
        return (0.0,), (per_agent(self.gain),)


class VL2010(System):
    """Vamvoudakis & Lewis (2010) benchmark with known ``V* = 0.5 x1² + x2²`` (DESIGN §8).

    ``ẋ1 = −x1 + x2``, ``ẋ2 = −0.5 x1 − 0.5 x2 (1 − (cos 2x1 + 2)²) + (cos 2x1 + 2) u``; ``Ḡ = 3``.
    """

    state_dim = 2
    input_dim = 1

    @property
    def input_bound(self) -> torch.Tensor:
        return torch.tensor(3.0, dtype=torch.float64)

    def drift_sf(self, x: Vec) -> Vec:
        x1, x2 = x
        c = torch.cos(2 * x1) + 2
        return -x1 + x2, -0.5 * x1 - 0.5 * x2 * (1 - c**2)

    def input_matrix_sf(self, x: Vec) -> tuple[Vec, ...]:
        return (0.0,), (torch.cos(2 * x[0]) + 2,)

    @staticmethod
    def optimal_weights() -> list[float]:
        """``V*`` in the quadratic basis ``[E1², E2², E1E2]``."""
        return [0.5, 1.0, 0.0]


class LinearSystem(System):
    """``ẋ = A x + B u``; ``Ḡ = ‖B‖₂``.

    Args:
        A: ``(n, n)``; B: ``(n, m)`` (a flat list is read as one input column).
    """

    def __init__(
        self, A: Sequence[Sequence[float]], B: Sequence[Sequence[float]] | Sequence[float]
    ) -> None:
        super().__init__()
        a = _matrix(A, "A")
        b = _matrix(B, "B")
        if b.ndim == 1:
            b = b[:, None]
        if a.ndim != 2 or a.shape[0] != a.shape[1]:
            raise ConfigError("A", f"must be a square (n, n) matrix, got shape {tuple(a.shape)}")
        if b.ndim != 2 or b.shape[0] != a.shape[0]:
            raise ConfigError(
                "B", f"must be ({a.shape[0]}, m) to match A, got shape {tuple(b.shape)}"
            )
        self.state_dim = int(a.shape[0])
        self.input_dim = int(b.shape[1])
        # numbers: the matrices are constants of the model (folded into compiled code, on every device)
        self.A_rows: list[list[float]] = a.tolist()
        self.B_rows: list[list[float]] = b.tolist()

    @property
    def A(self) -> torch.Tensor:
        return torch.tensor(self.A_rows, dtype=torch.float64)

    @property
    def B(self) -> torch.Tensor:
        return torch.tensor(self.B_rows, dtype=torch.float64)

    @property
    def input_bound(self) -> torch.Tensor:
        return torch.linalg.matrix_norm(self.B, ord=2)

    def drift_sf(self, x: Vec) -> Vec:
        return lin(self.A_rows, x)

    def input_matrix_sf(self, x: Vec) -> tuple[Vec, ...]:
        return self.B_rows


def _matrix(value: object, key: str) -> torch.Tensor:
    return torch.as_tensor(array(key, value, "a nested list of numbers"))
