"""A run's figures, the quantities of the paper's Figs. 2–6, drawn from a recorded trajectory (one batch element)
in the project's style (:mod:`~drcc_torch.workflow.style`): a line style and marker per follower, one legend
above the panels, titles that name what is shown (or none, for a paper's own captions), at a chosen printed
width."""

from __future__ import annotations

import io
import os
import re
from collections.abc import Iterator, Sequence
from typing import NamedTuple

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from drcc_torch.workflow.style import (  # noqa: E402
    FIG_DPI,
    WIDTH,
    font_sizes,
    layout,
    panel_height,
    scale_axis,
    series_style,
    styled,
)

__all__ = [
    "run_figures",
    "RUN_FIGURES",
    "render",
    "draw_run",
    "draw_runs",
    "Drawn",
    "FIG_DPI",
    "PARALLEL_FROM",
    "TITLES",
    "fig_tracking",
    "fig_consensus",
    "fig_control",
    "fig_weights",
    "fig_uncertainty_tracking",
]

#: :func:`draw_runs` draws in worker processes from this many runs on: a worker takes seconds to start, which
#: fewer runs' figures do not win back (docs/decisions/2026-12-22-parallel-figures.md)
PARALLEL_FROM = 4


#: a figure's legend names each follower up to this many followers (more: one line each, named in a note)
LEGEND_UP_TO = 10

#: the figures' titles: what each shows, without equation numbers (``plots.titles=false``: none)
TITLES = {
    "tracking": "Follower and leader states",
    "consensus_errors": "Local neighbourhood consensus errors",
    "critic_weights": "Critic weights",
    "control_inputs": "Control inputs",
    "tracking_error_uncertainty": "Tracking error and uncertainty-to-bound ratio",
}


def _np(traj: dict, key: str, b: int) -> np.ndarray:
    v = traj[key]
    v = v.detach().cpu().numpy() if hasattr(v, "detach") else np.asarray(v)
    return v if key == "t" else v[:, b]


def _agents(ax, t, values, label):
    """One line per follower (``values (T, N)``), each in its :func:`~drcc_torch.workflow.style.series_style`."""
    n = values.shape[1]
    for i in range(n):
        ax.plot(t, values[:, i], label=f"{label} {i + 1}", **series_style(i, n, len(t)))


def _unit(label: str, units: Sequence[str] | None, j: int) -> str:
    """``label [unit]`` where the system gives the component's unit (``System.state_units``, ``input_units``)."""
    return f"{label} [{units[j]}]" if units and j < len(units) and units[j] else label


def _note(ax, text: str) -> None:
    """A remark on a panel, above its frame on the left (never over its data)."""
    ax.set_title(
        text, loc="left", fontsize=font_sizes(ax.figure.get_figwidth())["small"], color="0.3"
    )


def _stacked(rows: int, width: float) -> tuple[Figure, np.ndarray]:
    # at the resolution it is drawn at, so that the text the layout sizes is sized once
    fig, axes = plt.subplots(
        rows, 1, figsize=(width, 2.0 * rows), dpi=FIG_DPI, sharex=True, squeeze=False
    )
    return fig, axes[:, 0]


def _finish(fig: Figure, axes, title: str | None, panel_h: float, extra=()) -> Figure:
    """The x label under the last panel, one legend above the panels (the first panel's lines, followed by
    ``extra`` ``(handle, label)`` pairs; a note instead of the followers' names where there are more than
    :data:`LEGEND_UP_TO`), the title, and the layout (:func:`~drcc_torch.workflow.style.layout`)."""
    axes[-1].set_xlabel("t [s]")
    axes[-1].xaxis.set_major_locator(MaxNLocator(nbins="auto", steps=[1, 2, 5, 10]))
    handles, labels = axes[0].get_legend_handles_labels()
    if "leader" in labels:  # drawn first (behind the followers), named last
        k = labels.index("leader")
        handles.append(handles.pop(k))
        labels.append(labels.pop(k))
    followers = [k for k, lab in enumerate(labels) if lab.startswith("follower ")]
    if len(followers) > LEGEND_UP_TO:
        keep = [k for k in range(len(labels)) if k not in followers]
        handles, labels = [handles[k] for k in keep], [labels[k] for k in keep]
        _note(axes[0], f"{len(followers)} followers, one line each")
    for handle, label in extra:
        handles.append(handle)
        labels.append(label)
    layout(fig, panel_h, title, handles, labels)
    return fig


