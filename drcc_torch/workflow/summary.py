"""One row per job of a Hydra multirun: its overrides, status, final metrics and divergence (``scripts/summarize.py``).

A *job folder* is any folder below the sweep folder (or the sweep folder itself) that holds ``.hydra/``
(Hydra creates it first, for every job), ``results.json`` or ``status.json``. A folder whose only marker
is ``multirun.yaml`` -- the sweep root -- is not a job, nor is one whose ``.hydra/`` holds only
``multirun.yaml``.

Each row's ``status`` is one of:

``complete``
    ``results.json`` is readable and has what the summary needs, and ``status.json`` says ``complete``
    or is absent (folders written before ``status.json`` existed).
``running`` / ``interrupted`` / ``failed``
    what ``status.json`` says; ``reason`` is its ``reason`` (or, where that is null, the simulated time
    reached). An interrupted job whose ``results.json`` is readable carries its partial metrics. An empty
    ``status.json`` (training creates it empty to claim the folder, then writes it) reads as ``running``.
``incomplete``
    neither ``results.json`` nor ``status.json`` (e.g. Hydra made the folder, then the job died or has not
    started writing); ``reason`` is ``"no results.json"``.
``corrupt``
    ``results.json`` (or ``status.json``, or ``.hydra/overrides.yaml``) unreadable, not valid JSON, missing
    keys or of inconsistent shapes, or ``status.json`` says complete with no ``results.json``; ``reason``
    names the file and what was wrong, e.g. ``"results.json: invalid JSON at line 3 column 1 (...)"``.

One bad job never stops the summary: it becomes a row with its status and reason.
"""

from __future__ import annotations

import csv
import json
import os
import re
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from drcc_torch.workflow.io import SMALL_FILE_BYTES, RunFolderError, regular_file, write_atomic

__all__ = [
    "collect",
    "write_csv",
    "format_table",
    "problems",
    "override_values",
    "swept_keys",
    "STATUSES",
    "GROUPS",
]

#: overrides that do not change the numbers
HIDDEN = {"progress", "logger", "torch_threads", "optimized_metric"}
COLUMNS = (
    "tracking_error_final",
    "tracking_error_max_after_settle",
    "consensus_error_final",
    "iae",
    "control_energy",
    "hjb_residual_final",
)
STATUSES = ("complete", "running", "interrupted", "failed", "incomplete", "corrupt")
_RUN_STATUSES = ("running", "complete", "interrupted", "failed")  # what status.json may say
_MARKERS = ("results.json", "status.json")
#: the folder of a sweep under which the batched launcher's group jobs keep their own Hydra folders and logs
#: (``hydra.launcher.groups_on``); not jobs of the sweep
GROUPS = ".groups"


class _Bad(Exception):
    """What is wrong with one file of a job folder; its message is the row's ``reason``."""


def _read_json(path: Path):
    """The parsed content of ``path``; raises ``_Bad`` naming the file and the fault."""
    name = path.name
    try:
        regular_file(path, SMALL_FILE_BYTES)
    except RunFolderError as e:
        raise _Bad(f"{name}: {e.message}") from None
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise _Bad(f"{name}: not UTF-8 text") from None
    except OSError as e:
        raise _Bad(f"{name}: unreadable ({e.strerror or e})") from None
    if not text.strip():
        raise _Bad(f"{name}: empty file")
    try:
        return json.loads(text)  # bare NaN / Infinity are accepted, as json.dumps writes them
    except json.JSONDecodeError as e:
        raise _Bad(f"{name}: invalid JSON at line {e.lineno} column {e.colno} ({e.msg})") from None
    except RecursionError:
        raise _Bad(f"{name}: nested too deeply to read") from None


def _read_status(path: Path) -> dict:
    data = _read_json(path)
    if not isinstance(data, dict):
        raise _Bad("status.json: not a JSON object")
    status = data.get("status")
    if status not in _RUN_STATUSES:
        raise _Bad(f"status.json: unknown status {status!r}")
    for key in ("t", "t_final"):
        if data.get(key) is not None and not isinstance(data[key], (int, float)):
            raise _Bad(f"status.json: {key} is not a number")
    return data


