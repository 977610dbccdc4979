"""Throughput of the DRCC hot path against a plain vectorised numpy implementation run in the same process.

    python scripts/benchmark.py [--quick] [--compile] [--threads 1] [--device cpu] [--out docs/performance.md] [--paper-only]

Reports agent-steps per second (batch × followers × integrator steps / wall time) for the paper
scenario at several batch sizes and for large sparse graphs, each beside the numpy baseline's rate and
as a ratio to it, plus the cost of TensorBoard logging at defaults. The numpy baseline
(``tests/reference.py`` of the source checkout) codes the same equations (3), (21), (22), (23), Γ and
RK4 directly; the benchmark first checks that both give the same weights. Timings are medians of
repeated runs; the table in docs/performance.md is written by this benchmark.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import NamedTuple

import numpy as np
import torch

from drcc_torch.models.topology import Topology
from drcc_torch.sim.experiment import Experiment
from drcc_torch.workflow.loggers import TensorBoardLogger

from benchmarks import jax_port, time_to_result
from benchmarks.timing import Bench, time_ours, wall, with_steps

__all__ = [
    "Bench",
    "Row",
    "Table",
    "load_reference",
    "same_equations",
    "time_ours",
    "time_numpy",
    "paper_rows",
    "small_step_rows",
    "graph_rows",
    "logging_overhead",
    "logging_line",
    "api_line",
    "mlp_line",
    "ring_line",
    "law_costs",
    "laws_line",
    "module_costs",
    "module_line",
    "sweep_line",
    "header",
    "targets",
    "gpu_note",
    "main",
]

ROOT = Path(__file__).resolve().parents[1]  # the source checkout
REFERENCE = ROOT / "tests" / "reference.py"
PAPER_BATCHES = (
    (1, 200),
    (64, 200),
    (1024, 50),
    (16384, 200),
)  # batch size, steps timed (200 at the largest: fixed per-run costs out of the throughput)
BIG = 16384  # the batch of the throughput targets
SMALL_STEP = "paper, B = 1, dt = 1e-3 (20 s run's rate)"
LOG_STEPS = 600  # the runs of the logging and API figures


def load_reference() -> ModuleType:
    """``tests/reference.py`` of the source checkout (the numpy baseline); stops when there is none."""
    if not REFERENCE.is_file():
        raise SystemExit(
            f"the benchmark needs a source checkout: its numpy baseline, {REFERENCE}, is not there"
        )
    spec = importlib.util.spec_from_file_location("drcc_reference", REFERENCE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def time_numpy(reference: ModuleType, experiment: Experiment, steps: int, repeats: int) -> float:
    """Median wall time of the numpy baseline over ``steps`` steps from the experiment's initial conditions."""
    topology = experiment.field.topology
    model = reference.NumpyDRCC(topology.adjacency_np, topology.pinning_np)
    x, W = experiment.x_init.cpu().numpy(), experiment.params_init.cpu().numpy()
    return statistics.median(
        wall(lambda: model.run(x, W, steps, experiment.settings.dt)) for _ in range(repeats)
    )


def same_equations(bench: Bench, reference: ModuleType) -> float:
    """How far our learned weights are from the baseline's (B = 4, 100 steps); stops when they disagree."""
    gap = reference.weight_gap(
        bench.compose("batch.size=4", "init.state=[-1,1]", "sim.t_final=0.5")
    )
    if gap > reference.TOLERANCE:
        raise SystemExit(
            f"numpy baseline and drcc_torch disagree by {gap:g}: the benchmark compares different equations"
        )
    return gap


def jax_gap(bench: Bench) -> float | None:
    """How far the JAX port's learned weights are from ours (as :func:`same_equations`); ``None`` without JAX."""
    if not jax_port.available():
        return None
    gap = jax_port.weight_gap(
        bench.compose("batch.size=4", "init.state=[-1,1]", "sim.t_final=0.5", "sim.compile=false")
    )
    if gap > 1e-10:
        raise SystemExit(
            f"the JAX port and drcc_torch disagree by {gap:g}: the benchmark compares different equations"
        )
    return gap