def _per_component(
    t, values, ylabel, reference=None, width: float = WIDTH
) -> tuple[Figure, np.ndarray]:
    """One panel per component of ``values (T, N, k)``, one line per follower (behind them, the leader's
    ``reference (T, k)``); laid out by :func:`_finish`."""
    k = values.shape[-1]
    fig, axes = _stacked(k, width)
    for j, ax in enumerate(axes):
        if reference is not None:
            ax.plot(
                t,
                reference[:, j],
                color="0.7",
                lw=2.6 * plt.rcParams["lines.linewidth"],
                solid_capstyle="butt",
                label="leader",
                zorder=1.5,
            )
        _agents(ax, t, values[..., j], "follower")
        ax.set_ylabel(ylabel(j, k))
    return fig, axes


def fig_tracking(
    t,
    x,
    x0,
    title: str | None = TITLES["tracking"],
    units: Sequence[str] | None = None,
    width: float = WIDTH,
) -> Figure:
    """Each state component of every follower, over the leader's (a wide grey line behind them)."""
    with styled(width):
        fig, axes = _per_component(
            t, x, lambda j, k: _unit(f"$x_{{i,{j + 1}}}$", units, j), x0, width
        )
        return _finish(fig, axes, title, panel_height(width))


def fig_consensus(
    t,
    error,
    title: str | None = TITLES["consensus_errors"],
    units: Sequence[str] | None = None,
    width: float = WIDTH,
) -> Figure:
    with styled(width):
        fig, axes = _per_component(
            t, error, lambda j, k: _unit(f"$E_{{i,{j + 1}}}$", units, j), width=width
        )
        return _finish(fig, axes, title, panel_height(width))


#: Fig. 5's vertical range is the controls' after this time: the start-up peak (a hundred times larger in the
#: paper run) would flatten the rest into a line; the panel says where it went
CONTROL_SETTLE = 0.5


def fig_control(
    t,
    u,
    title: str | None = TITLES["control_inputs"],
    units: Sequence[str] | None = None,
    width: float = WIDTH,
) -> Figure:
    with styled(width):
        fig, axes = _per_component(
            t,
            u,
            lambda j, k: _unit(f"$u_{{i,{j + 1}}}$" if k > 1 else "$u_i$", units, j),
            width=width,
        )
        later = t >= CONTROL_SETTLE
        if later.sum() >= 2 and t[-1] >= 4 * CONTROL_SETTLE:
            for j, ax in enumerate(axes):
                rest, peak = u[later, :, j], np.abs(u[:, :, j]).max()
                low, high = float(np.nanmin(rest)), float(np.nanmax(rest))
                if not (np.isfinite(low) and np.isfinite(high)) or peak <= 2 * max(
                    abs(low), abs(high), 1e-12
                ):
                    continue  # nothing to clip
                pad = 0.08 * (high - low or 1.0)
                ax.set_ylim(low - pad, high + pad)
                shown = f"{peak:.0f}" if peak >= 100 else f"{peak:.3g}"
                _note(ax, f"t < {CONTROL_SETTLE:g} s: |u| up to {shown} (off the scale)")
        return _finish(fig, axes, title, panel_height(width))


def math_name(name: str) -> str:
    """A basis function's name as math text: ``E1^2`` -> ``$E_{1}^2$``, ``E1E2`` -> ``$E_{1}E_{2}$``."""
    return (
        "$" + re.sub(r"([A-Za-z])(\d+)", r"\1_{\2}", name) + "$"
        if re.fullmatch(r"[A-Za-z0-9^]+", name)
        else name
    )


#: a critic's weights drawn per panel, at most (a network's thousands would be a blur)
WEIGHTS_UP_TO = 12