def _read_results(path: Path) -> dict:
    """The summary columns of one ``results.json``: metric means over non-diverged elements (a null value,
    as results.json writes a non-finite number, counts as nan, so its mean is nan), diverged, batch_size."""
    data = _read_json(path)
    if not isinstance(data, dict):
        raise _Bad("results.json: not a JSON object")
    for key in ("batch_size", "diverged", "metrics"):
        if key not in data:
            raise _Bad(f"results.json: missing key {key!r}")
    if not isinstance(data["metrics"], dict):
        raise _Bad("results.json: 'metrics' is not an object")
    try:
        diverged = np.asarray(data["diverged"], dtype=bool)
        batch_size = int(data["batch_size"])
    except (TypeError, ValueError):
        raise _Bad("results.json: 'diverged' or 'batch_size' malformed") from None
    if diverged.ndim != 1 or diverged.size != batch_size:
        raise _Bad(
            f"results.json: 'diverged' has shape {diverged.shape}, batch_size is {batch_size}"
        )
    out: dict = {}
    for key in COLUMNS:
        if key not in data["metrics"]:
            raise _Bad(f"results.json: missing key 'metrics.{key}'")
        try:
            values = np.asarray(data["metrics"][key], dtype=float)  # None -> nan
        except (TypeError, ValueError):
            raise _Bad(
                f"results.json: metrics.{key} is not a (batch, agents) array of numbers"
            ) from None
        if values.ndim < 1 or values.shape[0] != batch_size:
            raise _Bad(
                f"results.json: metrics.{key} has shape {values.shape}, batch_size is {batch_size}"
            )
        ok = values[~diverged]
        out[key] = float(ok.mean()) if ok.size else float("nan")
    out["diverged"] = int(diverged.sum())
    out["batch_size"] = batch_size
    return out


def _read_overrides(job: Path) -> list[str]:
    ov_file = job / ".hydra" / "overrides.yaml"
    if not ov_file.is_file():
        return []
    try:
        overrides = OmegaConf.to_container(OmegaConf.load(ov_file))
    except Exception as e:  # noqa: BLE001 -- any YAML / OS error: the job is reported, not raised
        raise _Bad(f".hydra/overrides.yaml: unreadable ({type(e).__name__})") from None
    if not isinstance(overrides, list) or not all(isinstance(o, str) for o in overrides):
        raise _Bad(".hydra/overrides.yaml: not a list of override strings")
    return overrides


def _is_job(folder: Path, names: list[str]) -> bool:
    if any(m in names for m in _MARKERS):
        return True
    hydra = folder / ".hydra"
    if ".hydra" not in names or not hydra.is_dir():
        return False
    try:
        inside = set(os.listdir(hydra))
    except OSError:
        return True
    return not inside <= {"multirun.yaml"}  # a sweep root's own .hydra is not a job


def _job_folders(root: Path) -> list[Path]:
    jobs = []
    for here, dirs, files in os.walk(root):
        if _is_job(Path(here), [*files, *dirs]):
            jobs.append(Path(here))
        dirs[:] = [
            d for d in dirs if d not in (".hydra", GROUPS)
        ]  # Hydra's own folder, the batched groups' folders
    return sorted(jobs, key=lambda p: [_natural(part) for part in p.relative_to(root).parts])


def _natural(name: str) -> list:
    """A folder name's sort key with its digit runs as numbers: job ``10_…`` after ``9_…``."""
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name)]


def _progress(status: dict) -> str | None:
    t, t_final = status.get("t"), status.get("t_final")
    if t is None:
        return None
    return f"reached t={t:g}" + ("" if t_final is None else f" of {t_final:g}")


