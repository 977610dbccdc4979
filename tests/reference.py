"""The paper scenario coded directly in numpy: a reference model for drcc_torch's paper run.

The single-link arm (30) in state-space form, the leader (31), the matched uncertainty
``d = 5 sin x1 cos x2``, the quadratic critic ``σ = [E1², E2², E1E2]``, the residual (22) with ``Γ_i``,
the normalised-gradient law (23) and RK4, all written out by hand on ``(B, N, ·)`` arrays, sharing no
code with the package. ``tests/test_reference.py`` holds the package's run equal to it, and the
benchmark (``benchmarks/benchmark.py``) times it as its baseline.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from drcc_torch import Experiment

__all__ = ["NumpyDRCC", "TOLERANCE", "weight_gap"]

TOLERANCE = (
    1e-10  # largest difference in learned weights after 100 RK4 steps that counts as agreement
)


class NumpyDRCC:
    """The paper scenario on the graph ``(adjacency, pinning)`` with learning rate ``alpha``."""

    def __init__(self, adjacency: np.ndarray, pinning: np.ndarray, alpha: float = 1.0) -> None:
        self.A = adjacency
        self.c = pinning
        self.lc = adjacency.sum(1) + pinning
        self.mask = (adjacency > 0).astype(float)
        self.nn = self.mask.sum(1)
        self.A2 = adjacency**2
        self.alpha = alpha
        self.Q, self.R, self.Rn, self.gain = 10.0, 0.01, 0.05, 0.1

    def field(self, t: float, x: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(ẋ, Ẇ)`` for states ``x (B, N, 2)`` and critic weights ``W (B, N, 3)`` at time ``t``."""
        s2, c2, sh, ch = np.sin(2 * t), np.cos(2 * t), np.sin(0.5 * t), np.cos(0.5 * t)
        x0 = np.array([s2 - ch, 2 * c2 + 0.5 * sh])
        x0r = np.array([2 * c2 + 0.5 * sh, -4 * s2 + 0.25 * ch])
        E = self.lc[:, None] * x - self.A @ x - self.c[:, None] * x0
        e1, e2 = E[..., 0], E[..., 1]
        dv2 = 2 * W[..., 1] * e2 + W[..., 2] * e1
        dv1 = 2 * W[..., 0] * e1 + W[..., 2] * e2
        u = -0.5 * self.lc * (self.gain * dv2) / self.R
        F = np.stack((x[..., 1], -4.905 * np.sin(x[..., 0]) - 0.2 * x[..., 1]), -1)
        rate = F.copy()
        rate[..., 1] += self.gain * u
        Ed = self.lc[:, None] * rate - self.A @ rate - self.c[:, None] * x0r
        pb2 = (x**2).sum(-1)
        gam = 0.5 * self.gain**2 * self.lc**2 * pb2 + 0.5 * self.nn * (
            (self.gain**2 * pb2) @ self.A2.T
        )
        e = (
            self.Q * (E**2).sum(-1)
            + self.R * u**2
            + (self.Rn * u**2) @ self.mask.T
            + dv1 * Ed[..., 0]
            + dv2 * Ed[..., 1]
            + gam
        )
        phi = np.stack(
            (2 * e1 * Ed[..., 0], 2 * e2 * Ed[..., 1], e1 * Ed[..., 1] + e2 * Ed[..., 0]), -1
        )
        Wd = (-self.alpha * e / (1 + (phi**2).sum(-1)) ** 2)[..., None] * phi
        d = 5 * np.sin(x[..., 0]) * np.cos(x[..., 1])
        xd = F.copy()
        xd[..., 1] += self.gain * (u + d)
        return xd, Wd

    def run(
        self, x: np.ndarray, W: np.ndarray, steps: int, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """``steps`` RK4 steps of size ``dt`` from ``t = 0``; the final ``(x, W)``."""
        for k in range(steps):
            t = k * dt
            k1 = self.field(t, x, W)
            k2 = self.field(t + dt / 2, x + dt / 2 * k1[0], W + dt / 2 * k1[1])
            k3 = self.field(t + dt / 2, x + dt / 2 * k2[0], W + dt / 2 * k2[1])
            k4 = self.field(t + dt, x + dt * k3[0], W + dt * k3[1])
            x = x + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            W = W + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        return x, W


def weight_gap(experiment: Experiment) -> float:
    """Largest difference between the weights a ``drcc_torch`` paper experiment learns and those the numpy
    model learns from the same initial conditions, over the experiment's own steps."""
    topology = experiment.field.topology
    s = experiment.settings
    learned = experiment.run().final_params.cpu().numpy()
    model = NumpyDRCC(topology.adjacency_np, topology.pinning_np)
    _, W = model.run(
        experiment.x_init.cpu().numpy(), experiment.params_init.cpu().numpy(), s.num_steps, s.dt
    )
    return float(np.abs(W - learned).max())
