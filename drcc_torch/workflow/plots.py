"""Figures equivalent to the paper's Figs. 2–6, drawn from a recorded trajectory (one batch element)."""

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

from drcc_torch.workflow.style import FIG_DPI, styled  # noqa: E402

__all__ = [
    "run_figures",
    "RUN_FIGURES",
    "render",
    "draw_run",
    "draw_runs",
    "Drawn",
    "FIG_DPI",
    "PARALLEL_FROM",
]

#: :func:`draw_runs` draws in worker processes from this many runs on: a worker takes seconds to start, which
#: fewer runs' figures do not win back (docs/decisions/2026-12-22-parallel-figures.md)
PARALLEL_FROM = 4


def _layout(fig: Figure) -> None:
    """Fixed margins in inches (room for the title, the y tick labels and the x label), panels stacked:
    the same layout ``tight_layout`` finds for these figures, without its extra draw (a noticeable share of a run's
    figures' time: docs/decisions/2026-12-22-figure-layout.md)."""
    w, h = fig.get_size_inches()
    fig.subplots_adjust(
        left=0.95 / w, right=1 - 0.2 / w, bottom=0.55 / h, top=1 - 0.5 / h, hspace=0.22
    )


def _np(traj: dict, key: str, b: int) -> np.ndarray:
    v = traj[key]
    v = v.detach().cpu().numpy() if hasattr(v, "detach") else np.asarray(v)
    return v if key == "t" else v[:, b]


def _agents(ax, t, values, label, style="-"):
    for i in range(values.shape[1]):
        ax.plot(t, values[:, i], style, lw=1.2, label=f"{label} {i + 1}")


def _unit(label: str, units: Sequence[str] | None, j: int) -> str:
    """``label [unit]`` where the system gives the component's unit (``System.state_units``, ``input_units``)."""
    return f"{label} [{units[j]}]" if units and j < len(units) and units[j] else label


def _per_component(t, values, ylabel, title, reference=None) -> Figure:
    """One panel per component of ``values (T, N, k)``, one line per follower (plus ``reference (T, k)``)."""
    k = values.shape[-1]
    fig, axes = plt.subplots(k, 1, figsize=(7, 2.2 * k + 0.6), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        _agents(ax, t, values[..., j], "follower")
        if reference is not None:
            ax.plot(t, reference[:, j], "k--", lw=1.5, label="leader")
        ax.set_ylabel(ylabel(j, k))
    axes[0, 0].legend(loc="upper right", fontsize=8, ncol=4)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title)
    _layout(fig)
    return fig


def fig_tracking(
    t, x, x0, title="Followers tracking the leader", units: Sequence[str] | None = None
) -> Figure:
    return _per_component(
        t, x, lambda j, k: _unit(f"$x_{{i,{j + 1}}}$", units, j), title, reference=x0
    )


def fig_consensus(
    t, error, title="Local neighbourhood consensus errors (3)", units: Sequence[str] | None = None
) -> Figure:
    return _per_component(t, error, lambda j, k: _unit(f"$E_{{i,{j + 1}}}$", units, j), title)


#: Fig. 5's vertical range is the controls' after this time: the start-up peak (a hundred times larger in the
#: paper run) would flatten the rest into a line; the panel says where it went
CONTROL_SETTLE = 0.5


def fig_control(t, u, title="Control inputs (21)", units: Sequence[str] | None = None) -> Figure:
    fig = _per_component(
        t, u, lambda j, k: _unit(f"$u_{{i,{j + 1}}}$" if k > 1 else "$u_i$", units, j), title
    )
    later = t >= CONTROL_SETTLE
    if later.sum() < 2 or t[-1] < 4 * CONTROL_SETTLE:
        return fig
    for j, ax in enumerate(fig.axes):
        rest, peak = u[later, :, j], np.abs(u[:, :, j]).max()
        low, high = float(np.nanmin(rest)), float(np.nanmax(rest))
        if not (np.isfinite(low) and np.isfinite(high)) or peak <= 2 * max(
            abs(low), abs(high), 1e-12
        ):
            continue  # nothing to clip
        pad = 0.08 * (high - low or 1.0)
        ax.set_ylim(low - pad, high + pad)
        shown = f"{peak:.0f}" if peak >= 100 else f"{peak:.3g}"
        ax.text(
            0.01,
            0.96,
            f"t < {CONTROL_SETTLE:g} s: |u| up to {shown} (off the scale)",
            transform=ax.transAxes,
            fontsize=7,
            va="top",
            ha="left",
            color="0.3",
        )
    return fig


def math_name(name: str) -> str:
    """A basis function's name as math text: ``E1^2`` -> ``$E_{1}^2$``, ``E1E2`` -> ``$E_{1}E_{2}$``."""
    return (
        "$" + re.sub(r"([A-Za-z])(\d+)", r"\1_{\2}", name) + "$"
        if re.fullmatch(r"[A-Za-z0-9^]+", name)
        else name
    )