def _row(root: Path, job: Path) -> dict:
    rel = job.relative_to(root)
    row: dict = {"job": str(rel) if rel.parts else ".", "overrides": ""}
    try:
        row["overrides"] = " ".join(
            o for o in _read_overrides(job) if o.split("=", 1)[0].lstrip("+~") not in HIDDEN
        )
    except _Bad as e:
        return {**row, "status": "corrupt", "reason": str(e)}
    res_file, status_file = job / "results.json", job / "status.json"
    if status_file.is_file() and status_file.stat().st_size == 0:
        # training claims the folder by creating an empty status.json, then writes "running" into it
        return {
            **row,
            "status": "running",
            "reason": "status.json empty: the run has claimed the folder, no status yet",
        }
    if status_file.exists():
        try:
            status = _read_status(status_file)
        except _Bad as e:
            return {**row, "status": "corrupt", "reason": str(e)}
        state = status["status"]
        reason = status.get("reason")
        if reason is not None:
            reason = str(reason)
        elif state != "complete":
            reason = _progress(status)
    else:
        state, reason = (
            ("complete", None) if res_file.exists() else ("incomplete", "no results.json")
        )
    if state == "complete":
        if not res_file.exists():
            return {
                **row,
                "status": "corrupt",
                "reason": "no results.json (status.json says complete)",
            }
        try:
            return {**row, "status": "complete", "reason": reason, **_read_results(res_file)}
        except _Bad as e:
            return {**row, "status": "corrupt", "reason": str(e)}
    if (
        state == "interrupted" and res_file.exists()
    ):  # partial results: the rollout up to the interruption
        try:
            return {**row, "status": state, "reason": reason, **_read_results(res_file)}
        except _Bad as e:
            return {**row, "status": state, "reason": f"{reason}; {e}" if reason else str(e)}
    return {**row, "status": state, "reason": reason}


def collect(sweep_dir: str | Path) -> list[dict]:
    """One row per job folder below ``sweep_dir`` (see the module docstring), sorted by folder, the digits
    in names as numbers (a sweep's jobs ``0_…``, ``1_…``, …, ``10_…`` in order).

    Every row has ``job`` (the folder relative to ``sweep_dir``, ``"."`` for ``sweep_dir`` itself),
    ``overrides`` (the job's Hydra overrides, space-separated, without those in ``HIDDEN``), ``status``
    (one of ``STATUSES``) and ``reason`` (``None`` for a complete job unless status.json gave one).
    Complete jobs, and interrupted ones with a readable ``results.json``, also have the ``COLUMNS``
    (each the mean over the non-diverged batch elements and all agents; nan where all diverged or a value
    is null/NaN), ``diverged`` (how many batch elements diverged) and ``batch_size``. Never raises for
    one bad job.
    """
    root = Path(sweep_dir)
    return [_row(root, job) for job in _job_folders(root)]


def keys_without_effect(sweep_dir: str | Path, rows: list[dict]) -> list[str]:
    """The swept keys that changed nothing: wherever two complete jobs differ only in the key, their
    results (weights, metrics, divergence) are identical — e.g. ``seed`` over fixed initial states with
    ``B = 1``, where nothing is drawn. Keys never compared that way are not listed."""
    root, parsed = Path(sweep_dir), []
    for r in rows:
        if r.get("status") != "complete":
            continue
        try:
            res = json.loads((root / r["job"] / "results.json").read_text())
        except (OSError, ValueError, RecursionError):
            continue
        kv = override_values(r["overrides"])
        parsed.append(
            (
                kv,
                json.dumps(
                    [res.get(k) for k in ("critic_params", "metrics", "diverged")], sort_keys=True
                ),
            )
        )
    quiet = []
    for key in swept_keys(rows):
        groups: dict[tuple, dict] = {}
        for kv, res in parsed:
            rest = tuple(sorted((a, b) for a, b in kv.items() if a != key))
            groups.setdefault(rest, {})[kv.get(key)] = res
        compared = [g for g in groups.values() if len(g) > 1]
        if compared and all(len(set(g.values())) == 1 for g in compared):
            quiet.append(key)
    return quiet


