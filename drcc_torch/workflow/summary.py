"""One row per job of a Hydra multirun: its overrides, final metrics and divergence (``scripts/summarize.py``)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

__all__ = ["collect", "write_csv", "format_table"]

HIDDEN = {"progress", "logger", "torch_threads"}  # overrides that do not change the numbers
COLUMNS = (
    "tracking_error_final", "tracking_error_max_after_settle", "consensus_error_final",
    "iae", "control_energy", "hjb_residual_final",
)


def collect(sweep_dir: str | Path) -> list[dict]:
    """Reads every ``results.json`` below ``sweep_dir`` (one per job folder), sorted by folder name."""
    rows = []
    root = Path(sweep_dir)
    for res in sorted(root.rglob("results.json")):
        job = res.parent
        data = json.loads(res.read_text())
        ov_file = job / ".hydra" / "overrides.yaml"
        overrides = OmegaConf.to_container(OmegaConf.load(ov_file)) if ov_file.is_file() else []
        shown = [o for o in overrides if o.split("=", 1)[0].lstrip("+~") not in HIDDEN]
        row: dict = {"job": str(job.relative_to(root)) or ".", "overrides": " ".join(shown)}
        diverged = np.asarray(data["diverged"], dtype=bool)
        for key in COLUMNS:
            values = np.asarray(data["metrics"][key], dtype=float)
            ok = values[~diverged] if (~diverged).any() else values[:0]
            row[key] = float(ok.mean()) if ok.size else float("nan")
        row["diverged"] = int(diverged.sum())
        row["batch_size"] = int(data["batch_size"])
        rows.append(row)
    return rows


def write_csv(rows: list[dict], path: str | Path) -> Path:
    path = Path(path)
    fields = ["job", "overrides", *COLUMNS, "diverged", "batch_size"]
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        for row in rows:
            w.writerow(row)
    return path


def format_table(rows: list[dict]) -> str:
    """A fixed-width table: overrides, the mean final metrics over non-diverged elements, diverged count."""
    short = {"tracking_error_final": "track_final", "tracking_error_max_after_settle": "track_max_settle",
             "consensus_error_final": "consensus_final", "iae": "iae", "control_energy": "energy",
             "hjb_residual_final": "hjb_final"}
    width = max([len("overrides"), *(len(r["overrides"]) for r in rows)])
    head = f"{'overrides':<{width}}  " + "  ".join(f"{short[c]:>16}" for c in COLUMNS) + f"  {'diverged':>8}"
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r['overrides']:<{width}}  " + "  ".join(f"{r[c]:16.4e}" for c in COLUMNS) + f"  {r['diverged']:>4}/{r['batch_size']:<3}"
        )
    return "\n".join(lines)
