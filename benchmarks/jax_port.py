"""The paper scenario in JAX, for the benchmark's comparison column (``pip install -e ".[bench]"``).

The same equations as the numpy baseline (``tests/reference.py``): the single-link arm (30), the leader (31),
the matched uncertainty ``5 sin x1 cos x2``, the quadratic critic, the residual (22) with ``Γ_i`` and law (23),
RK4 — written with ``jax.numpy`` as a user porting the scenario would: ``jax.jit`` over a ``lax.fori_loop`` of
RK4 steps, float64. :func:`weight_gap` checks it against our run before anything is timed.

Every call into JAX runs on one core (:func:`one_core`), as every other column of the benchmark runs on one
thread: left alone, XLA's CPU runtime spreads a large batch over every core (B = 16384, 200 steps, on the
2-core machine of docs/performance.md: 3.6–3.9 s of wall time for 6.7–7.2 s of CPU; on one core 6.4–6.8 s),
and its thread settings in ``XLA_FLAGS`` (``--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1``)
do not change that in jax 0.10. :func:`both_cores` times the port as it runs by default, for comparison.
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["available", "one_core", "JaxDRCC", "weight_gap", "runner", "both_cores"]

ROOT = (
    Path(__file__).resolve().parents[1]
)  # the checkout, from which ``-m benchmarks.jax_port`` is found


def available() -> bool:
    """Whether JAX can be imported here."""
    import importlib.util

    return importlib.util.find_spec("jax") is not None


#: whether :func:`one_core` pins (false only in :func:`both_cores`' process)
PINNED = True


@contextlib.contextmanager
def one_core() -> Iterator[None]:
    """The calling thread pinned to the first of its CPUs for the block (Linux; elsewhere nothing changes). The
    threads JAX starts inside the block (its first call starts XLA's thread pools) inherit that CPU and keep it,
    so once the port has started inside this block, all of its work runs on one core."""
    if not PINNED or not hasattr(os, "sched_setaffinity"):
        yield
        return
    allowed = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(allowed)})
    try:
        yield
    finally:
        os.sched_setaffinity(0, allowed)


class JaxDRCC:
    """The paper scenario on the graph ``(adjacency, pinning)``, learning rate ``alpha``, jitted per step count."""

    def __init__(self, adjacency: np.ndarray, pinning: np.ndarray, alpha: float = 1.0) -> None:
        with one_core():
            self._setup(adjacency, pinning, alpha)

    def _setup(self, adjacency: np.ndarray, pinning: np.ndarray, alpha: float) -> None:
        import jax

        jax.config.update("jax_enable_x64", True)
        import jax.numpy as jnp

        self.jnp, self.jax = jnp, jax
        self.A = jnp.asarray(adjacency, dtype=jnp.float64)
        self.c = jnp.asarray(pinning, dtype=jnp.float64)
        self.lc = self.A.sum(1) + self.c
        self.mask = (self.A > 0).astype(jnp.float64)
        self.nn = self.mask.sum(1)
        self.A2 = self.A**2
        self.alpha = alpha
        self.Q, self.R, self.Rn, self.gain = 10.0, 0.01, 0.05, 0.1
        self._runs: dict[tuple[int, float], Any] = {}

    def field(self, t, x, W):
        """``(ẋ, Ẇ)`` for states ``x (B, N, 2)`` and weights ``W (B, N, 3)`` at time ``t``."""
        jnp = self.jnp
        s2, c2, sh, ch = jnp.sin(2 * t), jnp.cos(2 * t), jnp.sin(0.5 * t), jnp.cos(0.5 * t)
        x0 = jnp.stack([s2 - ch, 2 * c2 + 0.5 * sh])
        x0r = jnp.stack([2 * c2 + 0.5 * sh, -4 * s2 + 0.25 * ch])
        E = self.lc[:, None] * x - self.A @ x - self.c[:, None] * x0
        e1, e2 = E[..., 0], E[..., 1]
        dv2 = 2 * W[..., 1] * e2 + W[..., 2] * e1
        dv1 = 2 * W[..., 0] * e1 + W[..., 2] * e2
        u = -0.5 * self.lc * (self.gain * dv2) / self.R
        drift2 = -4.905 * jnp.sin(x[..., 0]) - 0.2 * x[..., 1]
        rate = jnp.stack((x[..., 1], drift2 + self.gain * u), -1)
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
        phi = jnp.stack(
            (2 * e1 * Ed[..., 0], 2 * e2 * Ed[..., 1], e1 * Ed[..., 1] + e2 * Ed[..., 0]), -1
        )
        Wd = (-self.alpha * e / (1 + (phi**2).sum(-1)) ** 2)[..., None] * phi
        d = 5 * jnp.sin(x[..., 0]) * jnp.cos(x[..., 1])
        xd = jnp.stack((x[..., 1], drift2 + self.gain * (u + d)), -1)
        return xd, Wd

    def _compiled(self, steps: int, dt: float):
        key = (steps, dt)
        if key not in self._runs:
            jax = self.jax

            def body(k, carry):
                x, W = carry
                t = k * dt
                k1 = self.field(t, x, W)
                k2 = self.field(t + dt / 2, x + dt / 2 * k1[0], W + dt / 2 * k1[1])
                k3 = self.field(t + dt / 2, x + dt / 2 * k2[0], W + dt / 2 * k2[1])
                k4 = self.field(t + dt, x + dt * k3[0], W + dt * k3[1])
                return (
                    x + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]),
                    W + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]),
                )

            self._runs[key] = jax.jit(lambda x, W: jax.lax.fori_loop(0, steps, body, (x, W)))
        return self._runs[key]

    def run(
        self, x: np.ndarray, W: np.ndarray, steps: int, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """``steps`` RK4 steps from ``t = 0`` (compiled at the first call for this step count); the final ``(x, W)``."""
        with one_core():
            out = self._compiled(steps, dt)(self.jnp.asarray(x), self.jnp.asarray(W))
            return tuple(np.asarray(self.jax.block_until_ready(v)) for v in out)


def weight_gap(experiment) -> float:
    """Largest difference between the weights a paper experiment of ours learns and the JAX port's."""
    topology, s = experiment.field.topology, experiment.settings
    learned = experiment.run().final_params.cpu().numpy()
    model = JaxDRCC(topology.adjacency_np, topology.pinning_np)
    _, W = model.run(
        experiment.x_init.cpu().numpy(), experiment.params_init.cpu().numpy(), s.num_steps, s.dt
    )
    return float(np.abs(W - learned).max())


def _case(experiment) -> dict[str, np.ndarray]:
    """What the port needs of a paper experiment: its graph, initial states and weights, and ``sim.dt``."""
    topology = experiment.field.topology
    return {
        "adjacency": topology.adjacency_np,
        "pinning": topology.pinning_np,
        "x": experiment.x_init.cpu().numpy(),
        "W": experiment.params_init.cpu().numpy(),
        "dt": np.float64(experiment.settings.dt),
    }


def _run_of(case, steps: int) -> Callable[[], object]:
    """The port's run of ``steps`` steps of ``case`` (:func:`_case`, or its arrays loaded back), as a call to time."""
    model = JaxDRCC(case["adjacency"], case["pinning"])
    x, W, dt = case["x"], case["W"], float(case["dt"])
    return lambda: model.run(x, W, steps, dt)


def runner(experiment, steps: int) -> Callable[[], object]:
    """The JAX port's run of ``steps`` steps from the experiment's initial conditions, as a call to time (its
    first call traces and compiles)."""
    return _run_of(_case(experiment), steps)


def both_cores(experiment, steps: int, repeats: int = 3) -> tuple[float, float]:
    """The JAX port's run of ``steps`` steps as JAX runs it by default, on every core of the machine, in a fresh
    process (this one's JAX, once started, stays on one core): the median of ``repeats`` runs after the first
    and the first's extra time, as :func:`~benchmarks.time_to_result.loop_times` gives them."""
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "case.npz")
        np.savez(path, **_case(experiment))
        cmd = [sys.executable, "-m", "benchmarks.jax_port", path, str(steps), str(repeats)]
        proc = subprocess.run(
            cmd, capture_output=True, text=True, check=False, cwd=ROOT
        )  # benchmarks/ is found from the checkout
    if proc.returncode != 0:
        raise RuntimeError(f"the JAX port on both cores failed:\n{proc.stderr[-2000:]}")
    median, first = json.loads(proc.stdout.strip().splitlines()[-1])
    return median, first


def _main(path: str, steps: str, repeats: str) -> None:
    """:func:`both_cores`' process: times the case saved at ``path`` and prints ``[median, first extra]``."""
    global PINNED
    from benchmarks.timing import median_and_first

    PINNED = False
    print(json.dumps(median_and_first(_run_of(np.load(path), int(steps)), int(repeats))))


if __name__ == "__main__":
    _main(*sys.argv[1:4])