def swept_keys(rows: list[dict]) -> list[str]:
    """The override keys whose values differ between the complete jobs (a key a job lacks counting as one more
    value), sorted."""
    values = [override_values(r["overrides"]) for r in rows if r.get("status") == "complete"]
    return sorted({k for kv in values for k in kv if len({other.get(k) for other in values}) > 1})


def no_effect_warning(key: str) -> str:
    """The line that says a swept key changed nothing."""
    hint = (
        (
            " (fixed initial states and no random uncertainty leave nothing to draw: sweep an init.state range "
            "such as init.state=[-1,1], or batch.size > 1 with one)"
        )
        if key == "seed"
        else ""
    )
    return f"warning: {key} changed nothing: the jobs that differ only in it have identical results{hint}"


def problems(rows: list[dict]) -> list[dict]:
    """The rows of jobs that are not ``complete`` (running, interrupted, failed, incomplete, corrupt).

    The CLI exits non-zero when this is not empty, so that a sweep with a failed job fails the command.
    """
    return [r for r in rows if r.get("status", "complete") != "complete"]


def override_values(overrides: str) -> dict[str, str]:
    """A row's ``overrides`` as a dict: ``"a=1 +b=x"`` -> ``{"a": "1", "b": "x"}`` (``+``/``~`` dropped)."""
    return dict(o.lstrip("+~").split("=", 1) for o in overrides.split() if "=" in o)


def write_csv(rows: list[dict], path: str | Path, fields: list[str] | None = None) -> Path:
    """All rows, complete or not, to ``path`` (atomically): by default job, overrides, the ``COLUMNS``,
    diverged, batch_size, status, reason. A missing or null cell is empty; nan is written ``nan``."""
    path = Path(path)
    fields = fields or ["job", "overrides", *COLUMNS, "diverged", "batch_size", "status", "reason"]

    def write(tmp: Path) -> None:
        with tmp.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields, restval="")
            w.writeheader()
            for row in rows:
                w.writerow({k: ("" if row.get(k) is None else row[k]) for k in fields})

    write_atomic(path, write)
    return path


def _one_line(text) -> str:
    return "-" if text is None else " ".join(str(text).split()) or "-"


def format_table(rows: list[dict]) -> str:
    """A fixed-width table of the complete jobs: overrides, the mean final metrics over non-diverged elements,
    diverged count; then, if any, one line per job that is not complete: folder, status, reason."""
    short = {
        "tracking_error_final": "track_final",
        "tracking_error_max_after_settle": "track_max_settle",
        "consensus_error_final": "consensus_final",
        "iae": "iae",
        "control_energy": "energy",
        "hjb_residual_final": "hjb_final",
    }
    done = [r for r in rows if r.get("status", "complete") == "complete"]
    width = max([len("overrides"), *(len(r["overrides"]) for r in done)])
    head = (
        f"{'overrides':<{width}}  "
        + "  ".join(f"{short[c]:>16}" for c in COLUMNS)
        + f"  {'diverged':>8}"
    )
    lines = [head, "-" * len(head)]
    for r in done:
        lines.append(
            f"{r['overrides']:<{width}}  "
            + "  ".join(f"{r[c]:16.4e}" for c in COLUMNS)
            + f"  {r['diverged']:>4}/{r['batch_size']:<3}"
        )
    bad = problems(rows)
    if bad:
        jw = max(len("job"), *(len(r["job"]) for r in bad))
        sw = max(len("status"), *(len(r["status"]) for r in bad))
        lines += [
            "",
            f"{len(bad)} of {len(rows)} jobs not complete:",
            f"{'job':<{jw}}  {'status':<{sw}}  reason",
        ]
        lines += [
            f"{r['job']:<{jw}}  {r['status']:<{sw}}  {_one_line(r.get('reason'))}" for r in bad
        ]
    return "\n".join(lines)
