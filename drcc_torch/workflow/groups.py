"""A sweep's complete jobs grouped by some swept keys: mean, sample standard deviation and count of each final
metric over the other keys (``scripts/summarize.py DIR --group-by KEY ...``), e.g. over seeds."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from drcc_torch.workflow.summary import COLUMNS, override_values, write_csv

__all__ = ["group_rows", "format_groups", "write_groups_csv"]


def group_rows(rows: list[dict], keys: list[str]) -> list[dict]:
    """One row per value combination of ``keys`` among the complete rows (in first-seen order): the values,
    ``n`` and, for each of :data:`~drcc_torch.workflow.summary.COLUMNS`, ``{column}_mean`` and ``{column}_std``
    (the sample standard deviation, ``ddof = 1``; NaN for one job) over the jobs of the group whose value is
    a number (a job whose every element diverged has NaN, and is left out of that column). A key a job was
    not swept over reads as ``-``."""
    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        if row.get("status") != "complete":
            continue
        values = override_values(row["overrides"])
        groups.setdefault(tuple(values.get(k, "-") for k in keys), []).append(row)
    out = []
    for combo, members in groups.items():
        g: dict = {**dict(zip(keys, combo)), "n": len(members)}
        for column in COLUMNS:
            v = np.array([m[column] for m in members], dtype=float)
            v = v[~np.isnan(v)]
            g[f"{column}_mean"] = float(v.mean()) if v.size else math.nan
            g[f"{column}_std"] = float(v.std(ddof=1)) if v.size > 1 else math.nan
        out.append(g)
    return out


def format_groups(groups: list[dict], keys: list[str]) -> str:
    """A fixed-width table: the keys' values, ``n``, then ``mean ± std`` of each metric."""
    widths = [max(len(k), *(len(str(g[k])) for g in groups)) for k in keys]
    head = (
        "  ".join(f"{k:<{w}}" for k, w in zip(keys, widths))
        + f"  {'n':>3}  "
        + "  ".join(f"{c:>27}" for c in COLUMNS)
    )
    lines = [head, "-" * len(head)]
    for g in groups:
        cells = [f"{g[f'{c}_mean']:.4e} ± {g[f'{c}_std']:.2e}" for c in COLUMNS]
        lines.append(
            "  ".join(f"{str(g[k]):<{w}}" for k, w in zip(keys, widths))
            + f"  {g['n']:>3}  "
            + "  ".join(f"{cell:>27}" for cell in cells)
        )
    return "\n".join(lines)


def write_groups_csv(groups: list[dict], keys: list[str], path: str | Path) -> Path:
    """The groups as CSV (atomically): the keys, ``n``, each metric's mean and std."""
    return write_csv(
        groups, path, [*keys, "n", *(f"{c}_{s}" for c in COLUMNS for s in ("mean", "std"))]
    )