# ------------------------------------------------------------------------------------------------ the table
class Row(NamedTuple):
    """One timed case: our rate and the baseline's in agent-steps/s (medians), the ratio (the median of the
    alternate runs' ratios) and the first run's extra seconds."""

    label: str
    rate: float
    baseline: float
    first_run: float
    ratio: float


class Table:
    """The timed cases, ours beside the numpy baseline, printed as they are measured."""

    def __init__(self, bench: Bench, reference: ModuleType) -> None:
        self.bench, self.reference = bench, reference
        self.rows: list[Row] = []
        print(f"{'case':<48} {'ours [a-s/s]':>12} {'numpy':>12} {'ratio':>8} {'compile':>8}")

    def add(self, label: str, experiment: Experiment, steps: int) -> Row:
        """Times ``steps`` steps of ``experiment`` and of the baseline, one after the other in each repeat, so
        that this shared machine's drifting speed does not bias the ratio (the median of the pairs' ratios)."""
        B, N = experiment.x_init.shape[:2]
        agent_steps = B * N * steps
        exp = with_steps(experiment, steps)
        first = self.bench.timed(exp.run)  # warm-up (and compilation)
        pairs = [
            (self.bench.timed(exp.run), time_numpy(self.reference, exp, steps, 1))
            for _ in range(self.bench.repeats)
        ]
        ours, ref = statistics.median(p[0] for p in pairs), statistics.median(p[1] for p in pairs)
        row = Row(
            label,
            agent_steps / ours,
            agent_steps / ref,
            max(first - ours, 0.0),
            statistics.median(r / o for o, r in pairs),
        )
        self.rows.append(row)
        print(
            f"{label:<48} {row.rate:12.4g} {row.baseline:12.4g} {row.ratio:8.2f} {first:8.1f}",
            flush=True,
        )
        return row

    def get(self, label: str) -> Row | None:
        return next((r for r in self.rows if r.label == label), None)

    def markdown(self) -> list[str]:
        return [
            "| case | ours (agent-steps/s) | numpy baseline | ratio | first run (+s) |",
            "|---|---|---|---|---|",
            *[
                f"| {r.label} | {r.rate:.3g} | {r.baseline:.3g} | {r.ratio:.2f} | {r.first_run:.1f} |"
                for r in self.rows
            ],
        ]


def variant(compiled: bool) -> str:
    return "sim.compile" if compiled else "eager"


def paper_label(batch: int, compiled: bool) -> str:
    return f"paper, B = {batch}, {variant(compiled)}"


# ------------------------------------------------------------------------------------------------ sections
def paper_rows(table: Table) -> None:
    """The paper scenario at four batch sizes, each variant; with ``--compile`` the largest on every core."""
    bench = table.bench
    for batch, full in PAPER_BATCHES:
        for compiled in bench.variants:
            table.add(
                paper_label(batch, compiled),
                bench.paper(batch, compiled),
                bench.steps(full, least=5),
            )
    cores = os.cpu_count() or 1
    if bench.compile and bench.device == "cpu" and cores > bench.threads:
        torch.set_num_threads(cores)
        steps = bench.steps(dict(PAPER_BATCHES)[BIG], least=5)
        try:
            table.add(f"{paper_label(BIG, True)}, {cores} threads", bench.paper(BIG, True), steps)
        finally:
            torch.set_num_threads(bench.threads)


def small_step_rows(table: Table) -> None:
    """B = 1 at dt = 1e-3, each variant (compiled over ten times the steps)."""
    bench = table.bench
    steps = bench.steps(200)
    for compiled in bench.variants:
        table.add(
            f"{SMALL_STEP}, {variant(compiled)}",
            bench.paper(1, compiled, dt=1e-3),
            steps * (10 if compiled else 1),
        )


