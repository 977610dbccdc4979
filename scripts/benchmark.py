"""Throughput of the DRCC hot path against a plain vectorised numpy implementation run in the same process.

    python scripts/benchmark.py [--quick] [--compile] [--threads 1] [--device cpu] [--out docs/performance.md]

Reports agent-steps per second (batch × followers × integrator steps / wall time) for the paper
scenario at several batch sizes and for large sparse graphs, each beside the numpy baseline's rate and
as a ratio to it, plus the cost of TensorBoard logging at defaults. The numpy baseline (below) codes the
same equations (3), (21), (22), (23), Γ and RK4 directly; the script first checks that both give the
same weights. Timings are medians of repeated runs; the table in docs/performance.md is written by
this script.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

import drcc_torch
from drcc_torch.models.topology import Topology
from drcc_torch.workflow.loggers import TensorBoardLogger
from drcc_torch.sim.field import auto_sparse
from drcc_torch.sim.rollout import SimSettings

ROOT = Path(__file__).resolve().parent.parent
DEVICE = "cpu"  # --device; the numpy baseline always runs on the CPU


def _sync() -> None:
    if DEVICE.startswith("cuda"):
        torch.cuda.synchronize()


# ---------------------------------------------------------------------------------------------- baseline
class NumpyDRCC:
    """The paper scenario (arm, leader (31), d = 5 sin x1 cos x2, quadratic critic, Γ, law (23)) in numpy."""

    def __init__(self, adjacency: np.ndarray, pinning: np.ndarray, alpha: float = 1.0) -> None:
        self.A = adjacency
        self.c = pinning
        self.lc = adjacency.sum(1) + pinning
        self.mask = (adjacency > 0).astype(float)
        self.nn = self.mask.sum(1)
        self.A2 = adjacency**2
        self.alpha = alpha
        self.Q, self.R, self.Rn, self.gain = 10.0, 0.01, 0.05, 0.1

    def field(self, t: float, x: np.ndarray, W: np.ndarray):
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
        gam = 0.5 * self.gain**2 * self.lc**2 * pb2 + 0.5 * self.nn * ((self.gain**2 * pb2) @ self.A2.T)
        e = self.Q * (E**2).sum(-1) + self.R * u**2 + (self.Rn * u**2) @ self.mask.T + dv1 * Ed[..., 0] + dv2 * Ed[..., 1] + gam
        phi = np.stack((2 * e1 * Ed[..., 0], 2 * e2 * Ed[..., 1], e1 * Ed[..., 1] + e2 * Ed[..., 0]), -1)
        Wd = (-self.alpha * e / (1 + (phi**2).sum(-1)) ** 2)[..., None] * phi
        d = 5 * np.sin(x[..., 0]) * np.cos(x[..., 1])
        xd = F.copy()
        xd[..., 1] += self.gain * (u + d)
        return xd, Wd

    def run(self, x: np.ndarray, W: np.ndarray, steps: int, dt: float):
        for k in range(steps):
            t = k * dt
            k1 = self.field(t, x, W)
            k2 = self.field(t + dt / 2, x + dt / 2 * k1[0], W + dt / 2 * k1[1])
            k3 = self.field(t + dt / 2, x + dt / 2 * k2[0], W + dt / 2 * k2[1])
            k4 = self.field(t + dt, x + dt * k3[0], W + dt * k3[1])
            x = x + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            W = W + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        return x, W


# ------------------------------------------------------------------------------------------------ ours
def _compose(*overrides: str):
    """``drcc_torch.compose`` with what every timed run shares: no logger or progress, this process's
    thread count (``compose`` would reset it to the config's), the benchmark's device."""
    return drcc_torch.compose(["logger=none", "progress=false", f"torch_threads={torch.get_num_threads()}",
                               f"device={DEVICE}", *overrides])


def _experiment(batch: int, topology: Topology | None = None, compile_: bool = False, sparse: str = "auto", dt: float = 0.005):
    exp = _compose(f"batch.size={batch}", "init.state=[-1,1]", f"sim.dt={dt}",
                   f"sim.compile={'true' if compile_ else 'false'}", f"sim.sparse={sparse}")
    if topology is not None:
        N = topology.num_agents
        gen = torch.Generator().manual_seed(0)
        exp = exp.replace(topology=topology, sparse=auto_sparse(topology) if sparse == "auto" else sparse == "true",
                          x_init=torch.rand(batch, N, 2, generator=gen, dtype=torch.float64) * 2 - 1,
                          # keeps large in-degrees stable at dt = 0.005
                          params_init=torch.full((batch, N, 3), 10.0, dtype=torch.float64))
    return exp


def _time_ours(exp, steps: int, repeats: int) -> tuple[float, float]:
    """Median wall time of a run of ``steps`` steps, and the first run's extra time (compilation)."""
    exp.settings = SimSettings(t_final=steps * exp.settings.dt, dt=exp.settings.dt, log_every=10,
                               settle_time=0.0, compile=exp.settings.compile)
    t0 = time.perf_counter()
    exp.run()  # warm-up (and compilation)
    _sync()
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        exp.run()
        _sync()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), max(first - statistics.median(times), 0.0)


