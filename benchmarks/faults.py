"""Runs that survive (issue 36's acceptance): a SIGKILL at any moment of a run, and a SIGTERM in every phase.

    python benchmarks/faults.py [--quick] [--only kill|term] [--keep DIR]   (from the repository root)

1. **SIGKILL loop.** A short run (``logger=none sim.t_final=4 checkpoint.every=0.5``, eager, and the same with
   ``sim.compile=true``; a batch of 512 for kills inside large writes) is killed at points chosen by its
   progress, not by wall time only: right after the process starts, once ``status.json`` is claimed, once the
   status says ``running`` at simulated time ``t ≥ k · 0.5``, while a temporary file of a checkpoint write
   (``results.json``, a trajectory chunk, ``checkpoint.pt``, ``status.json``) exists, right after a chunk's
   rename, once the final ``results.json`` is written (the run's end: baselines, figures), while the figures
   are written, and at random wall offsets; compiled runs also inside a cold compile (an empty
   ``TORCHINDUCTOR_CACHE_DIR``) and while a warm cache loads. Each killed folder is finished by the same
   command with ``resume=auto`` and compared with the uninterrupted run of its mode: every trajectory array,
   every number of ``results.json`` and every tensor of ``checkpoint.pt`` within 1e-9 (absolute), ``t``
   strictly increasing, status ``complete``.
2. **SIGTERM.** Seconds from the signal to the process's exit, its exit status and ``status.json`` afterwards:
   during a cold compile, while a long eager run steps, while a large batch (``batch.size=4096``) writes a
   periodic checkpoint (its trajectory chunk, its ``checkpoint.pt``) and while it writes its end (the last
   chunk, the figures); then ``resume=auto`` finishes the folder, compared with the uninterrupted run. A
   process still alive 30 s after the signal gets SIGABRT, and Python's faulthandler (``PYTHONFAULTHANDLER``)
   prints where it was.

Prints one table per part and a one-line verdict; exits 1 if any case fails. Timings depend on the machine and
on what else runs on it. ``--quick`` runs a subset with shorter runs (a cold compile is part of both).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(
    0, str(ROOT)
)  # the package of this checkout, run as a script or as benchmarks.faults

from drcc_torch.workflow.io import read_trajectory  # noqa: E402

__all__ = [
    "Mode",
    "Point",
    "KillRow",
    "TermRow",
    "compare",
    "kill_points",
    "kill_case",
    "term_case",
    "main",
]

#: the tolerance of the comparison with the uninterrupted run (absolute, on every number)
TOL = 1e-9
#: the most seconds from SIGTERM to exit that the acceptance allows
TERM_LIMIT_S = 5.0
#: a process still alive this long after SIGTERM gets SIGABRT (faulthandler prints its stack)
TERM_GIVE_UP_S = 30.0
#: the kills the full loop must land (issue 36: at least 30 points)
MIN_KILLS = 30
#: the most ``resume=auto`` runs a killed folder gets to finish
RESUME_TRIES = 3

_CHUNK = re.compile(r"[0-9]{6,}\.npz")
_TMP = re.compile(r"\..+\.tmp")


@dataclass
class Mode:
    """A run the kills are looped over: its overrides and whether it compiles (which decides its caches)."""

    name: str
    overrides: list[str]
    compiled: bool = False
    t_final: float = 4.0


@dataclass
class Point:
    """Where a kill lands: ``ready(watch)`` is polled until true (``spin``: without sleeping, for writes that
    last milliseconds), then the signal goes; ``cold``: the killed run starts with an empty compile cache."""

    label: str
    ready: Callable[["Watch"], bool]
    spin: bool = False
    cold: bool = False


class Watch:
    """What a kill point looks at while the run goes: the run folder, the process and its start."""

    def __init__(self, out: Path, proc: subprocess.Popen, started: float) -> None:
        self.out, self.proc, self.started = out, proc, started
        self.seen: set[str] = set()  # temporary files seen so far (names relative to the folder)
        self.since: float | None = None  # when a point's first condition held (a delay after it)

    def elapsed(self) -> float:
        return time.monotonic() - self.started

    def names(self) -> list[str]:
        """The folder's entries and its trajectory folder's (as ``trajectory/NAME``)."""
        try:
            top = os.listdir(self.out)
        except OSError:
            return []
        try:
            chunks = os.listdir(self.out / "trajectory")
        except OSError:
            chunks = []
        return top + [f"trajectory/{n}" for n in chunks]

    def status(self) -> dict | None:
        try:
            return json.loads((self.out / "status.json").read_text())
        except (OSError, ValueError):
            return None


# ---- kill points -----------------------------------------------------------------------------------------


def at_once() -> Point:
    return Point("at start", lambda w: True)


def after_s(seconds: float, label: str | None = None) -> Point:
    return Point(label or f"wall {seconds:.1f} s", lambda w: w.elapsed() >= seconds)


def claimed() -> Point:
    return Point("status.json claimed", lambda w: (w.out / "status.json").exists(), spin=True)


def running(after: float | None, delay: float = 0.0, cold: bool = False, label: str = "") -> Point:
    """Once the status says ``running`` (at simulated ``t ≥ after``; ``None``: any), ``delay`` seconds later."""

    def ready(w: Watch) -> bool:
        if w.since is None:
            s = w.status()
            if (
                s is not None
                and s.get("status") == "running"
                and (after is None or (s.get("t") or 0.0) >= after - 1e-9)
            ):
                w.since = time.monotonic()
        return w.since is not None and time.monotonic() - w.since >= delay

    name = label or ("running" if after is None else f"running at t ≥ {after:g}")
    return Point(name + (f" + {delay:g} s" if delay else ""), ready, cold=cold)


def writing(pattern: str, nth: int = 1, label: str = "") -> Point:
    """While the ``nth`` temporary file whose name matches ``pattern`` exists (a write in progress)."""
    rx = re.compile(pattern)

    def ready(w: Watch) -> bool:
        now = [n for n in w.names() if _TMP.fullmatch(n.rsplit("/", 1)[-1]) and rx.search(n)]
        fresh = [n for n in now if n not in w.seen]
        w.seen.update(now)
        return bool(fresh) and len(w.seen) >= nth

    return Point(label or f"writing {pattern} #{nth}", ready, spin=True)


def chunks(n: int) -> Point:
    """Right after the ``n``-th trajectory chunk's rename (before the checkpoint's)."""

    def ready(w: Watch) -> bool:
        return sum(1 for m in w.names() if _CHUNK.fullmatch(m.rsplit("/", 1)[-1])) >= n

    return Point(f"chunk {n} renamed", ready, spin=True)


def final_results(t_final: float) -> Point:
    """Once ``results.json`` holds the run's end (the run then writes its trajectory, checkpoint, figures)."""

    def ready(w: Watch) -> bool:
        try:
            return json.loads((w.out / "results.json").read_text())["t_final"] >= t_final - 1e-9
        except (OSError, ValueError, KeyError, TypeError):
            return False

    return Point("final results.json", ready, spin=True)


