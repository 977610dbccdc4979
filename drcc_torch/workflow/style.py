"""The look of every figure the project draws -- a run's (:mod:`~drcc_torch.workflow.plots`), a sweep report's
(:mod:`~drcc_torch.workflow.sweep_report`) and the reproduction report's (:mod:`drcc_torch.studies.paper`): one
matplotlib style scaled to the figure's printed width, a line style per series that survives grayscale
printing, legends placed outside the panels, the choice of a linear or log axis, the resolutions, and how a
report's figure is saved.

A figure is drawn at the width it is printed at (``plots.width``: 7 in for a page, 3.5 in for a journal's
single column), with fonts of at least :data:`MIN_FONT` points at that width, so nothing is shrunk into the
column afterwards."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.legend import Legend  # noqa: E402
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter  # noqa: E402
from matplotlib.transforms import Bbox  # noqa: E402

from drcc_torch.workflow.fonts import font_rc  # noqa: E402
from drcc_torch.workflow.io import write_atomic  # noqa: E402

__all__ = [
    "FIG_DPI",
    "REPORT_DPI",
    "WIDTH",
    "COLUMN_WIDTH",
    "MIN_FONT",
    "STYLE",
    "COLORS",
    "DASHES",
    "MARKERS",
    "font_sizes",
    "rc",
    "styled",
    "series_style",
    "DIVERGED",
    "HATCHES",
    "bar_style",
    "panels",
    "panel_height",
    "use_log",
    "scale_axis",
    "plain_number",
    "layout",
    "two_lines",
    "save_figure",
]

#: a run's figures: the PNG in its folder and in TensorBoard (each also as a vector PDF)
FIG_DPI = 200
#: the reports' figures (REPORT.md, summary.md): PNG at this resolution, each also as a vector PDF
REPORT_DPI = 200

#: the figures' default width in inches (``plots.width``): a page's text width
WIDTH = 7.0
#: a journal's single column, in inches
COLUMN_WIDTH = 3.5
#: the smallest font size of any text, in points at the figure's printed width
MIN_FONT = 7.0


def font_sizes(width: float = WIDTH) -> dict[str, float]:
    """The font sizes, in points, of a figure ``width`` inches wide: ``base`` (labels, ticks, panel titles),
    ``small`` (legends, notes) and ``title`` (the figure's title). 10 pt at :data:`WIDTH` and above, 8 pt at
    :data:`COLUMN_WIDTH` and below, linear between; nothing under :data:`MIN_FONT`."""
    lo, hi = COLUMN_WIDTH, WIDTH
    base = 8.0 + 2.0 * min(max((width - lo) / (hi - lo), 0.0), 1.0)
    return {"base": base, "small": max(MIN_FONT, base - 2.0), "title": base + 1.0}


def rc(width: float = WIDTH) -> dict[str, object]:
    """matplotlib settings of a figure ``width`` inches wide: a light grid on every panel, the line widths and
    :func:`font_sizes`, tick labels without an offset (``0.02625``, not ``+2.6e-2`` at the axis' end), and
    TrueType fonts in the PDFs (text a journal's tools can edit, not Type 3 glyphs)."""
    f = font_sizes(width)
    thin = width < 0.5 * (COLUMN_WIDTH + WIDTH)
    return {
        "axes.grid": True,
        "grid.alpha": 0.3,
        "lines.linewidth": 1.0 if thin else 1.2,
        "lines.markersize": 3.5 if thin else 4.5,
        "axes.linewidth": 0.7 if thin else 0.8,
        "font.size": f["base"],
        "axes.titlesize": f["base"],
        "axes.labelsize": f["base"],
        "xtick.labelsize": f["base"],
        "ytick.labelsize": f["base"],
        "figure.titlesize": f["title"],
        "legend.fontsize": f["small"],
        "legend.frameon": False,
        "legend.handlelength": 2.8,
        "legend.columnspacing": 1.4,
        "axes.formatter.useoffset": False,
        "pdf.fonttype": 42,
    }


#: matplotlib settings at the default :data:`WIDTH` (:func:`rc`); the font itself is DejaVu Sans cut down to
#: the characters figures use (:func:`~drcc_torch.workflow.fonts.font_rc`)
STYLE = rc(WIDTH)


@contextlib.contextmanager
def styled(width: float | None = None) -> Iterator[None]:
    """:func:`rc` of a figure ``width`` inches wide (:data:`WIDTH` where ``None``) and the figures' font for the
    figures built and saved inside (matplotlib's own defaults outside)."""
    with plt.rc_context({**rc(WIDTH if width is None else width), **font_rc()}):
        yield


#: the series' colours: Okabe and Ito's palette for colour-blind readers (without its yellow, too pale on white)
COLORS = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000")
#: the series' dash patterns (in line widths), in grayscale the first thing that tells series apart
DASHES = (
    (0, ()),
    (0, (5.0, 2.0)),
    (0, (6.0, 1.5, 1.2, 1.5)),
    (0, (1.2, 1.3)),
    (0, (8.0, 2.0, 1.2, 2.0, 1.2, 2.0)),
)
#: the series' markers, a few per line (:func:`series_style`)
MARKERS = ("o", "s", "^", "D", "v", "P", "X")
#: markers per line: enough to tell a line by its marker, few enough not to hide it
MARKS_PER_LINE = 8


def series_style(i: int, n: int = 1, points: int = 0) -> dict[str, object]:
    """The ``ax.plot`` keywords of series ``i`` of ``n`` with ``points`` samples: its colour, dash pattern and
    marker (each cycling on its own, so any two of the first 35 series differ in dashes or marker, not only in
    colour), markers every ``points / MARKS_PER_LINE`` samples, staggered across the ``n`` series so that
    lines on top of each other still show each one's markers."""
    style: dict[str, object] = {
        "color": COLORS[i % len(COLORS)],
        "linestyle": DASHES[i % len(DASHES)],
        "marker": MARKERS[i % len(MARKERS)],
    }
    if points > 1:
        every = max(1, points // MARKS_PER_LINE)
        style["markevery"] = ((every * (2 * i + 1)) // (2 * max(n, 1)) % every, every)
    else:
        style["marker"] = "None"
    return style


#: the mark of a diverged run or job: at the end of its curve, or at the top edge of a panel
DIVERGED = {"marker": "x", "color": "#D55E00", "markersize": 6.5, "markeredgewidth": 1.6}

#: bar hatches by series, beside the colours: bars of a group stay apart in grayscale
HATCHES = ("", "///", "...", "xxx", "\\\\\\", "+++")


def bar_style(k: int) -> dict[str, object]:
    """The ``ax.bar`` keywords of series ``k``: its colour (:data:`COLORS`) and hatch (:data:`HATCHES`)."""
    return {
        "color": COLORS[k % len(COLORS)],
        "hatch": HATCHES[k % len(HATCHES)],
        "edgecolor": "white",
    }


def panels(count: int, width: float = WIDTH) -> tuple[Figure, list]:
    """A report's figure of ``count`` panels side by side, ``width`` inches wide, at the run figures'
    resolution; its height and margins are set by :func:`layout`."""
    fig, axes = plt.subplots(1, count, figsize=(width, 3.0), dpi=FIG_DPI, squeeze=False)
    return fig, list(axes[0])


def panel_height(width: float, at_default: float = 1.75) -> float:
    """A panel's height in inches in a figure ``width`` inches wide: ``at_default`` at :data:`WIDTH`, in
    proportion to the width within a quarter of it (a narrow column's panels stay tall enough to read)."""
    return at_default * min(max(width / WIDTH, 0.75), 1.25)


def use_log(values: np.ndarray, decades: float = 1.0) -> bool:
    """Whether values are better on a log axis: all finite ones positive, and spanning more than ``decades``
    decades (a narrower range reads better on a linear axis, with plain tick labels)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size < 2 or (v <= 0).any():
        return False
    return math.log10(float(v.max()) / float(v.min())) > decades


def plain_number(value: float, _pos=None) -> str:
    """A tick label without scientific notation where the number reads well as it is (``0.02``, ``5000``),
    else as a power of ten (``$10^{-5}$``, ``$2{\\times}10^{6}$``)."""
    if value == 0 or 1e-3 <= abs(value) < 1e5:
        return np.format_float_positional(value, precision=4, fractional=False, trim="-")
    exponent = math.floor(math.log10(abs(value)) + 1e-9)
    mantissa = value / 10.0**exponent
    if abs(mantissa - round(mantissa)) < 1e-6:
        mantissa = round(mantissa)
    head = "" if mantissa == 1 else f"{mantissa:g}{{\\times}}"
    return f"${head}10^{{{exponent}}}$"


#: a log axis over at most this many decades has ticks at 1, 2 and 5 times each power of ten, labelled
#: plainly (``0.2``, ``0.5``, ``1``); over more, at powers of ten
FEW_DECADES = 3.0


def scale_axis(ax, values: np.ndarray, axis: str = "y", decades: float = 1.0) -> bool:
    """A log ``axis`` of ``ax`` where :func:`use_log` says so, else it stays linear; returns whether it is log.
    Over a few decades (:data:`FEW_DECADES`) the log axis' ticks are 1, 2, 5 × 10^k with plain labels and
    no labelled minor ticks (not ``2.625×10^-2``); over more, matplotlib's powers of ten (as many as fit)."""
    log = use_log(values, decades)
    if not log:
        return False
    getattr(ax, f"set_{axis}scale")("log")
    which = ax.yaxis if axis == "y" else ax.xaxis
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    span = math.log10(float(v.max()) / float(v.min()))
    if span <= FEW_DECADES:
        which.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        which.set_major_formatter(FuncFormatter(plain_number))
    which.set_minor_formatter(NullFormatter())
    ax.grid(True, which="minor", axis=axis, alpha=0.12)
    return True


# -- layout ------------------------------------------------------------------------------------------------

#: the space between a figure's parts (title, legend, panels, edges), in inches
PAD = 0.06


def _overhang(ax, renderer) -> tuple[float, float, float, float]:
    """How far the panel's labels reach past its frame (left, bottom, right, top), in inches: tick labels,
    axis labels, the offset text, its titles and texts drawn outside the frame."""
    parts = [ax.yaxis.get_tightbbox(renderer), ax.xaxis.get_tightbbox(renderer)]
    parts += [
        t.get_window_extent(renderer)
        for t in (ax.title, ax._left_title, ax._right_title)
        if t.get_visible() and t.get_text()
    ]
    parts += [
        t.get_window_extent(renderer) for t in ax.texts if t.get_visible() and not t.get_clip_on()
    ]
    frame = ax.get_window_extent(renderer)
    parts = [p for p in parts if p is not None and p.width > 0 and p.height > 0]
    reach = Bbox.union([frame, *parts])
    dpi = ax.figure.dpi
    return (
        max(0.0, (frame.x0 - reach.x0) / dpi),
        max(0.0, (frame.y0 - reach.y0) / dpi),
        max(0.0, (reach.x1 - frame.x1) / dpi),
        max(0.0, (reach.y1 - frame.y1) / dpi),
    )


def two_lines(text: str) -> str:
    """``text`` broken at the space nearest its middle."""
    spaces = [k for k, ch in enumerate(text) if ch == " "]
    if not spaces:
        return text
    k = min(spaces, key=lambda k: abs(k - len(text) / 2))
    return text[:k] + "\n" + text[k + 1 :]


def _titled(ax) -> bool:
    return any(t.get_text() for t in (ax.title, ax._left_title, ax._right_title))


def _labelled_below(ax) -> bool:
    """Whether the panel's x tick labels or x label are shown (not where it shares them with the panel below)."""
    return bool(ax.get_xlabel()) or any(t.get_visible() for t in ax.xaxis.get_ticklabels())


def layout(
    fig: Figure,
    panel_h: float,
    title: str | None = None,
    handles: Sequence = (),
    labels: Sequence[str] = (),
) -> Legend | None:
    """Lays the figure's grid of panels out at its width: one legend of ``handles`` and ``labels`` above the
    panels, outside every panel's data (in as many columns as fit the width, the rows evenly filled), the
    figure's ``title`` above it (none where empty), and panels about ``panel_h`` inches tall; the figure's
    height follows. The margins and the gaps between panels are just wide enough for the tick labels, axis
    labels and panel titles that reach out of the panels, measured without drawing the figure at the size it
    is drawn at (so :func:`~drcc_torch.workflow.plots.render` reuses what was measured). Returns the legend."""
    axes = [ax for ax in fig.axes if ax.get_subplotspec() is not None]
    spec = axes[0].get_subplotspec().get_gridspec()
    nrows, ncols = spec.get_geometry()
    w = fig.get_figwidth()
    f = font_sizes(w)
    line = 1.25 * f["base"] / 72.0  # one line of text, in inches
    dpi = fig.dpi
    renderer = fig.canvas.get_renderer()
    legend = None
    legend_h = 0.0
    if handles:
        n = len(handles)
        for most in range(
            n, 0, -1
        ):  # as many columns as fit the figure's width, the rows evenly filled
            if legend is not None:
                legend.remove()
            cols = math.ceil(n / math.ceil(n / most))
            legend = fig.legend(handles, labels, ncol=cols, loc="lower center")
            if legend.get_window_extent(renderer).width / dpi <= w - 2 * PAD:
                break
        legend_h = legend.get_window_extent(renderer).height / dpi
    suptitle = None
    title_h = 0.0
    if title:
        suptitle = fig.suptitle(title, va="top")
        if suptitle.get_window_extent(renderer).width / dpi > w - 2 * PAD:
            suptitle.set_text(two_lines(title))
        title_h = suptitle.get_window_extent(renderer).height / dpi + PAD

    # the height, from estimates of what reaches out of the panels (measured below, at this size)
    grid = {
        (ax.get_subplotspec().rowspan.start, ax.get_subplotspec().colspan.start): ax for ax in axes
    }
    row = [[ax for (r, c), ax in grid.items() if r == k] for k in range(nrows)]
    head = [0.5 * line + (line + 0.08 if any(map(_titled, row[k])) else 0.0) for k in range(nrows)]
    foot = [
        (2.2 * line + 0.15 if any(map(_labelled_below, row[k])) else 0.5 * line)
        for k in range(nrows)
    ]
    gaps = sum(foot[k] + head[k + 1] + 2 * PAD for k in range(nrows - 1))
    top = 2 * PAD + title_h + legend_h + head[0]
    H = top + nrows * panel_h + gaps + foot[-1] + PAD
    fig.set_size_inches(w, H)
    fig.subplots_adjust(
        left=4.0 * line / w,
        right=1 - 0.2 / w,
        bottom=(foot[-1] + PAD) / H,
        top=1 - top / H,
        hspace=gaps / max(nrows - 1, 1) / panel_h,
        wspace=4.0 * line / max((w - 4.0 * line * ncols) / ncols, 0.5),
    )

    renderer = fig.canvas.get_renderer()  # at the final size: the one the figure is drawn with
    reach = {at: _overhang(ax, renderer) for at, ax in grid.items()}

    def worst(k: int, where) -> float:
        return max((o[k] for (r, c), o in reach.items() if where(r, c)), default=0.0)

    left = worst(0, lambda r, c: c == 0) + PAD
    right = max(worst(2, lambda r, c: c == ncols - 1) + PAD, 0.12)
    bottom = worst(1, lambda r, c: r == nrows - 1) + PAD
    above = worst(3, lambda r, c: r == 0)  # the top row's labels and titles
    hgap = max(
        (
            worst(1, lambda r, c, k=k: r == k) + worst(3, lambda r, c, k=k: r == k + 1) + 2 * PAD
            for k in range(nrows - 1)
        ),
        default=0.0,
    )
    wgap = max(
        (
            worst(2, lambda r, c, k=k: c == k) + worst(0, lambda r, c, k=k: c == k + 1) + PAD
            for k in range(ncols - 1)
        ),
        default=0.0,
    )
    top = 2 * PAD + title_h + legend_h + above
    panel_h = max((H - top - bottom - (nrows - 1) * hgap) / nrows, 0.3)
    panel_w = max((w - left - right - (ncols - 1) * wgap) / ncols, 0.3)
    fig.subplots_adjust(
        left=left / w,
        right=1 - right / w,
        bottom=bottom / H,
        top=1 - top / H,
        hspace=hgap / panel_h,
        wspace=wgap / panel_w,
    )
    inner = (
        w - left - right
    )  # the panels' width: the legend and title centred over them where they fit
    if legend is not None:
        width = legend.get_window_extent(renderer).width / dpi
        middle = (left + 0.5 * inner) / w if width <= inner else 0.5
        legend.set_bbox_to_anchor((middle, 1 - (top - above - PAD / 2) / H), fig.transFigure)
    if suptitle is not None:
        width = suptitle.get_window_extent(renderer).width / dpi
        suptitle.set_y(1 - PAD / H)
        suptitle.set_x((left + 0.5 * inner) / w if width <= inner else 0.5)
    return legend


def save_figure(fig: Figure, folder: str | Path, name: str) -> str:
    """A report's figure as ``name.png`` (:data:`REPORT_DPI`) and ``name.pdf`` in ``folder``, each atomically and
    the PDF without a creation date (the same figure, the same bytes); the figure is closed. Returns the PNG's
    file name (what the report links)."""
    folder = Path(folder)
    with styled():
        write_atomic(
            folder / f"{name}.png", lambda tmp: fig.savefig(tmp, format="png", dpi=REPORT_DPI)
        )
        write_atomic(
            folder / f"{name}.pdf",
            lambda tmp: fig.savefig(tmp, format="pdf", metadata={"CreationDate": None}),
        )
    plt.close(fig)
    return f"{name}.png"
