"""What every timed figure of the benchmarks shares: how a run is set up (:class:`Bench`) and timed."""

from __future__ import annotations

import dataclasses
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

import torch

import drcc_torch
from drcc_torch.models.topology import Topology
from drcc_torch.sim.experiment import Experiment

__all__ = ["Bench", "wall", "with_steps", "time_ours", "median_and_first"]


@dataclass(frozen=True)
class Bench:
    """How the benchmark runs: where our runs go, short or full, with or without ``sim.compile``."""

    device: str = "cpu"
    quick: bool = False
    compile: bool = False
    threads: int = 1

    @property
    def repeats(self) -> int:
        return 1 if self.quick else 3

    @property
    def variants(self) -> tuple[bool, ...]:
        """``sim.compile`` values timed: eager, and compiled with ``--compile``."""
        return (False, True) if self.compile else (False,)

    def steps(self, full: int, least: int = 1) -> int:
        """``full`` steps, or a tenth of them (at least ``least``) with ``--quick``."""
        return max(least, full // 10) if self.quick else full

    def compose(self, *overrides: str) -> Experiment:
        """``drcc_torch.compose`` with what every timed run shares: no logger or progress, eager unless the
        overrides say ``sim.compile=true``, every eager step from Python (``sim.trace=false``; the time-to-result
        section times the traced replay as well), this process's
        thread count (``compose`` would reset it to the config's), the benchmark's device."""
        return drcc_torch.compose(
            [
                "logger=none",
                "progress=false",
                "ablation.frozen=false",
                "sim.compile=false",
                "sim.trace=false",
                f"torch_threads={torch.get_num_threads()}",
                f"device={self.device}",
                *overrides,
            ]
        )

    def paper(self, batch: int, compiled: bool = False, dt: float = 0.005) -> Experiment:
        """The paper scenario from ``batch`` random initial states in [-1, 1]²."""
        return self.compose(
            f"batch.size={batch}",
            "init.state=[-1,1]",
            f"sim.dt={dt}",
            f"sim.compile={'true' if compiled else 'false'}",
        )

    def on_graph(self, topology: Topology, sparse: bool) -> Experiment:
        """The paper scenario (B = 1) on another graph, from random states and initial weights 10."""
        N = topology.num_agents
        gen = torch.Generator().manual_seed(0)
        x_init = torch.rand(1, N, 2, generator=gen, dtype=torch.float64) * 2 - 1
        params_init = torch.full(
            (1, N, 3), 10.0, dtype=torch.float64
        )  # keeps large in-degrees stable at dt = 0.005
        return self.paper(1).replace(
            topology=topology, sparse=sparse, x_init=x_init, params_init=params_init
        )

    def timed(self, fn: Callable[[], object]) -> float:
        """Wall time of ``fn()``, the device's queue drained."""
        sync = torch.cuda.synchronize if self.device.startswith("cuda") else None
        return wall(fn, sync)


def wall(fn: Callable[[], object], then: Callable[[], object] | None = None) -> float:
    """Wall time of ``fn()`` (and ``then()``)."""
    t0 = time.perf_counter()
    fn()
    if then is not None:
        then()
    return time.perf_counter() - t0


def with_steps(experiment: Experiment, steps: int, settle_time: float = 0.0) -> Experiment:
    """The experiment run for ``steps`` steps, recorded every 10 as at defaults."""
    s = experiment.settings
    settings = dataclasses.replace(s, t_final=steps * s.dt, log_every=10, settle_time=settle_time)
    return experiment.replace(settings=settings)


def time_ours(
    bench: Bench, experiment: Experiment, steps: int, repeats: int
) -> tuple[float, float]:
    """Median wall time of a run of ``steps`` steps, and the first run's extra time (compilation)."""
    exp = with_steps(experiment, steps)
    first = bench.timed(exp.run)
    median = statistics.median(bench.timed(exp.run) for _ in range(repeats))
    return median, max(first - median, 0.0)


def median_and_first(run: Callable[[], object], repeats: int) -> tuple[float, float]:
    """Median wall time of ``run()`` after a first call, and the first call's extra time."""
    t0 = time.perf_counter()
    run()
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        times.append(time.perf_counter() - t0)
    median = statistics.median(times)
    return median, max(first - median, 0.0)