def _time_numpy(exp, steps: int, repeats: int) -> float:
    topo = exp.field.topology
    base = NumpyDRCC(topo.adjacency_np, topo.pinning_np)
    x, W = exp.x_init.numpy(), exp.params_init.numpy()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        base.run(x, W, steps, exp.settings.dt)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def check_same_equations() -> float:
    exp = _experiment(4)
    exp.settings = SimSettings(t_final=0.5, dt=0.005, log_every=1000, settle_time=0.0)
    r = exp.run()
    base = NumpyDRCC(exp.field.topology.adjacency_np, exp.field.topology.pinning_np)
    _, W = base.run(exp.x_init.numpy(), exp.params_init.numpy(), 100, 0.005)
    diff = float(np.abs(W - r.final_params.numpy()).max())
    if diff > 1e-8:
        raise SystemExit(f"numpy baseline and drcc_torch disagree by {diff:g}: the benchmark compares different equations")
    return diff


def logging_overhead(repeats: int, steps: int) -> tuple[float, float, float]:
    """Wall time of the paper run without and with the TensorBoard logger (minimum of ``repeats``,
    interleaved), and the time spent inside the logger's calls (including its ``close``) — the direct
    measure, which the machine's noise does not swamp."""
    exp = _experiment(1)
    exp.settings = SimSettings(t_final=steps * 0.005, dt=0.005, log_every=10, settle_time=10.0)
    plain, logged, inside = [], [], []
    exp.run()
    for _ in range(repeats):
        t0 = time.perf_counter()
        exp.run()
        plain.append(time.perf_counter() - t0)
        with tempfile.TemporaryDirectory() as d:
            lg = TensorBoardLogger(d, exp.field.critic.basis_names(), 4, 5, t_final=steps * 0.005)
            spent = 0.0

            def timed(*args) -> None:
                nonlocal spent
                t = time.perf_counter()
                lg(*args)
                spent += time.perf_counter() - t

            t0 = time.perf_counter()
            exp.run(on_log=timed)
            t = time.perf_counter()
            lg.close()
            spent += time.perf_counter() - t
            logged.append(time.perf_counter() - t0)
            inside.append(spent)
    return min(plain), min(logged), statistics.median(inside)


def api_repeat_cost(steps: int) -> tuple[float, float]:
    """Wall time of the first and of a second ``compose([...]).run()``: no hidden set-up inside ``run``."""
    exp = _compose(f"sim.t_final={steps * 0.005}")
    t0 = time.perf_counter()
    exp.run()
    t1 = time.perf_counter()
    exp.run()
    return t1 - t0, time.perf_counter() - t1