def fig_weights(
    t,
    params,
    basis: Sequence[str] | None = None,
    title: str | None = TITLES["critic_weights"],
    width: float = WIDTH,
    reference: np.ndarray | None = None,
    reference_label: str = "reference",
) -> Figure:
    """Each follower's critic weights in its own panel; one legend names the weights (the same in every panel).
    ``reference``: ``(N, p)`` values drawn as dotted lines in each weight's colour (e.g. weights a paper
    reports), named ``reference_label`` in the legend."""
    N, p = params.shape[1], params.shape[2]
    names = (
        [math_name(b) for b in basis]
        if basis and len(basis) == p
        else [f"$w_{{{k + 1}}}$" for k in range(p)]
    )
    shown = min(p, WEIGHTS_UP_TO)
    with styled(width):
        fig, axes = _stacked(N, width)
        for i, ax in enumerate(axes):
            for k in range(shown):
                ax.plot(t, params[:, i, k], label=names[k], **series_style(k, shown, len(t)))
            for k in range(
                shown if reference is not None else 0
            ):  # after the weights: last in the legend
                color = series_style(k, shown)["color"]
                label = reference_label if i == 0 and k == 0 else None
                ax.axhline(reference[i][k], color=color, linestyle=":", linewidth=1.2, label=label)
            ax.set_ylabel(f"$\\hat W_{{{i + 1}c}}$")
        if shown < p:
            _note(axes[0], f"the first {shown} of {p} weights")
        return _finish(fig, axes, title, panel_height(width, 1.6))


#: the ratio panel's vertical range ends here where a few peaks rise far above the rest (Π̄_i near 0 makes
#: the ratio spike): this quantile of the ratio, with a margin; the panel says how high the peaks went
RATIO_QUANTILE = 0.99


def fig_uncertainty_tracking(
    t,
    x,
    x0,
    uncertainty,
    bound=None,
    title: str | None = TITLES["tracking_error_uncertainty"],
    width: float = WIDTH,
) -> Figure:
    """The followers' tracking errors ``‖x_i − x_0‖`` (a log axis where they span more than a decade), and the
    ratio ``‖Π_i(x_i)‖ / Π̄_i(x_i)`` of the matched uncertainty to its bound of Assumption 1, with the line at
    1: the assumption holds where a follower's ratio stays below it. A run recorded without the bound shows
    ``‖Π_i(x_i)‖`` alone."""
    with styled(width):
        fig, (ax1, ax2) = _stacked(2, width)
        err = np.linalg.norm(x - x0[:, None, :], axis=-1)
        _agents(ax1, t, err, "follower")
        scale_axis(ax1, err)
        ax1.set_ylabel("$\\|x_i - x_0\\|$")
        extra = []
        if bound is not None and np.isfinite(bound).any():
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(bound > 0, uncertainty / bound, np.nan)
            ratio[~np.isfinite(ratio)] = np.nan
            _agents(ax2, t, ratio, "follower")
            reference = ax2.axhline(1.0, color="k", lw=0.9, zorder=1.8)
            extra.append((reference, "ratio 1: Assumption 1 holds below"))
            finite = ratio[np.isfinite(ratio)]
            if finite.size:
                peak = float(finite.max())
                cap = max(1.25, 1.1 * float(np.quantile(finite, RATIO_QUANTILE)))
                if peak > 1.5 * cap:
                    _note(ax2, f"ratio up to {peak:.3g} (off the scale)")
                else:
                    cap = max(1.25, 1.08 * peak)
                ax2.set_ylim(-0.03 * cap, cap)
            ax2.set_ylabel("$\\|\\Pi_i\\| \\,/\\, \\bar\\Pi_i$")
        else:
            _agents(ax2, t, uncertainty, "follower")
            ax2.set_ylabel("$\\|\\Pi_i(x_i)\\|$")
            _note(ax2, "bound $\\bar\\Pi_i$ not recorded: the uncertainty alone")
        return _finish(fig, [ax1, ax2], title, panel_height(width), extra)


#: a run folder's figures (``figures/{name}.png`` and ``.pdf``, TensorBoard's ``figures/{name}``), named by what they
#: show: a run is any configuration, so the paper's figure numbers are left to the reproduction report
RUN_FIGURES = (
    "tracking",
    "consensus_errors",
    "critic_weights",
    "control_inputs",
    "tracking_error_uncertainty",
)