def figures(first: bool = False) -> Point:
    """Once the status says the figures are being written (``first``: once the first figure is)."""

    def ready(w: Watch) -> bool:
        if first:
            try:
                return any(n.endswith(".png") for n in os.listdir(w.out / "figures"))
            except OSError:
                return False
        s = w.status()
        return s is not None and s.get("reason") == "writing figures"

    return Point("first figure written" if first else "writing figures", ready, spin=True)


def kill_points(mode: Mode, quick: bool, wall: float, rng: random.Random) -> list[Point]:
    """The kill points of ``mode`` (``wall``: its uninterrupted run's seconds, for the random offsets)."""
    T = mode.t_final
    if mode.name == "batch":
        points = [
            writing(r"^trajectory/", 1, "writing chunk 1"),
            writing(r"^\.checkpoint\.pt", 2, "writing checkpoint.pt #2"),
            chunks(3),
            writing(r"^\.results\.json", 3, "writing results.json #3"),
            writing(r"^trajectory/\.000003", 1, "writing the last chunk"),
        ]
        return points[:2] if quick else points
    if mode.compiled:
        points = [
            running(None, 3.0, cold=True, label="cold compile: running"),
            running(None, label="running (warm cache loads)"),
            writing(r"^\.checkpoint\.pt", 1, "writing checkpoint.pt #1"),
        ]
        if quick:
            return points
        points += [
            running(None, 15.0, cold=True, label="cold compile: running"),
            running(None, 40.0, cold=True, label="cold compile: running"),
            at_once(),
            claimed(),
            writing(r"^trajectory/", 1, "writing chunk 1"),
            chunks(1),
            final_results(T),
            figures(),
            figures(first=True),
        ]
        points += [after_s(rng.uniform(0.0, wall)) for _ in range(3)]
        return points
    points = [
        claimed(),
        running(1.5),
        writing(r"^trajectory/", 3, "writing chunk 3"),
        chunks(4),
        final_results(T),
        after_s(rng.uniform(0.0, wall)),
    ]
    if quick:
        return points
    points += [at_once(), after_s(1.0, "wall 1.0 s (imports)"), running(None)]
    points += [running(k * 0.5) for k in (1, 2, 4, 5, 6, 7)]
    points += [
        writing(r"^\.results\.json", 2, "writing results.json #2"),
        writing(r"^\.stats\.json", 4, "writing stats.json #4"),
        writing(r"^trajectory/", 6, "writing chunk 6"),
        writing(r"^\.checkpoint\.pt", 5, "writing checkpoint.pt #5"),
        writing(r"^\.status\.json", 3, "writing status.json #3"),
        chunks(2),
        chunks(7),
        figures(),
        figures(first=True),
    ]
    points += [after_s(rng.uniform(0.0, wall)) for _ in range(5)]
    return points


