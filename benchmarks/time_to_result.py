"""The benchmark's "time to result" section: how long a user waits for one run and for small batches.

Two measurements. (1) ``drcc-train`` at its defaults (the paper experiment, 30 s), process start to the run
folder's ``results.json``: eager (every step from Python, and replayed from its trace: ``sim.trace``), compiled
from a cold cache, compiled again (torch's on-disk caches warm), and ``sim.compile=auto`` with either cache.
Each case runs in a fresh process with its own ``TORCHINDUCTOR_CACHE_DIR``. (2) The loop alone — 6000 steps at
``B = 1`` and ``B = 64``, 200 at ``B = 16384`` — ours eager (from Python and traced) and compiled, the numpy
baseline, and a JAX port of the same equations
(:mod:`benchmarks.jax_port`) where JAX is installed, each with its first call's extra time, all on one
thread or core; the JAX port at ``B = 16384`` also as it runs by default, on every core.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType

from drcc_torch.sim.engine.packaged import forget as forget_packages
from drcc_torch.workflow.draw import wait_for_figures
from benchmarks import jax_port
from benchmarks.timing import median_and_first, time_ours, with_steps

__all__ = [
    "LOOP_CASES",
    "FILED",
    "process_times",
    "median_and_first",
    "loop_times",
    "section",
    "relative",
    "replace_section",
    "HEADING",
    "NEXT",
]

HEADING = "## Time to result"
NEXT = "Targets (figures of this run):"  # what follows the section in docs/performance.md

#: (batch, steps) of the loop comparison
LOOP_CASES = ((1, 6000), (64, 6000), (16384, 200))

#: the reference loops (B = 1, 6000 steps) that the targets in seconds were set against, on the same kind of
#: 2-core machine: numpy 1.33 s, JAX 0.012 s after a first call of 0.8 s. That machine's speed has since varied
#: up to 4× between days (the same numpy loop took 3.0–5.3 s in three runs on 2026-12-17), so each such target is
#: also read as the multiple of this run's own reference loop that it was then (:func:`relative`)
FILED = {"numpy": 1.33, "jax": 0.012, "jax first call": 0.8}


def _to_results(overrides: list[str], cache: Path, out: Path) -> tuple[float, float]:
    """Seconds from process start to ``results.json``, and to the process's exit, of ``drcc-train``."""
    env = {**os.environ, "TORCHINDUCTOR_CACHE_DIR": str(cache)}
    cmd = [sys.executable, "-m", "drcc_torch", f"hydra.run.dir={out}", "progress=false", *overrides]
    start = time.time()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    total = time.time() - start
    if proc.returncode != 0:
        raise SystemExit(f"drcc-train {' '.join(overrides)} failed:\n{proc.stderr[-2000:]}")
    if "plots.background=true" in overrides:  # the next run is not timed beside its drawing
        wait_for_figures(out)
    return (out / "results.json").stat().st_mtime - start, total


def _after(times: tuple[float, float]) -> float:
    """Seconds from results.json to the process's exit."""
    return times[1] - times[0]