def run_figures(
    traj: dict,
    batch: int = 0,
    basis: Sequence[str] | None = None,
    units: tuple[Sequence[str] | None, Sequence[str] | None] = (None, None),
    width: float = WIDTH,
    titles: bool = True,
) -> dict[str, Figure]:
    """:data:`RUN_FIGURES` for batch element ``batch`` of a trajectory dict (tensors or arrays, time first);
    ``units``: the system's state and input units (:func:`~drcc_torch.workflow.train.plot_units`); ``width``:
    the printed width in inches (``plots.width``); ``titles``: each figure's :data:`TITLES` entry above it, or
    none (``plots.titles``)."""
    t = _np(traj, "t", batch)
    x, x0 = _np(traj, "x", batch), _np(traj, "x0", batch)
    state_units, input_units = units
    bound = _np(traj, "bound", batch) if "bound" in traj else None
    title = {name: TITLES[name] if titles else None for name in RUN_FIGURES}
    return dict(
        zip(
            RUN_FIGURES,
            (
                fig_tracking(t, x, x0, title["tracking"], state_units, width),
                fig_consensus(
                    t, _np(traj, "error", batch), title["consensus_errors"], state_units, width
                ),
                fig_weights(t, _np(traj, "params", batch), basis, title["critic_weights"], width),
                fig_control(t, _np(traj, "u", batch), title["control_inputs"], input_units, width),
                fig_uncertainty_tracking(
                    t,
                    x,
                    x0,
                    _np(traj, "uncertainty", batch),
                    bound,
                    title["tracking_error_uncertainty"],
                    width,
                ),
            ),
        )
    )


def render(fig: Figure, dpi: float = FIG_DPI) -> np.ndarray:
    """The figure drawn once at ``dpi``: an RGBA array ``(H, W, 4)`` ``uint8``, what both the PNG file and the
    TensorBoard image are made of (drawing dominates the cost of a run's figures; each is drawn once)."""
    fig.set_dpi(dpi)
    # the figure's own canvas where it has one: its renderer, at this size, holds the text layout measured
    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba()).copy()


class Drawn(NamedTuple):
    """A figure drawn: ``png``, the PNG file's bytes at :data:`FIG_DPI` (also TensorBoard's image: encoded once,
    where it was drawn), its ``size`` ``(H, W)``, and ``pdf``, the vector file's bytes (for papers; no creation
    date, so the same figure gives the same bytes)."""

    png: bytes
    size: tuple[int, int]
    pdf: bytes


def _png(rgba: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    plt.imsave(buffer, rgba, format="png", dpi=FIG_DPI)
    return buffer.getvalue()


def _pdf(fig: Figure) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="pdf", metadata={"CreationDate": None})
    return buffer.getvalue()


def draw_run(
    traj: dict,
    basis: Sequence[str] | None = None,
    units: tuple = (None, None),
    width: float = WIDTH,
    titles: bool = True,
) -> dict[str, Drawn]:
    """A run's five figures (its batch element 0; ``width`` and ``titles`` as :func:`run_figures`), each drawn
    once as pixels and once as a PDF; the figures are closed. A plain function of arrays, so sweeps can draw
    jobs in parallel (:func:`draw_runs`)."""
    drawn = {}
    with styled(width):
        figures = run_figures(traj, batch=0, basis=basis, units=units, width=width, titles=titles)
        for name, fig in figures.items():
            rgba = render(fig)
            drawn[name] = Drawn(_png(rgba), rgba.shape[:2], _pdf(fig))
    for fig in figures.values():
        plt.close(fig)
    return drawn


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def draw_runs(
    trajectories: Sequence[dict],
    basis: Sequence[str] | None = None,
    units: tuple = (None, None),
    width: float = WIDTH,
    titles: bool = True,
) -> Iterator[dict[str, Drawn]]:
    """:func:`draw_run` for each trajectory, in order, as they are ready: from :data:`PARALLEL_FROM` runs on, in one
    worker process per core (drawing is most of a sweep job's writing, and the caller writes one job's files
    while the workers draw the next ones). Workers are spawned, not forked: the caller holds TensorBoard's
    writer threads."""
    workers = min(_cores(), len(trajectories))
    if workers < 2 or len(trajectories) < PARALLEL_FROM:
        yield from (draw_run(t, basis, units, width, titles) for t in trajectories)
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        n = len(trajectories)
        yield from pool.map(
            draw_run, trajectories, [basis] * n, [units] * n, [width] * n, [titles] * n
        )