def fig_weights(t, params, basis: Sequence[str] | None = None, title="Critic weights") -> Figure:
    N, p = params.shape[1], params.shape[2]
    fig, axes = plt.subplots(N, 1, figsize=(7, 2.0 * N + 0.6), sharex=True, squeeze=False)
    names = (
        [math_name(b) for b in basis]
        if basis and len(basis) == p
        else [f"$w_{{{k + 1}}}$" for k in range(p)]
    )
    for i, ax in enumerate(axes[:, 0]):
        for k in range(min(p, 12)):
            ax.plot(t, params[:, i, k], lw=1.2, label=names[k])
        ax.set_ylabel(f"$\\hat W_{{{i + 1}c}}$")
    axes[0, 0].legend(
        loc="upper right", fontsize=7, ncol=min(p, 6)
    )  # the same weights in every panel: one legend
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title)
    _layout(fig)
    return fig


def fig_uncertainty_tracking(
    t, x, x0, uncertainty, bound=None, title="Tracking error and the matched uncertainty"
) -> Figure:
    """The tracking errors (log scale) and ``‖Π_i(x_i)‖`` with its bound ``Π̄_i(x_i)`` of Assumption 1 (dashed, in
    each follower's colour, where recorded): where a solid line rises above its dashed one the assumption fails."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5.0), sharex=True)
    err = np.linalg.norm(x - x0[:, None, :], axis=-1)
    _agents(ax1, t, err, "follower")
    ax1.set_yscale("log")
    ax1.set_ylabel("$\\|x_i - x_0\\|$")
    ax1.grid(True, which="both")
    _agents(ax2, t, uncertainty, "follower")
    handles, labels = ax1.get_legend_handles_labels()
    if bound is not None and np.isfinite(bound).any():
        colors = [line.get_color() for line in ax2.get_lines()]
        for i in range(bound.shape[1]):
            ax2.plot(t, bound[:, i], "--", lw=1.0, color=colors[i % len(colors)])
        handles.append(plt.Line2D([], [], color="0.3", ls="--", lw=1.0))
        labels.append("bound $\\bar\\Pi_i(x_i)$ (below)")
    ax1.legend(
        handles, labels, loc="upper right", fontsize=8, ncol=4
    )  # one legend: the followers' colours
    ax2.set_ylabel("$\\|\\Pi_i(x_i)\\|$ and $\\bar\\Pi_i(x_i)$")
    ax2.set_xlabel("t [s]")
    fig.suptitle(title)
    _layout(fig)
    return fig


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
) -> dict[str, Figure]:
    """:data:`RUN_FIGURES` for batch element ``batch`` of a trajectory dict (tensors or arrays, time first);
    ``units``: the system's state and input units (:func:`~drcc_torch.workflow.train.plot_units`)."""
    t = _np(traj, "t", batch)
    x, x0 = _np(traj, "x", batch), _np(traj, "x0", batch)
    state_units, input_units = units
    bound = _np(traj, "bound", batch) if "bound" in traj else None
    return dict(
        zip(
            RUN_FIGURES,
            (
                fig_tracking(t, x, x0, units=state_units),
                fig_consensus(t, _np(traj, "error", batch), units=state_units),
                fig_weights(t, _np(traj, "params", batch), basis),
                fig_control(t, _np(traj, "u", batch), units=input_units),
                fig_uncertainty_tracking(t, x, x0, _np(traj, "uncertainty", batch), bound),
            ),
        )
    )


def render(fig: Figure, dpi: float = FIG_DPI) -> np.ndarray:
    """The figure drawn once at ``dpi``: an RGBA array ``(H, W, 4)`` ``uint8``, what both the PNG file and the
    TensorBoard image are made of (drawing dominates the cost of a run's figures; each is drawn once)."""
    fig.set_dpi(dpi)
    canvas = FigureCanvasAgg(fig)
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
    traj: dict, basis: Sequence[str] | None = None, units: tuple = (None, None)
) -> dict[str, Drawn]:
    """A run's five figures (its batch element 0), each drawn once as pixels and once as a PDF; the figures
    are closed. A plain function of arrays, so sweeps can draw jobs in parallel (:func:`draw_runs`)."""
    drawn = {}
    with styled():
        figures = run_figures(traj, batch=0, basis=basis, units=units)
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
    trajectories: Sequence[dict], basis: Sequence[str] | None = None, units: tuple = (None, None)
) -> Iterator[dict[str, Drawn]]:
    """:func:`draw_run` for each trajectory, in order, as they are ready: from :data:`PARALLEL_FROM` runs on, in one
    worker process per core (drawing is most of a sweep job's writing, and the caller writes one job's files
    while the workers draw the next ones). Workers are spawned, not forked: the caller holds TensorBoard's
    writer threads."""
    workers = min(_cores(), len(trajectories))
    if workers < 2 or len(trajectories) < PARALLEL_FROM:
        yield from (draw_run(t, basis, units) for t in trajectories)
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        yield from pool.map(
            draw_run, trajectories, [basis] * len(trajectories), [units] * len(trajectories)
        )
