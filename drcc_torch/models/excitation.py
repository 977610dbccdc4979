"""Probing noise added to the plant input for persistence of excitation (DESIGN §4, §8)."""

from __future__ import annotations

import math

import torch
from torch import nn

from drcc_torch.errors import ConfigError

__all__ = ["Excitation", "NoExcitation", "SumOfSinusoids"]


class Excitation(nn.Module):
    """``probe(t) -> scalar`` added to every input of every follower while ``t < t_end``.

    ``value(t)`` gives the same as a Python number (the integrator's hot path uses it).
    """

    def forward(self, t: torch.Tensor | float) -> torch.Tensor:
        return torch.tensor(self.value(float(t)), dtype=torch.float64)

    def value(self, t: float | torch.Tensor) -> float | torch.Tensor:
        raise NotImplementedError


class NoExcitation(Excitation):
    """No probing."""

    active = False

    def forward(self, t: torch.Tensor | float) -> torch.Tensor:
        return torch.zeros((), dtype=torch.float64)

    def value(self, t: float | torch.Tensor) -> float:
        return 0.0


class SumOfSinusoids(Excitation):
    """``amplitude · n(t)`` for ``t < t_end`` with the Vamvoudakis–Lewis signal (DESIGN §8); ``amplitude``
    finite, ``t_end`` a number or ``inf`` (the whole run).

    ``n(t) = sin²t cos t + sin²2t cos 0.1t + sin²(−1.2t) cos 0.5t + sin⁵t``.
    """

    active = True
    #: constants that may hold one value per batch element (:mod:`drcc_torch.models.per_element`)
    per_element = ("amplitude",)

    def __init__(self, amplitude: float = 1.0, t_end: float = math.inf) -> None:
        super().__init__()
        for name, value in (("amplitude", amplitude), ("t_end", t_end)):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(name, f"must be a number, got {value!r}")
        if not math.isfinite(amplitude):
            raise ConfigError("amplitude", f"must be a finite number, got {amplitude!r}")
        if math.isnan(t_end):
            raise ConfigError(
                "t_end", f"must be a number (inf: probe for the whole run), got {t_end!r}"
            )
        self.amplitude = float(amplitude)
        self.t_end = float(t_end)

    def forward(self, t: torch.Tensor | float) -> torch.Tensor:
        return torch.as_tensor(self.value(float(t)), dtype=torch.float64)

    def value(self, t: float | torch.Tensor) -> float | torch.Tensor:
        """The probe at time ``t``: a number for a number, a 0-d tensor for a tensor (compiled graphs); ``(B,)``
        with per-element amplitudes."""
        sin, cos = (torch.sin, torch.cos) if torch.is_tensor(t) else (math.sin, math.cos)
        s = (
            sin(t) ** 2 * cos(t)
            + sin(2 * t) ** 2 * cos(0.1 * t)
            + sin(-1.2 * t) ** 2 * cos(0.5 * t)
            + sin(t) ** 5
        )
        if torch.is_tensor(t):
            return torch.where(t < self.t_end, self.amplitude * s, torch.zeros_like(s))
        return self.amplitude * s if t < self.t_end else 0.0