def _targets(rows: list[tuple], ring_sparse: float, overhead: float) -> list[str]:
    """The performance issue's targets against this run's figures (the best variant of each case)."""
    rate = {label: r for label, r, _, _, _ in rows}
    ratio = {label: q for label, _, _, q, _ in rows}
    big_label = max((label for label in rate if label.startswith("paper, B = 16384")), key=rate.get)
    big = rate[big_label]
    one = max(r for label, r in rate.items() if label.startswith("paper, B = 16384") and "threads" not in label)
    small_label = max((label for label in ratio if label.startswith("paper, B = 1, dt = 1e-3")), key=ratio.get)
    small = ratio[small_label]

    def verdict(ok: bool) -> str:
        return "**met**" if ok else "**not met**"

    return [
        "Targets (figures of this run):",
        "",
        f"- B = 16384, ≥ 1e7 agent-steps/s on this {os.cpu_count()}-core CPU: {big:.3g} ({big_label.split(', ', 2)[-1]})"
        f" — {verdict(big >= 1e7)};",
        f"  {one:.3g} at the table's thread count. `sim.compile` runs each step in the component layout of",
        "  `drcc_torch/split_loop.py` (every state, weight and metric an `(N, B)` tensor): the generated code",
        "  loops over the batch in SIMD vectors. This shared machine's speed varies up to 2.5× between hours",
        "  (the numpy baseline's with it); the ratio column is steadier.",
        f"- B = 1, dt = 1e-3, ≥ 3× the numpy baseline: {small:.2f}× ({small_label.split(', ')[-1]}) — {verdict(small >= 3)}.",
        f"- Ring N = 1000 vs N = 100, cost per step ≤ 10× (the edges' ratio): {ring_sparse:.2f}× sparse — "
        f"{verdict(ring_sparse <= 10)}.",
        f"- Logging at defaults < 10 % of a run: {100 * overhead:.1f} % — {verdict(overhead < 0.10)}.",
    ]