def process_times(quick: bool = False) -> dict[str, tuple[float, float]]:
    """``drcc-train`` defaults (``sim.t_final=3`` with ``quick``) in each case, process start to results.json
    and to exit: the run of the median time to results.json of three, each with its own empty cache where the
    case is cold, except the compiled cold case (one build, which the warm cases then load)."""
    base = ["sim.t_final=3"] if quick else []
    out: dict[str, tuple[float, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        built = root / "cache"
        cases = [
            ("eager, every step from Python", ["sim.compile=false", "sim.trace=false"], None),
            ("eager, steps replayed from their trace", ["sim.compile=false"], None),
            ("compiled, cold cache", ["sim.compile=true"], built),
            ("compiled, warm cache", ["sim.compile=true"], built),
            ("auto, cold cache", [], None),
            ("auto, warm cache", [], built),
            # what a terminal gets (plots.background=auto): the figures drawn after the process returned
            ("auto, warm cache, figures in the background", ["plots.background=true"], built),
        ]
        for k, (name, overrides, cache) in enumerate(cases):
            runs = [
                _to_results(base + overrides, cache or root / f"empty{k}-{r}", root / f"run{k}-{r}")
                for r in range(1 if name == "compiled, cold cache" else 3)
            ]
            out[name] = sorted(runs)[len(runs) // 2]
    return out


def loop_times(
    bench, reference: ModuleType
) -> dict[tuple[int, int], dict[str, tuple[float, float]]]:
    """For each of :data:`LOOP_CASES` (a tenth of the steps with ``--quick``): ``{"eager" | "traced" | "compiled" |
    "numpy" | "jax": (loop seconds, first call's extra seconds)}``; ``jax`` where JAX is installed."""
    out = {}
    previous = os.environ.get("TORCHINDUCTOR_CACHE_DIR")
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["TORCHINDUCTOR_CACHE_DIR"] = tmp  # every compilation timed from a cold cache
        try:
            for batch, full in LOOP_CASES:
                steps = bench.steps(full, least=5)
                out[(batch, steps)] = _loop_row(bench, reference, batch, steps)
        finally:
            if previous is None:
                os.environ.pop("TORCHINDUCTOR_CACHE_DIR", None)
            else:
                os.environ["TORCHINDUCTOR_CACHE_DIR"] = previous
    return out


def _loop_row(
    bench, reference: ModuleType, batch: int, steps: int
) -> dict[str, tuple[float, float]]:
    """One case of :func:`loop_times`."""
    exp = with_steps(bench.paper(batch, False), steps)
    # medians of three runs where one is short (traced, compiled); an eager run of 6000 steps from Python takes 10-20 s
    row = {"eager": time_ours(bench, exp, steps, 1)}
    forget_packages()  # what this process compiled before (the table's rows) would otherwise serve the first call
    row["compiled"] = time_ours(bench, bench.paper(batch, True), steps, 3)
    row["traced"] = time_ours(
        bench, exp.replace(settings=dataclasses.replace(exp.settings, trace=True)), steps, 3
    )
    model = reference.NumpyDRCC(exp.field.topology.adjacency_np, exp.field.topology.pinning_np)
    x, W = exp.x_init.cpu().numpy(), exp.params_init.cpu().numpy()
    row["numpy"] = median_and_first(lambda: model.run(x, W, steps, exp.settings.dt), 3)
    if jax_port.available():
        row["jax"] = median_and_first(
            jax_port.runner(exp, steps), 3
        )  # on one core, as every other column
        if (
            batch == LOOP_CASES[-1][0]
        ):  # the only case XLA spreads over the cores here (docs/performance.md)
            try:
                row["jax, both cores"] = jax_port.both_cores(exp, steps, 3)
            except RuntimeError as exc:  # a comparison figure: the page goes on without it
                print(f"loop B = {batch}: {exc}", flush=True)
    print(
        f"loop B = {batch}, {steps} steps: "
        + ", ".join(f"{k} {v[0]:.3g} s (+{v[1]:.1f})" for k, v in row.items()),
        flush=True,
    )
    return row


def section(bench, reference: ModuleType, gap: float | None) -> list[str]:
    """The section's markdown lines and the targets of the issue "Time to first result"."""
    quick = bench.quick
    proc = process_times(quick)
    loops = loop_times(bench, reference)
    has_jax = all("jax" in row for row in loops.values())
    both = list(loops.values())[-1].get(
        "jax, both cores"
    )  # the largest batch's, where it was measured
    lines = [
        HEADING,
        "",
        f"`drcc-train` at its defaults{' (sim.t_final=3: --quick)' if quick else ''}, a fresh process each, "
        "process start to `results.json` (to the process's exit, figures and TensorBoard written, except where "
        "the figures are drawn in the background, as at a terminal; the median of three runs, a cold one with "
        "its own empty cache each, except the one compiled cold run):",
        "",
        "| case | to results.json (s) | to exit (s) |",
        "|---|---|---|",
        *[f"| {name} | {a:.1f} | {b:.1f} |" for name, (a, b) in proc.items()],
        "",
        "The loop alone (one process, one thread, float64; *+s* = the first call's extra time: compilation):",
        "",
        "| case | ours eager, from Python | ours eager, traced | ours sim.compile | numpy | JAX, one core |",
        "|---|---|---|---|---|---|",
    ]
    for (batch, steps), row in loops.items():
        cells = [
            f"{row[k][0]:.3g} s" + (f" (+{row[k][1]:.1f} s)" if k in ("traced", "compiled") else "")
            for k in ("eager", "traced", "compiled", "numpy")
        ]
        jax_cell = (
            f"{row['jax'][0]:.3g} s (+{row['jax'][1]:.1f} s)" if "jax" in row else "not installed"
        )
        lines.append(f"| B = {batch}, {steps} steps | " + " | ".join(cells) + f" | {jax_cell} |")
    lines.append("")
    if has_jax and gap is not None:
        lines += [
            f"The JAX port (`benchmarks/jax_port.py`, `jax.jit` over a `lax.fori_loop` of RK4 steps) agrees "
            f"with our weights to {gap:.1e} after 100 steps. It runs on one core, as every column: left alone, "
            "XLA spreads the largest batch over both of this machine's cores"
            + (f" (B = {LOOP_CASES[-1][0]}: {both[0]:.3g} s)" if both else "")
            + ".",
            "",
        ]
    elif not has_jax:
        lines += ['JAX column: `pip install -e ".[bench]"` installs JAX for it.', ""]
    if quick:
        return lines
    (b1, s1), (_, _), (big, sbig) = LOOP_CASES
    one, huge = loops[(b1, s1)], loops[(big, sbig)]
    rate = {k: big * 3 * sbig / v[0] for k, v in huge.items()}
    warm = proc["compiled, warm cache"][0]
    lines += [
        'Targets of "Time to first result" (figures of this run). A target in seconds is also read against this run\'s '
        "numpy or JAX loop: the multiple of it that the target was when it was set, this machine's speed having varied "
        "up to 4× between days since:",
        "",
        _verdict(
            "`drcc-train` defaults to results.json on a warm cache ≤ 4 s",
            min(warm, proc["auto, warm cache"][0]),
            4.0,
            "{:.1f} s",
        ),
        _verdict(
            "`drcc-train` defaults, warm, at a terminal: process exit ≤ 1 s after results.json",
            _after(proc["auto, warm cache, figures in the background"]),
            1.0,
            "{:.1f} s",
        ),
        _verdict(
            f"compiled loop at B = 1, {s1} steps ≤ 0.05 s", one["compiled"][0], 0.05, "{:.3f} s"
        ),
        *([relative(one["compiled"][0], one["jax"][0], 0.05, "jax")] if has_jax else []),
        _verdict("first compile ≤ 10 s", one["compiled"][1], 10.0, "{:.1f} s"),
        *([relative(one["compiled"][1], one["jax"][1], 10.0, "jax first call")] if has_jax else []),
        _verdict(
            f"eager loop at B = 1, {s1} steps ≤ 4 s (`sim.compile=false`, its steps replayed from their trace: "
            "`sim.trace`'s default)",
            one["traced"][0],
            4.0,
            "{:.2f} s",
        ),
        relative(one["traced"][0], one["numpy"][0], 4.0, "numpy"),
        f"  - every step from Python (`sim.trace=false`, for a debugger inside a component): {one['eager'][0]:.2f} s, "
        f"{one['eager'][0] / one['numpy'][0]:.2f}× this run's numpy loop.",
        _verdict(
            f"B = {big} compiled ≥ 7.5× numpy",
            rate["compiled"] / rate["numpy"],
            7.5,
            "{:.2f}×",
            above=True,
        ),
    ]
    if has_jax:
        lines.append(
            _verdict(
                f"B = {big} compiled ≥ 4× JAX (on one core, as ours)",
                rate["compiled"] / rate["jax"],
                4.0,
                "{:.2f}×",
                above=True,
            )
        )
        if both:
            lines.append(
                f"  - JAX as it runs by default, on both cores ({both[0]:.3g} s), against ours on one thread: "
                f"{both[0] / huge['compiled'][0]:.2f}×."
            )
    return lines + [""]


def relative(seconds: float, reference_s: float, bound_s: float, reference: str) -> str:
    """A target of ``bound_s`` seconds read against this run's ``reference`` loop (a key of :data:`FILED`), which
    took ``reference_s``: met where ``seconds`` is at most the multiple of the reference that ``bound_s`` was when
    the target was set. A sub-item of the target's line."""
    ratio, goal = seconds / reference_s, bound_s / FILED[reference]
    return (
        f"  - against this run's {reference} ({reference_s:.3g} s): {ratio:.2f}× it; the target was "
        f"{goal:.2f}× ({bound_s:g} s when it took {FILED[reference]:g} s) — "
        f"{'**met**' if ratio <= goal else '**not met**'}."
    )


def _verdict(goal: str, value: float, bound: float, form: str, above: bool = False) -> str:
    ok = value >= bound if above else value <= bound
    return f"- {goal}: {form.format(value)} — {'**met**' if ok else '**not met**'}."


def replace_section(text: str, lines: list[str]) -> str:
    """``docs/performance.md``'s text with its time-to-result section replaced by ``lines`` (appended where it
    has none), so that ``--time-to-result-only`` regenerates that section alone."""
    new = "\n".join(lines).rstrip("\n") + "\n\n"
    start = text.find(HEADING)
    if start < 0:
        return text.rstrip("\n") + "\n\n" + new
    end = text.find(NEXT, start)
    return text[:start] + new + (text[end:] if end >= 0 else "")