# ---- comparison ------------------------------------------------------------------------------------------


def _diff(a: np.ndarray, b: np.ndarray, name: str, problems: list[str]) -> float:
    """The largest absolute difference of two arrays (NaN and ±inf where both have them: equal)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        problems.append(f"{name}: shape {b.shape} != {a.shape}")
        return math.inf
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    if same.all():
        return 0.0
    d = np.abs(a - b)
    d[same] = 0.0
    d = np.where(np.isnan(d), math.inf, d)
    worst = float(d.max())
    if worst > TOL:
        problems.append(f"{name}: |Δ| = {worst:.3g}")
    return worst


def _numbers(x: object) -> bool:
    return isinstance(x, (int, float)) or x is None


def _numeric(x: object) -> bool:
    """A number, ``None`` (JSON's null: NaN) or a (nested) list of them."""
    return _numbers(x) or (isinstance(x, (list, tuple)) and all(_numeric(v) for v in x))


def _tree(a: object, b: object, name: str, problems: list[str]) -> float:
    """:func:`_diff` over two nested structures (dicts, lists of numbers, tensors, scalars, strings)."""
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            problems.append(f"{name}: keys {sorted(set(a) ^ set(b))} differ")
        return max(
            (_tree(a[k], b[k], f"{name}.{k}", problems) for k in a.keys() & b.keys()), default=0.0
        )
    if isinstance(a, torch.Tensor) and isinstance(b, torch.Tensor):
        return _diff(a.double().numpy(), b.double().numpy(), name, problems)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        if _numeric(a) and _numeric(b):
            try:
                return _diff(np.array(a, dtype=float), np.array(b, dtype=float), name, problems)
            except ValueError:  # ragged: element by element
                pass
        if len(a) != len(b):
            problems.append(f"{name}: length {len(b)} != {len(a)}")
            return math.inf
        return max(
            (_tree(x, y, f"{name}[{i}]", problems) for i, (x, y) in enumerate(zip(a, b))),
            default=0.0,
        )
    if _numbers(a) and _numbers(b):
        return _diff(np.array(a, dtype=float), np.array(b, dtype=float), name, problems)
    if a != b:
        problems.append(f"{name}: {b!r} != {a!r}")
        return math.inf
    return 0.0


def compare(reference: Path, run: Path) -> tuple[float, list[str]]:
    """The largest absolute difference between ``run`` and the uninterrupted ``reference`` over the trajectory,
    ``results.json`` and ``checkpoint.pt`` (its tensors and numbers; not its config), and what differs (also a
    status other than ``complete`` and a ``t`` that does not increase strictly)."""
    problems: list[str] = []
    try:
        status = json.loads((run / "status.json").read_text())["status"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        return math.inf, [f"status.json: {type(exc).__name__}"]
    if status != "complete":
        problems.append(f"status {status}")
    worst = 0.0
    try:
        ta, tb = read_trajectory(reference), read_trajectory(run)
        if not np.all(np.diff(tb["t"]) > 0):
            problems.append("t not strictly increasing")
        if ta.keys() != tb.keys():
            problems.append(f"trajectory keys {sorted(set(ta) ^ set(tb))} differ")
        for k in ta.keys() & tb.keys():
            worst = max(worst, _diff(ta[k], tb[k], f"trajectory.{k}", problems))
        ra, rb = (json.loads((p / "results.json").read_text()) for p in (reference, run))
        worst = max(worst, _tree(ra, rb, "results", problems))
        ca, cb = (
            torch.load(p / "checkpoint.pt", weights_only=True, map_location="cpu")
            for p in (reference, run)
        )
        for c in (ca, cb):
            c.pop("config", None)
        worst = max(worst, _tree(ca, cb, "checkpoint", problems))
    except (
        Exception
    ) as exc:  # a folder that cannot be read is a failed case, not a crash of the check
        problems.append(f"{type(exc).__name__}: {exc}"[:300])
        worst = math.inf
    return worst, problems


# ---- running ---------------------------------------------------------------------------------------------


def _cmd(out: Path, overrides: list[str]) -> list[str]:
    return [
        sys.executable,
        str(ROOT / "scripts" / "train.py"),
        f"hydra.run.dir={out}",
        "progress=false",
        *overrides,
    ]


def _env(cache: Path) -> dict[str, str]:
    return {
        **os.environ,
        "TORCHINDUCTOR_CACHE_DIR": str(cache),
        "PYTHONFAULTHANDLER": "1",
        "PYTHONPATH": os.pathsep.join(
            p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p
        ),
    }


def _start(out: Path, overrides: list[str], cache: Path, log: Path) -> subprocess.Popen:
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "ab") as f:
        return subprocess.Popen(
            _cmd(out, overrides), cwd=ROOT, env=_env(cache), stdout=f, stderr=subprocess.STDOUT
        )


def run_to_end(out: Path, overrides: list[str], cache: Path, log: Path) -> tuple[int, float]:
    """Runs to its end; the exit status and the seconds it took."""
    began = time.monotonic()
    proc = _start(out, overrides, cache, log)
    return proc.wait(), time.monotonic() - began


def _resume(out: Path, overrides: list[str], cache: Path, log: Path) -> tuple[list[int], float]:
    """``resume=auto`` in ``out`` until it exits 0 (at most :data:`RESUME_TRIES` runs): exit statuses, seconds."""
    codes, seconds = [], 0.0
    for _ in range(RESUME_TRIES):
        code, took = run_to_end(out, ["resume=auto", *overrides], cache, log)
        codes.append(code)
        seconds += took
        if code == 0:
            break
    return codes, seconds


def _wait_for(point: Point, watch: Watch, limit: float = 900.0) -> bool:
    """Polls ``point`` while the run lives; whether it became ready."""
    while watch.proc.poll() is None and watch.elapsed() < limit:
        if point.ready(watch):
            return True
        if not point.spin:
            time.sleep(0.005)
    return False


def _found(out: Path) -> tuple[str, str, list[str]]:
    """What a killed run left: its status (``-``: no status.json, ``claimed``: an empty one), its time, its
    temporary files."""
    path = out / "status.json"
    if not path.exists():
        state, t = "-", "-"
    else:
        try:
            s = json.loads(path.read_text())
            state, t = s["status"], "-" if s.get("t") is None else f"{s['t']:g}"
        except (OSError, ValueError, KeyError):
            state, t = "claimed", "-"
    tmp = [
        str(p.relative_to(out))
        for folder in (out, out / "trajectory", out / "figures")
        if folder.is_dir()
        for p in folder.iterdir()
        if _TMP.fullmatch(p.name)
    ]
    return state, t, tmp


@dataclass
class KillRow:
    mode: str
    point: str
    killed: bool = False
    status: str = "-"
    t: str = "-"
    tmp: list[str] = field(default_factory=list)
    resume_codes: list[int] = field(default_factory=list)
    resume_s: float = 0.0
    diff: float = math.inf
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return bool(self.resume_codes) and self.resume_codes[-1] == 0 and not self.problems


def kill_case(
    mode: Mode, point: Point, reference: Path, out: Path, cache: Path, cold: Path, log: Path
) -> KillRow:
    """Starts ``mode``'s run in ``out``, SIGKILLs it at ``point``, finishes it with ``resume=auto`` (the
    shared ``cache``) and compares it with ``reference``."""
    row = KillRow(mode.name, point.label)
    began = time.monotonic()
    proc = _start(out, mode.overrides, cold if point.cold else cache, log)
    watch = Watch(out, proc, began)
    if _wait_for(point, watch) and proc.poll() is None:
        proc.send_signal(signal.SIGKILL)
        row.killed = True
    proc.wait()
    row.status, row.t, row.tmp = _found(out)
    row.resume_codes, row.resume_s = _resume(out, mode.overrides, cache, log)
    if row.resume_codes[-1] != 0:
        row.problems.append(f"resume=auto exits {row.resume_codes} ({log})")
        return row
    row.diff, problems = compare(reference, out)
    row.problems += problems
    return row


@dataclass
class TermRow:
    phase: str
    sent: bool = False
    seconds: float = math.nan
    code: int | None = None
    status: str = "-"
    t: str = "-"
    reason: str = ""
    resume_codes: list[int] = field(default_factory=list)
    resume_s: float = 0.0
    diff: float = math.nan
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


#: exit statuses a SIGTERM may end a run with: 143 (``interrupted``, its checkpoint written), -15 (the default
#: action, where the run had passed its loop: its end is written from the last checkpoint), 0 (it had finished)
TERM_CODES = (128 + signal.SIGTERM, -signal.SIGTERM, 0)


def term_case(
    phase: str,
    overrides: list[str],
    point: Point,
    reference: Path | None,
    out: Path,
    cache: Path,
    cold: Path,
    log: Path,
) -> TermRow:
    """Starts the run, sends SIGTERM at ``point``, times its exit, finishes it with ``resume=auto`` and compares
    it with ``reference`` (``None``: not compared)."""
    row = TermRow(phase)
    began = time.monotonic()
    proc = _start(out, overrides, cold if point.cold else cache, log)
    watch = Watch(out, proc, began)
    if _wait_for(point, watch) and proc.poll() is None:
        sent = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        row.sent = True
        try:
            proc.wait(timeout=TERM_GIVE_UP_S)
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGABRT)  # faulthandler prints the stack to the log
            proc.wait()
            row.problems.append(f"alive {TERM_GIVE_UP_S:g} s after SIGTERM: stack in {log}")
        row.seconds = time.monotonic() - sent
    else:
        row.problems.append("the run ended before the point: no signal sent")
    row.code = proc.wait()
    if row.sent and row.seconds > TERM_LIMIT_S:
        row.problems.append(f"{row.seconds:.1f} s from SIGTERM to exit")
    if row.code not in TERM_CODES:
        row.problems.append(f"exit status {row.code}")
    try:
        s = json.loads((out / "status.json").read_text())
        row.status, row.reason = s["status"], s.get("reason") or ""
        row.t = "-" if s.get("t") is None else f"{s['t']:g}"
    except (OSError, ValueError, KeyError):
        row.status = "unreadable"
    if row.code == 128 + signal.SIGTERM and row.status != "interrupted":
        row.problems.append(f"exit 143 with status {row.status}")
    if b"Traceback" in log.read_bytes():
        row.problems.append(f"a traceback in {log}")
    row.resume_codes, row.resume_s = _resume(out, overrides, cache, log)
    if row.resume_codes[-1] != 0:
        row.problems.append(f"resume=auto exits {row.resume_codes} ({log})")
    elif reference is not None:
        row.diff, problems = compare(reference, out)
        row.problems += problems
    return row


