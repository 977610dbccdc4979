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
from matplotlib.ticker import MaxNLocator  # noqa: E402

from drcc_torch.workflow.groups import group_rows  # noqa: E402
from drcc_torch.workflow.io import (  # noqa: E402
    RunFolderError,
    read_results,
    read_trajectory,
    write_atomic,
)
from drcc_torch.workflow.style import (  # noqa: E402
    COLORS,
    DIVERGED,
    REPORT_DPI,
    WIDTH,
    two_lines,
    font_sizes,
    layout,
    panel_height,
    save_figure,
    scale_axis,
    series_style,
    styled,
)
from drcc_torch.workflow.summary import COLUMNS, override_values, swept_keys  # noqa: E402

__all__ = ["write_report", "tracking_overlay", "metrics_against", "worst_tracking_error"]

#: an overlay names every job in its legend up to this many jobs
LEGEND_UP_TO = 12

#: what each final metric is called on its panel (summary.csv's column names are the keys)
METRIC_NAMES = {
    "tracking_error_final": "final tracking error",
    "tracking_error_max_after_settle": "max tracking error after settling",
    "consensus_error_final": "final consensus error",
    "iae": "IAE",
    "control_energy": "control energy",
    "hjb_residual_final": "final HJB residual",
}


def worst_tracking_error(
    traj: dict, diverged: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``(t, e)``: ``e(t)`` the worst follower's ``‖x_i − x_0‖``, averaged over the batch elements that stay finite
    and (where ``diverged``, one flag per element, is given) did not diverge; over every finite one where all
    diverged."""
    x, x0 = np.asarray(traj["x"]), np.asarray(traj["x0"])
    worst = np.linalg.norm(x - x0[:, :, None, :], axis=-1).max(-1)  # (T, B)
    finite = np.isfinite(worst).all(0)
    if diverged is not None and (finite & ~diverged).any():
        finite &= ~diverged
    return np.asarray(traj["t"]), worst[:, finite].mean(1) if finite.any() else np.full(
        len(worst), np.nan
    )


def tracking_overlay(
    curves: dict[str, tuple[np.ndarray, np.ndarray]],
    diverged: Sequence[str] = (),
    width: float = WIDTH,
    titles: bool = True,
) -> Figure:
    """Every job's :func:`worst_tracking_error` in one chart (``label -> (t, e)``; a log axis where the errors span
    more than a decade), each job in its own line style, named in a legend above the chart up to
    :data:`LEGEND_UP_TO` jobs; the jobs named in ``diverged`` (every batch element diverged: their curves end
    there) end in an ×."""
    with styled(width):
        fig, ax = plt.subplots(figsize=(width, 3.0), dpi=REPORT_DPI)
        n = len(curves)
        values = []
        for k, (label, (t, e)) in enumerate(curves.items()):
            style = series_style(k, n, len(t))
            ax.plot(t, e, label=label, **style)
            values.append(e)
            if label in diverged and np.isfinite(e).any():
                last = np.flatnonzero(np.isfinite(e))[-1]
                mark = {**DIVERGED, "color": style["color"]}
                ax.plot(t[last], e[last], ls="none", zorder=3, **mark)
        scale_axis(ax, np.concatenate(values) if values else np.array([]))
        ax.set_xlabel("t [s]")
        ax.set_ylabel("worst follower's $\\|x_i - x_0\\|$")
        handles, labels = ax.get_legend_handles_labels()
        labels = [f"{lab} (diverged)" if lab in diverged else lab for lab in labels]
        if n > LEGEND_UP_TO:
            handles, labels = [], []
        if diverged:
            handles.append(plt.Line2D([], [], ls="none", **{**DIVERGED, "color": "k"}))
            labels.append("every batch element diverged there")
        layout(
            fig,
            panel_height(width, 2.4),
            "Tracking error of every job (mean over its batch elements)" if titles else None,
            handles,
            labels,
        )
    return fig


def _numeric(values: Sequence[str]) -> bool:
    try:
        [float(v) for v in values]
    except ValueError:
        return False
    return True


def _fits(text: str, inches: float, points: float) -> str:
    """``text`` on two lines where one line of it (about 0.5 em a character) would be wider than ``inches``."""
    return two_lines(text) if len(text) * 0.5 * points / 72 > inches else text


def metrics_against(
    rows: Sequence[dict], key: str, width: float = WIDTH, titles: bool = True
) -> Figure:
    """Each final metric (:data:`~drcc_torch.workflow.summary.COLUMNS`) of every complete job against its value
    of ``key``: the jobs as points, the mean per value as a line (a numeric key on a numeric axis, log where its
    values span more than a decade; any other as categories), each metric on a linear axis unless its values
    span more than a decade. A job whose every batch element diverged has no value: an × at the top edge of
    each panel marks it."""
    done = [
        r for r in rows if r.get("status") == "complete" and key in override_values(r["overrides"])
    ]
    raw = np.array([override_values(r["overrides"])[key] for r in done])
    numeric = _numeric(list(raw))
    levels = sorted(set(raw), key=float) if numeric else sorted(set(raw))
    where = {v: float(v) for v in levels} if numeric else {v: k for k, v in enumerate(levels)}
    lost = np.array([r.get("diverged", 0) >= r.get("batch_size", 1) > 0 for r in done], dtype=bool)
    ncols = 3 if width >= 6 else 2
    nrows = math.ceil(len(COLUMNS) / ncols)
    size = font_sizes(width)
    panel_w = (
        width - 0.6 - 0.5 * (ncols - 1)
    ) / ncols  # about: the layout measures the labels' room
    with styled(width):
        fig, axes = plt.subplots(
            nrows, ncols, figsize=(width, 2.0 * nrows), dpi=REPORT_DPI, sharex=True, squeeze=False
        )
        xs = np.array([where[v] for v in raw])
        for ax, column in zip(axes.flat, COLUMNS):
            ys = np.array([r[column] for r in done], dtype=float)
            ax.plot(xs, ys, "o", color=COLORS[0], alpha=0.7, mfc="none", label="job")
            means = [
                ys[(raw == v) & np.isfinite(ys)].mean()
                if ((raw == v) & np.isfinite(ys)).any()
                else np.nan
                for v in levels
            ]
            ax.plot(
                [where[v] for v in levels], means, "-", color="k", lw=1.0, label="mean over jobs"
            )
            if lost.any():
                ax.plot(
                    xs[lost],
                    np.ones(int(lost.sum())),
                    ls="none",
                    transform=ax.get_xaxis_transform(),
                    clip_on=False,
                    zorder=3,
                    **DIVERGED,
                )
            if not np.isfinite(ys).any():
                ax.text(
                    0.5,
                    0.5,
                    "no value in any job",
                    transform=ax.transAxes,
                    ha="center",
                    va="center",
                    color="0.4",
                    fontsize=size["small"],
                )
                ax.set_yticks([])
            else:
                scale_axis(ax, ys)
            # room above the frame for the diverged jobs' × on it
            pad = 6.0 + (0.5 * DIVERGED["markersize"] + 2.0 if lost.any() else 0.0)
            ax.set_title(_fits(METRIC_NAMES.get(column, column), panel_w, size["base"]), pad=pad)
        for ax in axes.flat[len(COLUMNS) :]:
            ax.set_visible(False)
        ax0 = axes[0, 0]
        if numeric:
            if not scale_axis(ax0, xs, "x") and all(float(v).is_integer() for v in levels):
                ax0.xaxis.set_major_locator(MaxNLocator(integer=True))
        else:
            ax0.set_xticks(range(len(levels)), levels)
            for ax in axes[-1]:
                ax.tick_params(axis="x", labelrotation=30)
                for label in ax.get_xticklabels():
                    label.set_horizontalalignment("right")
        for ax in axes[-1]:
            ax.set_xlabel(key)
        handles, labels = ax0.get_legend_handles_labels()
        handles, labels = handles[:2], labels[:2]
        labels[0] = "job (mean over batch elements, agents)"
        if lost.any():
            handles.append(plt.Line2D([], [], ls="none", **DIVERGED))
            labels.append(f"diverged, no value ({int(lost.sum())} jobs)")
        layout(
            fig,
            max(1.05, 0.7 * panel_w),
            f"Final metrics against {key}" if titles else None,
            handles,
            labels,
        )
    return fig


def _cell(v: object) -> str:
    if isinstance(v, float):
        return "–" if math.isnan(v) else f"{v:.4e}"
    return str(v).replace("|", "\\|")


def _label(row: dict, keys: Sequence[str]) -> str:
    """A job's name in a legend: its values of the swept ``keys`` (what tells the jobs apart), else its overrides
    or folder."""
    values = override_values(row["overrides"])
    named = [f"{k}={values[k]}" for k in keys if k in values]
    return " ".join(named) or row["overrides"] or row["job"]


def _curve(folder: Path) -> tuple[tuple[np.ndarray, np.ndarray], bool]:
    """A job's :func:`worst_tracking_error`, over its elements that did not diverge, and whether all diverged
    (then up to the last divergence: a diverged element is frozen there while the leader moves on)."""
    traj = read_trajectory(folder)
    try:
        results = read_results(folder)
        diverged = np.asarray(results.get("diverged"), dtype=bool).reshape(-1)
        at = np.asarray(results.get("diverged_at"), dtype=float).reshape(-1)
    except (RunFolderError, TypeError, ValueError):
        diverged, at = None, None
    if diverged is None or diverged.size != np.asarray(traj["x"]).shape[1]:
        return worst_tracking_error(traj), False
    t, e = worst_tracking_error(traj, diverged)
    if not diverged.all():
        return (t, e), False
    end = float(np.nanmax(at)) if at is not None and at.size and np.isfinite(at).any() else t[-1]
    keep = t <= end + 1e-12
    return (t[keep], e[keep]), True


def write_report(
    sweep_dir: str | Path,
    rows: Sequence[dict],
    group_by: Sequence[str] | None = None,
    width: float = WIDTH,
    titles: bool = True,
) -> Path:
    """``summary.md`` in ``sweep_dir`` (atomically), with its figures (``summary_*.png`` and ``.pdf``), ``width``
    inches wide, each with a title or none (``titles``)."""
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
    curves, lost = {}, []
    keys = swept_keys(rows)
    for r in done:
        try:
            curve, diverged = _curve(root / r["job"])
        except RunFolderError:
            continue
        label = _label(r, keys)
        label = label if label not in curves else r["overrides"] or r["job"]
        curves[label] = curve
        if diverged:
            lost.append(label)
    md += ["", "## Figures", ""]
    with styled(width):
        if curves:
            overlay = tracking_overlay(curves, lost, width, titles)
            md += [
                f"![tracking error of every job]({save_figure(overlay, root, 'summary_tracking')})",
                "",
            ]
        for key in keys:
            name = "summary_vs_" + "".join(ch if ch.isalnum() else "_" for ch in key)
            figure = metrics_against(rows, key, width, titles)
            md += [f"![final metrics against {key}]({save_figure(figure, root, name)})", ""]
    path = root / "summary.md"
    write_atomic(path, lambda tmp: tmp.write_text("\n".join(md) + "\n"))
    return path