def graph_rows(table: Table) -> dict[bool, float]:
    """Rings and random graphs of 3, 100 and 1000 followers, dense and sparse; returns the ring's cost per
    step at N = 1000 over N = 100, per ``sparse``."""
    per_step = {}
    steps = table.bench.steps(100, least=10)
    for N in (3, 100, 1000):
        graphs = (
            ("ring", Topology.ring(N)),
            ("random, in-degree ≤ 3", Topology.random_bounded(N, 3, seed=1)),
        )
        for name, topology in graphs:
            for sparse in (False, True):
                label = f"N = {N} {name}, {'sparse' if sparse else 'dense'}"
                per_step[(N, name, sparse)] = (
                    N / table.add(label, table.bench.on_graph(topology, sparse), steps).rate
                )
    return {
        sparse: per_step[(1000, "ring", sparse)] / per_step[(100, "ring", sparse)]
        for sparse in (False, True)
    }


def ring_line(ring: dict[bool, float]) -> str:
    return f"Cost per step, ring N = 1000 over N = 100 (10× the edges): dense {ring[False]:.2f}×, sparse {ring[True]:.2f}×."


def logging_overhead(bench: Bench, repeats: int, steps: int) -> tuple[float, float, float]:
    """Wall time of the paper run without and with the TensorBoard logger (minimum of ``repeats``,
    interleaved), and the time spent inside the logger's calls (including its ``close``) — the direct
    measure, which the machine's noise does not swamp."""
    exp = with_steps(bench.paper(1), steps, settle_time=10.0)
    basis = exp.field.critic.basis_names()
    exp.run()
    plain, logged, inside = [], [], []
    for _ in range(repeats):
        plain.append(bench.timed(exp.run))
        with tempfile.TemporaryDirectory() as d:
            logger = TensorBoardLogger(d, basis, 4, 5, t_final=steps * exp.settings.dt)
            spent = 0.0

            def timed_logger(*args) -> None:
                nonlocal spent
                spent += wall(lambda: logger(*args))

            run = bench.timed(lambda: exp.run(on_log=timed_logger))
            close = wall(logger.close)
            logged.append(run + close)
            inside.append(spent + close)
    return min(plain), min(logged), statistics.median(inside)