# ---- the report ------------------------------------------------------------------------------------------


def _fmt_diff(d: float) -> str:
    return "-" if math.isnan(d) else ("inf" if math.isinf(d) else f"{d:.1e}")


def _written(tmp: str) -> str:
    """The file a temporary file was to become (``trajectory/.000003.npz.k2j4x9q1.tmp``: ``trajectory/000003.npz``)."""
    folder, _, name = tmp.rpartition("/")
    name = re.sub(r"^\.(.+)\.[^.]+\.tmp$", r"\1", name)
    return f"{folder}/{name}" if folder else name


def _kill_table(rows: list[KillRow], first: int = 1) -> list[str]:
    head = (
        f"{'#':>3}  {'mode':<9} {'kill point':<32} {'at kill':<24} {'being written':<22} "
        f"{'resume s':>9} {'max |Δ|':>8}  ok"
    )
    lines = [head, "-" * len(head)]
    for i, r in enumerate(rows, first):
        at = f"{r.status} t={r.t}" if r.killed else "not killed (ended first)"
        written = ", ".join(_written(t) for t in r.tmp) or "-"
        lines.append(
            f"{i:>3}  {r.mode:<9} {r.point:<32} {at:<24} {written[:22]:<22} {r.resume_s:>9.1f} "
            f"{_fmt_diff(r.diff):>8}  {'yes' if r.ok else 'NO: ' + '; '.join(r.problems)[:200]}"
        )
    return lines


