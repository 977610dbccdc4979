"""A sweep's report, ``summary.md`` beside ``summary.csv`` (``scripts/summarize.py``): the jobs' table, the grouped
table where asked, and figures a person compares jobs with -- every job's tracking error over time in one
chart, and each final metric against each swept key's values."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from drcc_torch.workflow.groups import group_rows  # noqa: E402
from drcc_torch.workflow.io import RunFolderError, read_trajectory, write_atomic  # noqa: E402
from drcc_torch.workflow.style import save_figure, styled  # noqa: E402
from drcc_torch.workflow.summary import COLUMNS, override_values, swept_keys  # noqa: E402

__all__ = ["write_report", "tracking_overlay", "metrics_against", "worst_tracking_error"]

#: an overlay names every job in its legend up to this many jobs
LEGEND_UP_TO = 12


def worst_tracking_error(traj: dict) -> tuple[np.ndarray, np.ndarray]:
    """``(t, e)``: ``e(t)`` the worst follower's ``‖x_i − x_0‖``, averaged over the batch elements that stay finite."""
    x, x0 = np.asarray(traj["x"]), np.asarray(traj["x0"])
    worst = np.linalg.norm(x - x0[:, :, None, :], axis=-1).max(-1)  # (T, B)
    finite = np.isfinite(worst).all(0)
    return np.asarray(traj["t"]), worst[:, finite].mean(1) if finite.any() else np.full(
        len(worst), np.nan
    )


def tracking_overlay(curves: dict[str, tuple[np.ndarray, np.ndarray]]) -> Figure:
    """Every job's :func:`worst_tracking_error` in one log-scale chart (``label -> (t, e)``)."""
    fig, ax = plt.subplots(figsize=(8, 4.2))
    for label, (t, e) in curves.items():
        ax.plot(t, e, lw=1.0, label=label)
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("worst follower's $\\|x_i - x_0\\|$ (batch mean)")
    ax.set_title("Tracking error of every job")
    ax.grid(True, which="both")
    if 0 < len(curves) <= LEGEND_UP_TO:
        ax.legend(fontsize=6, loc="upper right")
    fig.tight_layout()
    return fig


def _numeric(values: Sequence[str]) -> bool:
    try:
        [float(v) for v in values]
    except ValueError:
        return False
    return True


def metrics_against(rows: Sequence[dict], key: str) -> Figure:
    """Each final metric (:data:`~drcc_torch.workflow.summary.COLUMNS`) of every complete job against its value
    of ``key``: the jobs as points, the mean per value as a line (a numeric key on a numeric axis, any other as
    categories)."""
    done = [
        r for r in rows if r.get("status") == "complete" and key in override_values(r["overrides"])
    ]
    raw = np.array([override_values(r["overrides"])[key] for r in done])
    numeric = _numeric(list(raw))
    levels = sorted(set(raw), key=float) if numeric else sorted(set(raw))
    where = {v: float(v) for v in levels} if numeric else {v: k for k, v in enumerate(levels)}
    fig, axes = plt.subplots(2, 3, figsize=(11, 5.6), squeeze=False)
    for ax, column in zip(axes.flat, COLUMNS):
        xs = np.array([where[v] for v in raw])
        ys = np.array([r[column] for r in done], dtype=float)
        ax.plot(xs, ys, "o", ms=3, alpha=0.5, color="C0")
        means = [
            ys[(raw == v) & np.isfinite(ys)].mean()
            if ((raw == v) & np.isfinite(ys)).any()
            else np.nan
            for v in levels
        ]
        ax.plot([where[v] for v in levels], means, "-", color="C1", lw=1.2, label="mean")
        if not numeric:
            ax.set_xticks(range(len(levels)), levels, rotation=20, fontsize=7)
        if not np.isfinite(ys).any():
            ax.text(
                0.5,
                0.5,
                "no value in any job",
                transform=ax.transAxes,
                ha="center",
                va="center",
                color="0.4",
            )
        elif np.all(ys[np.isfinite(ys)] > 0) and np.isfinite(ys).sum() > 1:
            ax.set_yscale("log")
        ax.set_title(column, fontsize=9)
        ax.set_xlabel(key, fontsize=8)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"Final metrics against {key} (points: jobs, mean over batch elements and agents)")
    fig.tight_layout()
    return fig


def _cell(v: object) -> str:
    if isinstance(v, float):
        return "–" if math.isnan(v) else f"{v:.4e}"
    return str(v).replace("|", "\\|")


def write_report(
    sweep_dir: str | Path, rows: Sequence[dict], group_by: Sequence[str] | None = None
) -> Path:
    """``summary.md`` in ``sweep_dir`` (atomically), with its figures (``summary_*.png`` and ``.pdf``)."""
    root = Path(sweep_dir)
    done = [r for r in rows if r.get("status") == "complete"]
    md = [
        f"# Sweep {root}",
        "",
        f"{len(rows)} jobs, {len(done)} complete. Final metrics: the mean over the batch elements "
        "that did not diverge and all agents (summary.csv has the same numbers).",
        "",
    ]
    md += [
        "| job | " + " | ".join(COLUMNS) + " | diverged |",
        "|---|" + "---|" * (len(COLUMNS) + 1),
    ]
    for r in done:
        md.append(
            f"| {_cell(r['overrides'] or r['job'])} | "
            + " | ".join(_cell(r[c]) for c in COLUMNS)
            + f" | {r['diverged']}/{r['batch_size']} |"
        )
    bad = [r for r in rows if r.get("status") != "complete"]
    if bad:
        md += ["", "Not complete:", ""] + [
            f"- `{r['job']}`: {r['status']} ({_cell(r.get('reason'))})" for r in bad
        ]
    if group_by:
        groups = group_rows(list(rows), list(group_by))
        md += [
            "",
            f"## Grouped by {', '.join(group_by)} (mean ± sample std, n jobs)",
            "",
            "| " + " | ".join(group_by) + " | n | " + " | ".join(COLUMNS) + " |",
            "|" + "---|" * (len(group_by) + 1 + len(COLUMNS)),
        ]
        for g in groups:
            md.append(
                "| "
                + " | ".join(_cell(g[k]) for k in group_by)
                + f" | {g['n']} | "
                + " | ".join(f"{_cell(g[f'{c}_mean'])} ± {_cell(g[f'{c}_std'])}" for c in COLUMNS)
                + " |"
            )
    curves = {}
    for r in done:
        try:
            curves[r["overrides"] or r["job"]] = worst_tracking_error(
                read_trajectory(root / r["job"])
            )
        except RunFolderError:
            continue
    md += ["", "## Figures", ""]
    with styled():
        if curves:
            md += [
                f"![tracking error of every job]({save_figure(tracking_overlay(curves), root, 'summary_tracking')})",
                "",
            ]
        for key in swept_keys(rows):
            name = "summary_vs_" + "".join(ch if ch.isalnum() else "_" for ch in key)
            md += [
                f"![final metrics against {key}]({save_figure(metrics_against(rows, key), root, name)})",
                "",
            ]
    path = root / "summary.md"
    write_atomic(path, lambda tmp: tmp.write_text("\n".join(md) + "\n"))
    return path