def logging_line(bench: Bench) -> tuple[str, float]:
    """The logging figure's sentence, and the logger's share of a run in per cent."""
    repeats, steps = (1, LOG_STEPS // 10) if bench.quick else (5, LOG_STEPS)
    plain, logged, inside = logging_overhead(bench, repeats, steps)
    share = 100 * inside / plain
    return (
        f"TensorBoard logging at defaults (every 5th recorded point): {share:.1f} % of the paper run's time "
        f"({inside:.3f} s inside the logger for a {plain:.2f} s run of {steps} steps; whole runs "
        f"without and with it, best of {repeats}: {plain:.2f} s and {logged:.2f} s)."
    ), share


def api_line(bench: Bench) -> str:
    """Wall time of the first and of a second ``compose([...]).run()``: no hidden set-up inside ``run``."""
    exp = bench.compose(f"sim.t_final={bench.steps(LOG_STEPS) * 0.005}")
    first, second = bench.timed(exp.run), bench.timed(exp.run)
    return (
        f"`drcc_torch.compose([...]).run()`: first call {first:.2f} s, second {second:.2f} s for the same run "
        "(`scripts/train.py` runs exactly this `run`; building happens in `compose`)."
    )


def mlp_line(bench: Bench) -> str:
    """ms per step of ``experiment=vl2010 critic=mlp_pd`` at B = 1, each variant."""
    steps = bench.steps(200)
    ms = []
    for compiled in bench.variants:
        exp = bench.compose(
            "experiment=vl2010", "critic=mlp_pd", f"sim.compile={'true' if compiled else 'false'}"
        )
        ms.append(1e3 * time_ours(bench, exp, steps, 1)[0] / steps)
    eager = f"Network critic (`experiment=vl2010 critic=mlp_pd`, 448 weights, autograd regressor, B = 1): {ms[0]:.2f} ms"
    if not bench.compile:
        return f"{eager} per RK4 step eager (run with --compile for the compiled figure)."
    return f"{eager} per RK4 step eager, {ms[1]:.2f} ms with `sim.compile` ({ms[0] / ms[1]:.0f}×)."


def module_costs(bench: Bench) -> dict[int, list[tuple[float, float]]]:
    """ms per step of ``critic=module`` (the generic torch.func path, :class:`~drcc_torch.models.critics.nets.MLP`
    16-16-8 tanh under ``pd``) and of the hand-batched ``critic=mlp_pd`` (the same network) on
    ``experiment=vl2010`` at B = 1 and B = 64, each variant: medians of interleaved pairs."""
    steps = bench.steps(100, least=10)
    out: dict[int, list[tuple[float, float]]] = {}
    for batch in (1, 64):
        for compiled in bench.variants:
            common = (
                "experiment=vl2010",
                f"batch.size={batch}",
                "init.state=[-1,1]",
                f"sim.compile={'true' if compiled else 'false'}",
            )
            hand = with_steps(bench.compose(*common, "critic=mlp_pd"), steps)
            generic = with_steps(bench.compose(*common, "critic=module"), steps)
            hand.run(), generic.run()  # compilation, warm caches
            pairs = [
                (bench.timed(generic.run), bench.timed(hand.run)) for _ in range(bench.repeats)
            ]
            ms = [1e3 * statistics.median(p[k] for p in pairs) / steps for k in (0, 1)]
            out.setdefault(batch, []).append((ms[0], ms[1]))
    return out


def module_line(costs: dict[int, list[tuple[float, float]]], bench: Bench) -> str:
    """The generic module critic's per-step cost against the hand-batched MLP's."""
    variants = ["eager", "sim.compile"][: len(bench.variants)]
    parts = []
    for batch, values in costs.items():
        cells = [
            f"{generic:.2f} vs {hand:.2f} ms ({generic / hand:.2f}×, {name})"
            for (generic, hand), name in zip(values, variants)
        ]
        parts.append(f"B = {batch}: " + ", ".join(cells))
    return (
        "`critic=module` (any nn.Module through torch.func; the 16-16-8 tanh MLP under `pd`) against the "
        "hand-batched `critic=mlp_pd` (the same network), per RK4 step on `experiment=vl2010`: "
        + "; ".join(parts)
        + "."
    )


def _sweep(launcher: str, jobs: int, t_final: float, out: Path) -> float:
    """Wall time of ``drcc-train -m`` over ``jobs`` seeds of the paper experiment under ``launcher``, process
    start to the last job's folder."""
    seeds = ",".join(str(k) for k in range(jobs))
    cmd = [
        sys.executable,
        "-m",
        "drcc_torch",
        "-m",
        f"hydra/launcher={launcher}",
        f"hydra.sweep.dir={out}",
        "progress=false",
        "init.state=[-1,1]",
        f"sim.t_final={t_final:g}",
        f"seed={seeds}",
    ]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    took = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"sweep under {launcher} failed:\n{proc.stderr[-2000:]}")
    return took


