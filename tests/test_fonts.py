"""workflow/fonts.py: the figures' cut-down DejaVu Sans has the source's glyphs for the characters it keeps and no
layout tables, a PDF in the figures' style embeds only it, other characters still come from the full font, and a
cache that cannot be written leaves matplotlib's fonts in place."""

from __future__ import annotations

import io
import re

import matplotlib
import pytest
from fontTools.ttLib import TTFont

from drcc_torch.workflow import fonts, style


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setattr(matplotlib, "get_cachedir", lambda: str(tmp_path))
    fonts.font_rc.cache_clear()
    yield tmp_path
    fonts.font_rc.cache_clear()


def _embedded(fig) -> set[str]:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="pdf")
    return {
        m.decode() for m in re.findall(rb"/BaseFont /[A-Z]{6}\+([A-Za-z0-9-]+)", buffer.getvalue())
    }


def test_the_cut_faces_keep_the_sources_glyphs_and_drop_layout_tables(cache):
    rc = fonts.font_rc()
    assert (
        rc["font.family"] == [fonts.FAMILY, "DejaVu Sans"]
        and rc["mathtext.it"] == fonts.FAMILY + ":italic"
    )
    made = sorted(cache.glob("drcc_torch_fonts/*/*.ttf"))
    assert len(made) == len(fonts.FACES) == 4
    source = TTFont(fonts._source("DejaVuSans.ttf"))
    cut = TTFont(next(p for p in made if p.name == "DejaVuSansFigures.ttf"))
    assert not {"GSUB", "GPOS", "GDEF"} & set(cut.keys())
    assert cut["name"].getDebugName(1) == fonts.FAMILY
    kept = {u for lo, hi in fonts.RANGES for u in range(lo, hi + 1)} & set(source.getBestCmap())
    assert set(cut.getBestCmap()) == kept  # every kept character the source has, nothing else
    assert ord("Ж") not in kept
    for char in "Aθ‖Π∑−":  # the same outlines and advance widths as the source's
        a, b = source.getBestCmap()[ord(char)], cut.getBestCmap()[ord(char)]
        assert source["hmtx"][a] == cut["hmtx"][b]
        pa, pb = source["glyf"][a], cut["glyf"][b]
        assert pa.getCoordinates(source["glyf"])[0] == pb.getCoordinates(cut["glyf"])[0]
    source.close()
    cut.close()
    fonts.font_rc.cache_clear()
    before = [p.stat().st_mtime_ns for p in made]
    fonts.font_rc()  # a second process: the faces are on disk, not cut again
    assert [p.stat().st_mtime_ns for p in made] == before


def test_a_pdf_in_the_figures_style_embeds_the_cut_fonts_and_falls_back_for_other_characters(cache):
    import matplotlib.pyplot as plt

    with style.styled():
        fig, ax = plt.subplots()
        ax.plot([0, 1], [-1, 1], label=r"$\theta_{i,1}$, $\|\Pi_i\|$, $\bar{\Pi}_i(x_i)$")
        ax.set_title("tracking error")
        ax.legend()
        assert _embedded(fig) == {"DejaVuSansFigures", "DejaVuSansFigures-Oblique"}
        ax.set_xlabel("Жук")  # Cyrillic: not kept, drawn from the full DejaVu Sans
        assert _embedded(fig) == {"DejaVuSansFigures", "DejaVuSansFigures-Oblique", "DejaVuSans"}
        plt.close(fig)


def test_a_cache_that_cannot_be_written_keeps_matplotlibs_fonts(tmp_path, monkeypatch):
    blocked = tmp_path / "a file"
    blocked.write_text("")
    monkeypatch.setattr(matplotlib, "get_cachedir", lambda: str(blocked))
    fonts.font_rc.cache_clear()
    try:
        assert fonts.font_rc() == {}
    finally:
        fonts.font_rc.cache_clear()