def _term_table(rows: list[TermRow]) -> list[str]:
    head = (
        f"{'phase':<48} {'s to exit':>9} {'exit':>5}  {'status after':<36} {'resume s':>9} "
        f"{'max |Δ|':>8}  ok"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        after = f"{r.status} t={r.t}" + (
            f" ({r.reason})" if r.reason and not r.reason.startswith("SIGTERM") else ""
        )
        lines.append(
            f"{r.phase:<48} {r.seconds:>9.2f} {str(r.code):>5}  {after[:36]:<36} {r.resume_s:>9.1f} "
            f"{_fmt_diff(r.diff):>8}  {'yes' if r.ok else 'NO: ' + '; '.join(r.problems)[:200]}"
        )
    return lines


def _modes(quick: bool) -> list[Mode]:
    small = ["logger=none", "sim.t_final=4", "checkpoint.every=0.5"]
    return [
        Mode("eager", [*small, "sim.compile=false"]),
        Mode("compiled", [*small, "sim.compile=true"], compiled=True),
        Mode(
            "batch",
            [
                "logger=none",
                "sim.t_final=4",
                "checkpoint.every=1",
                "sim.compile=false",
                "batch.size=512",
                "init.state=[-1,1]",
            ],
        ),
    ]


def kill_loop(root: Path, quick: bool, say: Callable[[str], None]) -> tuple[list[KillRow], dict]:
    """Part 1: every mode's uninterrupted run, then its kill points; the rows and the reference folders."""
    rng = random.Random(36)
    rows: list[KillRow] = []
    refs: dict[str, tuple[Path, Path]] = {}
    for mode in _modes(quick):
        cache = (
            root / f"cache-{mode.name}"
        )  # shared by the mode's runs once the uninterrupted run filled it
        ref = root / mode.name / "uninterrupted"
        code, wall = run_to_end(ref, mode.overrides, cache, root / "logs" / f"{mode.name}-ref.log")
        if code != 0:
            raise SystemExit(f"the uninterrupted {mode.name} run failed: see {root / 'logs'}")
        say(f"{mode.name}: uninterrupted run {wall:.1f} s (its compile cache cold)")
        refs[mode.name] = (ref, cache)
        if mode.compiled:  # the wall offsets: as the kills' runs go, with the cache warm
            ref2 = root / mode.name / "uninterrupted-warm"
            code, wall = run_to_end(ref2, mode.overrides, cache, root / "logs" / "warm.log")
            say(f"{mode.name}: again with the cache warm {wall:.1f} s")
            shutil.rmtree(ref2, ignore_errors=True)
        for i, point in enumerate(kill_points(mode, quick, wall, rng)):
            out = root / mode.name / f"kill{i:02d}"
            cold = root / f"cold-{mode.name}-{i:02d}"
            log = root / "logs" / f"{mode.name}-kill{i:02d}.log"
            row = kill_case(mode, point, ref, out, cache, cold, log)
            rows.append(row)
            say(_kill_table([row], len(rows))[-1])
            shutil.rmtree(cold, ignore_errors=True)
            if row.ok:
                shutil.rmtree(out, ignore_errors=True)
    return rows, refs


def term_phases(root: Path, quick: bool, refs: dict, say: Callable[[str], None]) -> list[TermRow]:
    """Part 2: SIGTERM in each phase."""
    rows: list[TermRow] = []
    logs = root / "logs"
    small = ["logger=none", "sim.t_final=4", "checkpoint.every=0.5", "sim.compile=true"]
    if "compiled" in refs:
        ref, cache = refs["compiled"]
    else:
        ref, cache = None, root / "cache-compiled"
    # (a) a cold compile (an empty cache), finished with the shared one
    point = running(None, 3.0, cold=True, label="compile")
    rows.append(
        term_case(
            "compile (cold cache, 3 s after running)",
            small,
            point,
            ref,
            root / "term" / "compile",
            cache,
            root / "cold-term",
            logs / "term-compile.log",
        )
    )
    say(_term_table(rows[-1:])[-1])
    # (b) stepping: a long eager run
    t_long = 40 if quick else 200
    long = ["logger=none", f"sim.t_final={t_long}", "checkpoint.every=null", "sim.compile=false"]
    eager_cache = root / "cache-eager"
    full = root / "term" / "long-uninterrupted"
    code, _ = run_to_end(full, long, eager_cache, logs / "term-long-ref.log")
    rows.append(
        term_case(
            f"stepping (eager, t_final={t_long}, 3 s after running)",
            long,
            running(None, 3.0),
            full if code == 0 else None,
            root / "term" / "stepping",
            eager_cache,
            eager_cache,
            logs / "term-stepping.log",
        )
    )
    say(_term_table(rows[-1:])[-1])
    # (c) writing: a large batch
    B = 1024 if quick else 4096
    batch = [
        "logger=none",
        f"batch.size={B}",
        "init.state=[-1,1]",
        "sim.t_final=20",
        "checkpoint.every=5",
    ]
    full = root / "term" / "batch-uninterrupted"
    code, _ = run_to_end(full, batch, eager_cache, logs / "term-batch-ref.log")
    phases = [
        (f"writing chunk 2 (B={B})", writing(r"^trajectory/", 2)),
        (f"writing checkpoint.pt #1 (B={B})", writing(r"^\.checkpoint\.pt", 1)),
        (f"writing the last chunk (B={B})", writing(r"^trajectory/\.000003", 1)),
        (f"writing figures (B={B})", figures()),
    ]
    if quick:
        phases = [phases[0], phases[3]]
    for i, (phase, point) in enumerate(phases):
        rows.append(
            term_case(
                phase,
                batch,
                point,
                full if code == 0 else None,
                root / "term" / f"batch{i}",
                eager_cache,
                eager_cache,
                logs / f"term-batch{i}.log",
            )
        )
        say(_term_table(rows[-1:])[-1])
        if rows[-1].ok:
            shutil.rmtree(root / "term" / f"batch{i}", ignore_errors=True)
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a subset of the points, shorter runs")
    ap.add_argument("--only", choices=("kill", "term"), help="one part only")
    ap.add_argument(
        "--keep", type=Path, help="write the runs here and keep them (default: a temporary folder)"
    )
    args = ap.parse_args(argv)
    root = args.keep or Path(tempfile.mkdtemp(prefix="drcc-faults-"))
    root.mkdir(parents=True, exist_ok=True)

    def say(line: str) -> None:
        print(line, flush=True)

    began = time.monotonic()
    kills: list[KillRow] = []
    terms: list[TermRow] = []
    refs: dict = {}
    try:
        if args.only != "term":
            say("SIGKILL, then resume=auto, compared with the uninterrupted run (1e-9):")
            kills, refs = kill_loop(root, args.quick, say)
        if args.only != "kill":
            say("SIGTERM: seconds to exit, then resume=auto:")
            terms = term_phases(root, args.quick, refs, say)
    finally:
        if args.keep is None:
            shutil.rmtree(root, ignore_errors=True)
    if kills:
        say("")
        say(f"SIGKILL at {sum(r.killed for r in kills)} points:")
        for line in _kill_table(kills):
            say(line)
    if terms:
        say("")
        say("SIGTERM:")
        for line in _term_table(terms):
            say(line)
    failed = [r for r in kills if not r.ok] + [r for r in terms if not r.ok]
    landed = [r for r in kills if r.killed]
    in_write = sum(1 for r in landed if r.tmp)
    worst = max((r.diff for r in kills if r.ok), default=0.0)
    slowest = max((r.seconds for r in terms if r.sent), default=math.nan)
    parts = []
    if kills:
        parts.append(
            f"{len(landed)} SIGKILLs ({in_write} left a write's temporary file), "
            f"{sum(r.ok for r in kills)}/{len(kills)} resumed equal (max |Δ| {_fmt_diff(worst)})"
        )
    if terms:
        parts.append(
            f"SIGTERM in {len(terms)} phases, {sum(r.ok for r in terms)} ok, slowest exit {slowest:.2f} s"
        )
    few = kills and not args.quick and args.only is None and len(landed) < MIN_KILLS
    if few:
        parts.append(f"fewer than {MIN_KILLS} kills landed")
    verdict = "FAIL" if failed or few else "PASS"
    say(
        f"\n{verdict}: {'; '.join(parts)}; {time.monotonic() - began:.0f} s"
        + (f" (runs kept in {root})" if args.keep else "")
    )
    return 1 if failed or few else 0


if __name__ == "__main__":
    sys.exit(main())