def sweep_line(bench: Bench) -> str:
    """A Hydra sweep of the paper experiment, 64 seeds over random initial states (30 s each), under
    ``hydra/launcher=batched`` and under ``joblib`` (one worker per core), results compared job by job."""
    jobs, t_final = (8, 3.0) if bench.quick else (64, 30.0)
    with tempfile.TemporaryDirectory() as tmp:
        took = {
            name: _sweep(name, jobs, t_final, Path(tmp) / name) for name in ("batched", "joblib")
        }
        gap = 0.0
        for job in sorted((Path(tmp) / "joblib").glob("*/results.json")):
            a = json.loads(job.read_text())
            b = json.loads((Path(tmp) / "batched" / job.parent.name / "results.json").read_text())
            u, v = _numbers(a), _numbers(b)
            if len(u) != len(v):
                raise SystemExit(
                    f"{job.parent.name}: the batched job's results.json differs in shape"
                )
            gap = max(gap, max(abs(p - q) for p, q in zip(u, v)))
    ratio = took["joblib"] / took["batched"]
    return (
        f"Sweep of {jobs} jobs (`-m seed=0..{jobs - 1} init.state=[-1,1]`, the paper experiment, {t_final:g} s each, "
        f"every job's folder with results, trajectory, checkpoint and TensorBoard; no figures, as `figures=auto` "
        f"leaves a multirun's to `drcc-plot`), process start to the last folder: "
        f"`hydra/launcher=batched` {took['batched']:.0f} s, `joblib` ({os.cpu_count()} workers) {took['joblib']:.0f} s: "
        f"**{ratio:.1f}×**; results equal to {gap:.0e}."
    )


def _numbers(tree: object) -> list[float]:
    """Every number of a JSON tree, in order (NaN and null as 0)."""
    if isinstance(tree, dict):
        return [v for k in sorted(tree) for v in _numbers(tree[k])]
    if isinstance(tree, list):
        return [v for u in tree for v in _numbers(u)]
    if isinstance(tree, bool) or tree is None:
        return [0.0]
    return (
        [0.0 if isinstance(tree, float) and np.isnan(tree) else float(tree)]
        if isinstance(tree, (int, float))
        else []
    )


def law_costs(bench: Bench) -> dict[str, list[float]]:
    """Per-step time at B = 1 (the paper scenario, weights 1) of each learning law and of the frozen-critic
    ablation, relative to (23) alone, each variant: medians of interleaved (23)/law pairs (the machine's
    drift cancels in each pair)."""
    steps = bench.steps(300, least=30)
    cases = {
        "least_squares": ["learning=least_squares"],
        "extrapolation (M = 25)": ["learning=extrapolation"],
        "(23) with ablation.frozen": ["ablation.frozen=true"],
    }
    out: dict[str, list[float]] = {}
    for compiled in bench.variants:
        flag = f"sim.compile={'true' if compiled else 'false'}"
        base = with_steps(bench.compose("init.weights=1", flag), steps)
        for name, overrides in cases.items():
            # compose() turns the ablation off; the last override wins
            law = with_steps(bench.compose("init.weights=1", flag, *overrides), steps)
            base.run(), law.run()  # compilation, warm caches
            pairs = [bench.timed(law.run) / bench.timed(base.run) for _ in range(bench.repeats)]
            out.setdefault(name, []).append(statistics.median(pairs))
    return out


def laws_line(costs: dict[str, list[float]], bench: Bench) -> str:
    """The learning laws' per-step cost relative to (23)."""
    variants = ["eager", "sim.compile"][: len(bench.variants)]
    parts = [f"{name} {' / '.join(f'{v:.2f}×' for v in values)}" for name, values in costs.items()]
    return (
        f"Learning laws at B = 1, per step relative to (23) ({' / '.join(variants)}; the paper scenario, weights 1): "
        + "; ".join(parts)
        + "."
    )