def mlp_step_times(steps: int, compile_: bool) -> tuple[float, float | None]:
    """ms per step of ``experiment=vl2010 critic=mlp_pd`` at B = 1, eager and (with ``compile_``) compiled."""
    out = []
    for flag in (False, True) if compile_ else (False,):
        exp = _compose("experiment=vl2010", "critic=mlp_pd", f"sim.compile={'true' if flag else 'false'}")
        wall, _ = _time_ours(exp, steps, 1)
        out.append(1e3 * wall / steps)
    return out[0], (out[1] if compile_ else None)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer steps and repeats (a smoke test)")
    ap.add_argument("--compile", action="store_true", help="also time sim.compile=true (about 30 s of compilation per shape)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--device", default="cpu", help="where our runs go (cuda on a GPU machine); the baseline stays on the CPU")
    ap.add_argument("--out", type=Path, default=None, help="default docs/performance.md (cpu), docs/performance_cuda.md (cuda)")
    args = ap.parse_args()
    try:
        torch.empty(0, device=args.device)
    except (RuntimeError, AssertionError) as exc:
        ap.error(f"--device {args.device}: {str(exc).splitlines()[0]}")
    global DEVICE
    DEVICE = args.device
    if args.out is None:
        args.out = ROOT / "docs" / ("performance.md" if DEVICE == "cpu" else f"performance_{DEVICE.split(':')[0]}.md")
    torch.set_num_threads(args.threads)
    reps = 1 if args.quick else 3
    diff = check_same_equations()
    rows = []

    def add(label: str, exp, steps: int, agents_steps: int) -> None:
        ours, setup = _time_ours(exp, steps, reps)
        ref = _time_numpy(exp, steps, reps)
        rows.append((label, agents_steps / ours, agents_steps / ref, ref / ours, setup))
        print(f"{label:<48} {agents_steps / ours:12.4g} {agents_steps / ref:12.4g} {ref / ours:8.2f} {setup:8.1f}",
              flush=True)

    print(f"{'case':<48} {'ours [a-s/s]':>12} {'numpy':>12} {'ratio':>8} {'compile':>8}")
    for B, steps in ((1, 200), (64, 200), (1024, 50), (16384, 40)):
        steps = max(5, steps // (10 if args.quick else 1))
        add(f"paper, B = {B}, eager", _experiment(B), steps, B * 3 * steps)
        if args.compile:
            add(f"paper, B = {B}, sim.compile", _experiment(B, compile_=True), steps, B * 3 * steps)
    cores = os.cpu_count() or 1
    if args.compile and DEVICE == "cpu" and cores > args.threads:  # the large batch on every core
        torch.set_num_threads(cores)
        add(f"paper, B = 16384, sim.compile, {cores} threads", _experiment(16384, compile_=True), steps, 16384 * 3 * steps)
        torch.set_num_threads(args.threads)
    steps = 200 if not args.quick else 20
    add("paper, B = 1, dt = 1e-3 (20 s run's rate), eager", _experiment(1, dt=1e-3), steps, 3 * steps)
    if args.compile:
        add("paper, B = 1, dt = 1e-3 (20 s run's rate), sim.compile", _experiment(1, compile_=True, dt=1e-3),
            10 * steps, 30 * steps)
    per_step = {}
    for N in (3, 100, 1000):
        for name, topo in (("ring", Topology.ring(N)), ("random, in-degree ≤ 3", Topology.random_bounded(N, 3, seed=1))):
            for sparse in ("false", "true"):
                s = max(10, 100 // (10 if args.quick else 1))
                exp = _experiment(1, topo, sparse=sparse)
                add(f"N = {N} {name}, {'sparse' if sparse == 'true' else 'dense'}", exp, s, N * s)
                per_step[(N, name, sparse)] = N / rows[-1][1]
    log_reps = 5 if not args.quick else 1
    plain, logged, inside = logging_overhead(log_reps, 600 if not args.quick else 60)
    overhead = inside / plain
    api_first, api_second = api_repeat_cost(600 if not args.quick else 60)
    mlp_eager, mlp_compiled = mlp_step_times(200 if not args.quick else 20, args.compile)

    lines = [
        "# Performance",
        "",
        "Generated by `python scripts/benchmark.py` — do not edit by hand. *agent-steps/s* = batch × followers ×",
        "RK4 steps / wall time (median of repeats, after a warm-up run; recorded every 10 steps as at defaults). The",
        "baseline is a plain vectorised numpy implementation of the same equations, in `scripts/benchmark.py`, run",
        f"in the same process; *ratio* = our rate / the baseline's. Both agree on the learned weights to {diff:.1e}",
        "after 100 steps. *first run* = how much longer the first run took than the others (with `sim.compile`:",
        "the compilation, paid once per process and shape, less when torch's on-disk compile cache has the graph).",
        "",
        f"Machine: {platform.machine()}, {os.cpu_count()} cores ({platform.processor() or 'cpu'}), torch {torch.__version__},"
        f" numpy {np.__version__}, {args.threads} torch thread(s) unless a row says otherwise (numpy: one), float64; our runs on {DEVICE}"
        + (f" ({torch.cuda.get_device_name()})" if DEVICE.startswith("cuda") else "") + ".",
        "",
        "| case | ours (agent-steps/s) | numpy baseline | ratio | first run (+s) |",
        "|---|---|---|---|---|",
    ]
    lines += [f"| {label} | {a:.3g} | {b:.3g} | {r:.2f} | {f:.1f} |" for label, a, b, r, f in rows]
    ring = {sp: per_step[(1000, "ring", sp)] / per_step[(100, "ring", sp)] for sp in ("false", "true")}
    tail = [
        "",
        f"Cost per step, ring N = 1000 over N = 100 (10× the edges): dense {ring['false']:.2f}×, sparse {ring['true']:.2f}×.",
        f"TensorBoard logging at defaults (every 5th recorded point): {100 * overhead:.1f} % of the paper run's time "
        f"({inside:.3f} s inside the logger for a {plain:.2f} s run of {600 if not args.quick else 60} steps; whole runs "
        f"without and with it, best of {log_reps}: {plain:.2f} s and {logged:.2f} s).",
        f"`drcc_torch.compose([...]).run()`: first call {api_first:.2f} s, second {api_second:.2f} s for the same run "
        "(`scripts/train.py` runs exactly this `run`; building happens in `compose`).",
        f"Network critic (`experiment=vl2010 critic=mlp_pd`, 448 weights, autograd regressor, B = 1): {mlp_eager:.2f} ms"
        " per RK4 step eager" + (f", {mlp_compiled:.2f} ms with `sim.compile` ({mlp_eager / mlp_compiled:.0f}×)."
                                 if mlp_compiled else " (run with --compile for the compiled figure)."),
        "",
        *_targets(rows, ring["true"], overhead),
        "",
        *(["GPU: not measured — no GPU machine was lent to the session that wrote this file; `device=cuda` runs the",
           "same code (all tensors are created on the configured device); `scripts/benchmark.py --compile --device cuda`",
           "writes docs/performance_cuda.md."] if DEVICE == "cpu" else []),
        "",
    ]
    lines += tail
    if not args.quick:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text("\n".join(lines))
    print("\n".join(tail))


if __name__ == "__main__":
    main()
