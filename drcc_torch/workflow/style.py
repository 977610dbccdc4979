"""The look of every figure the project draws -- a run's (:mod:`~drcc_torch.workflow.plots`), a sweep report's
(:mod:`~drcc_torch.workflow.sweep_report`) and the reproduction report's (:mod:`drcc_torch.studies.paper`): one
matplotlib style, the resolutions, and how a report's figure is saved."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from drcc_torch.workflow.fonts import font_rc  # noqa: E402
from drcc_torch.workflow.io import write_atomic  # noqa: E402

__all__ = ["FIG_DPI", "REPORT_DPI", "STYLE", "styled", "save_figure"]

#: a run's figures: the PNG in its folder and in TensorBoard (each also as a vector PDF)
FIG_DPI = 110
#: the reports' figures (REPORT.md, summary.md): PNG at this resolution, each also as a vector PDF
REPORT_DPI = 200

#: matplotlib settings shared by every figure: a light grid on every panel, the line widths and font sizes of
#: the figures, and TrueType fonts in the PDFs (text a journal's tools can edit, not Type 3 glyphs); the font
#: itself is DejaVu Sans cut down to the characters figures use (:func:`~drcc_torch.workflow.fonts.font_rc`)
STYLE = {
    "axes.grid": True,
    "grid.alpha": 0.3,
    "lines.linewidth": 1.2,
    "font.size": 10,
    "axes.titlesize": 10,
    "figure.titlesize": 12,
    "legend.fontsize": 8,
    "legend.framealpha": 0.85,
    "pdf.fonttype": 42,
}


@contextlib.contextmanager
def styled() -> Iterator[None]:
    """:data:`STYLE` and the figures' font for the figures built and saved inside (matplotlib's own defaults
    outside)."""
    with plt.rc_context({**STYLE, **font_rc()}):
        yield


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