def header(bench: Bench, gap: float) -> list[str]:
    """What the figures mean, the agreement with the baseline and the machine."""
    return [
        "# Performance",
        "",
        "Generated by `python scripts/benchmark.py` — do not edit by hand. *agent-steps/s* = batch × followers ×",
        "RK4 steps / wall time (median of repeats, after a warm-up run; recorded every 10 steps as at defaults). The",
        "baseline is a plain vectorised numpy implementation of the same equations, `tests/reference.py` of the",
        "source checkout, run in the same process; *ratio* = our rate / the baseline's. Both agree on the learned",
        f"weights to {gap:.1e} after 100 steps. *first run* = how much longer the first run took than the others (with",
        "`sim.compile`: exporting and compiling the run's package, from a cold cache: the benchmark runs with a fresh",
        "`TORCHINDUCTOR_CACHE_DIR`; a later process loads the package in under a second). An *eager* row steps from",
        "Python (`sim.trace=false`); the time-to-result section below also times the default eager loop, its steps",
        "replayed from their trace.",
        "",
        f"Machine: {platform.machine()}, {os.cpu_count()} cores ({platform.processor() or 'cpu'}), torch {torch.__version__},"
        f" numpy {np.__version__}, {bench.threads} torch thread(s) unless a row says otherwise (numpy: one), float64; our runs"
        f" on {bench.device}"
        + (f" ({torch.cuda.get_device_name()})" if bench.device.startswith("cuda") else "")
        + ".",
        "",
    ]


def target(
    goal: str, value: float | None, ok: Callable[[float], bool], form: str, needs: str
) -> str:
    """One target's line: this run's figure (``form``) and the verdict, or what a run needs to measure it."""
    if value is None:
        return f"- {goal}: not measured (needs {needs})."
    return f"- {goal}: {form.format(value)} — {'**met**' if ok(value) else '**not met**'}."


def targets(
    table: Table,
    ring_sparse: float | None,
    logging_share: float | None,
    extrapolation: float | None = None,
) -> list[str]:
    """The performance targets against this run's figures."""
    bench = table.bench
    big = [r for r in table.rows if r.label.startswith(f"paper, B = {BIG},")]
    best = max(big, key=lambda r: r.rate)
    one = max((r for r in big if "threads" not in r.label), key=lambda r: r.rate)
    compiled = table.get(paper_label(BIG, True)) if bench.threads == 1 else None
    small = table.get(f"{SMALL_STEP}, sim.compile")
    return [
        "Targets (figures of this run):",
        "",
        target(
            f"B = {BIG}, ≥ 1e7 agent-steps/s on this {os.cpu_count()}-core CPU",
            best.rate,
            lambda v: v >= 1e7,
            f"{{:.3g}} ({best.label.split(', ', 2)[-1]}; {one.rate:.3g} at the table's thread count)",
            "",
        ),
        "  `sim.compile` runs each chunk of steps as one compiled graph over the state-first, batch-last layout",
        "  (see docs/design.md). This shared machine's speed varies up to 2.5× between hours (the numpy",
        "  baseline's with it); the ratio column is steadier.",
        target(
            f"B = {BIG} with `sim.compile`, ≥ 7.5× the numpy baseline on one thread",
            compiled.ratio if compiled else None,
            lambda v: v >= 7.5,
            "{:.2f}×",
            "--compile --threads 1",
        ),
        target(
            "B = 1, dt = 1e-3 with `sim.compile`, ≥ 4× the numpy baseline",
            small.ratio if small else None,
            lambda v: v >= 4,
            "{:.2f}×",
            "--compile",
        ),
        target(
            "Ring N = 1000 vs N = 100, cost per step within the edges' ratio (≤ 10×)",
            ring_sparse,
            lambda v: v <= 10,
            "{:.2f}× sparse",
            "a run without --paper-only",
        ),
        target(
            "Logging at defaults < 10 % of a run",
            logging_share,
            lambda v: v < 10,
            "{:.1f} %",
            "a run without --paper-only",
        ),
        target(
            "`learning=extrapolation` (M = 25) at B = 1 ≤ 2× the per-step time of (23), eager",
            extrapolation,
            lambda v: v <= 2,
            "{:.2f}×",
            "a run without --paper-only",
        ),
    ]


def gpu_note(bench: Bench) -> list[str]:
    """On the CPU: how to measure on a GPU."""
    if bench.device != "cpu":
        return []
    return [
        "GPU: not measured on a GPU yet; `device=cuda` runs the same code (all tensors are created on the",
        "configured device); `scripts/benchmark.py --compile --device cuda` writes docs/performance_cuda.md.",
    ]


def parse(argv: list[str] | None) -> argparse.Namespace:
    """The command line; checks that ``--device`` exists and fills in ``--out``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--quick",
        action="store_true",
        help="fewer steps and repeats (a smoke test); docs not written",
    )
    ap.add_argument(
        "--compile",
        action="store_true",
        help="also time sim.compile=true (about 30 s of compilation per shape)",
    )
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument(
        "--device",
        default="cpu",
        help="where our runs go (cuda on a GPU machine); the baseline stays on the CPU",
    )
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help="default docs/performance.md (cpu), docs/performance_cuda.md (cuda)",
    )
    ap.add_argument(
        "--paper-only",
        action="store_true",
        help="time only the paper scenario's rows; docs not written",
    )
    ap.add_argument(
        "--sweep-only",
        action="store_true",
        help="time only the 64-job sweep under hydra/launcher=batched against joblib; docs not written",
    )
    ap.add_argument(
        "--time-to-result-only",
        action="store_true",
        help="time only drcc-train's defaults process to results.json and the loop against numpy and JAX; "
        "rewrites that section of --out (not with --quick)",
    )
    ap.add_argument(
        "--critics-only",
        action="store_true",
        help="time only critic=module against the hand-batched MLP; docs not written",
    )
    args = ap.parse_args(argv)
    try:
        torch.empty(0, device=args.device)
    except (RuntimeError, AssertionError) as exc:
        ap.error(f"--device {args.device}: {str(exc).splitlines()[0]}")
    if args.out is None:
        kind = args.device.split(":")[0]
        args.out = ROOT / "docs" / ("performance.md" if kind == "cpu" else f"performance_{kind}.md")
    return args


def main(argv: list[str] | None = None) -> None:
    """Times every case, prints the table and the figures below it, and (a full run) writes ``--out``."""
    args = parse(argv)
    # every compilation timed from a cold cache: a fresh torch cache folder for this process and its children
    cache = tempfile.TemporaryDirectory(prefix="drcc-bench-cache-")
    os.environ["TORCHINDUCTOR_CACHE_DIR"] = cache.name
    reference = load_reference()
    bench = Bench(args.device, args.quick, args.compile, args.threads)
    torch.set_num_threads(args.threads)
    if args.critics_only:
        print(module_line(module_costs(bench), bench))
        return
    if args.sweep_only:
        print(sweep_line(bench))
        return
    if args.time_to_result_only:  # a full run (not --quick) rewrites that section of --out
        lines = time_to_result.section(bench, reference, jax_gap(bench))
        print("\n".join(lines))
        if not args.quick and args.out.is_file():
            args.out.write_text(time_to_result.replace_section(args.out.read_text(), lines))
        return
    gap = same_equations(bench, reference)
    table = Table(bench, reference)
    paper_rows(table)
    small_step_rows(table)
    ring, share, extrapolation, tail = None, None, None, [""]
    if not args.paper_only:
        ring = graph_rows(table)
        logging, share = logging_line(bench)
        costs = law_costs(bench)
        extrapolation = costs["extrapolation (M = 25)"][0]
        tail += [
            ring_line(ring),
            logging,
            api_line(bench),
            mlp_line(bench),
            laws_line(costs, bench),
            module_line(module_costs(bench), bench),
            sweep_line(bench),
            "",
            *time_to_result.section(bench, reference, jax_gap(bench)),
        ]
    tail += [
        *targets(table, ring[True] if ring else None, share, extrapolation),
        "",
        *gpu_note(bench),
        "",
    ]
    if not (args.quick or args.paper_only):
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text("\n".join([*header(bench, gap), *table.markdown(), *tail]))
    print("\n".join(tail))
