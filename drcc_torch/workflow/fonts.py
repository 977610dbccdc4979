"""The figures' font: matplotlib's DejaVu Sans, cut down once to the characters figures use, so that PDFs with
TrueType text are quick to write.

A PDF with TrueType (Type 42) text embeds a subset of each font it uses, and matplotlib makes that subset with
fontTools from the whole font file every time it saves a figure: for DejaVu Sans (6000 glyphs, large OpenType
layout tables) that is most of the time a run's five PDFs take to write, and of a run's time after
``results.json`` (docs/decisions/2026-12-22-figure-fonts.md). Layout tables (GSUB, GPOS, GDEF) are not read when
matplotlib lays out text (FreeType draws the glyphs, kerning comes from the ``kern`` table) nor by a PDF viewer,
so this module keeps a copy of the four DejaVu Sans faces with only the glyphs of :data:`RANGES` and without
those tables, named :data:`FAMILY`; the figures' style (:mod:`~drcc_torch.workflow.style`) uses it for text and
math, with the full DejaVu Sans behind it for any other character. The same outlines and metrics, so figures
look as before; a PDF's subset is cut from a 150 kB font, so a figure is written in about a third of the time.

The copies are made on first use (in less time than one figure took with the full font) into matplotlib's cache
folder, named by a hash of the source fonts, the ranges and fontTools' version, and written to a temporary name
then renamed, so parallel jobs never read a partial file. Where they cannot be made, the style keeps the full
fonts (slower PDFs, same figures).
"""

from __future__ import annotations

import hashlib
import logging
from functools import lru_cache
from pathlib import Path

import matplotlib

from drcc_torch.workflow.io import write_atomic

__all__ = ["FAMILY", "RANGES", "FACES", "font_rc"]

log = logging.getLogger("drcc_torch.workflow")

#: the copies' family name (fonts derived from DejaVu Sans carry their own name)
FAMILY = "DejaVu Sans Figures"
_STEM = FAMILY.replace(" ", "")  # in file and PostScript names, as DejaVuSans
#: the characters kept: Latin with Latin-1 and Latin Extended-A, combining accents (math accents), Greek, punctuation, super- and subscripts,
#: letterlike symbols, arrows, mathematical operators, technical symbols, geometric shapes
RANGES = (
    (0x20, 0x7E),
    (0xA0, 0x17F),
    (0x300, 0x3FF),
    (0x2000, 0x206F),
    (0x2070, 0x209F),
    (0x2100, 0x214F),
    (0x2190, 0x21FF),
    (0x2200, 0x22FF),
    (0x2300, 0x23FF),
    (0x25A0, 0x25FF),
)
#: matplotlib's DejaVu Sans files, the face of each
FACES = {
    "DejaVuSans.ttf": "",
    "DejaVuSans-Oblique.ttf": ":italic",
    "DejaVuSans-Bold.ttf": ":bold",
    "DejaVuSans-BoldOblique.ttf": ":bold:italic",
}


def _source(name: str) -> Path:
    return Path(matplotlib.get_data_path()) / "fonts" / "ttf" / name


def _digest() -> str:
    import fontTools

    h = hashlib.sha256(f"{RANGES}{fontTools.version}{FAMILY}".encode())
    for name in FACES:
        h.update(_source(name).read_bytes())
    return h.hexdigest()[:16]


def _cut(name: str, out: Path) -> None:
    """The face ``name`` with the glyphs of :data:`RANGES` and without layout tables, renamed, into ``out``."""
    from fontTools import subset

    options = subset.Options()
    options.drop_tables += ["GSUB", "GPOS", "GDEF"]
    options.layout_features = []
    options.name_IDs = ["*"]
    options.glyph_names = True
    options.recommended_glyphs = True
    font = subset.load_font(str(_source(name)), options)
    subsetter = subset.Subsetter(options)
    subsetter.populate(unicodes=[u for lo, hi in RANGES for u in range(lo, hi + 1)])
    subsetter.subset(font)
    for record in font["name"].names:
        if record.nameID in (
            1,
            3,
            4,
            6,
            16,
        ):  # family, unique id, full name, PostScript name, typographic family
            text = record.toUnicode()
            record.string = text.replace("DejaVu Sans", FAMILY).replace("DejaVuSans", _STEM)
    write_atomic(out, lambda tmp: font.save(str(tmp)))


@lru_cache(maxsize=1)
def font_rc() -> dict[str, object]:
    """matplotlib settings that draw text and math in the cut-down fonts (made and registered on first call);
    empty where they cannot be made (the full fonts then serve, as matplotlib's defaults)."""
    from matplotlib import font_manager

    try:
        folder = Path(matplotlib.get_cachedir()) / "drcc_torch_fonts" / _digest()
        folder.mkdir(parents=True, exist_ok=True)
        for name in FACES:
            path = folder / name.replace("DejaVuSans", _STEM)
            if not path.exists():
                _cut(name, path)
            font_manager.fontManager.addfont(str(path))
    except (
        Exception
    ) as exc:  # a read-only cache, a matplotlib without these files: the full fonts, slower PDFs
        log.info("figures use the full DejaVu Sans fonts (%s: %s)", type(exc).__name__, exc)
        return {}
    return {
        "font.family": [
            FAMILY,
            "DejaVu Sans",
        ],  # a character the cut fonts lack: from the full font
        "mathtext.fontset": "custom",
        **{
            f"mathtext.{key}": FAMILY + face
            for key, face in (
                ("rm", ""),
                ("sf", ""),
                ("it", ":italic"),
                ("bf", ":bold"),
                ("bfit", ":bold:italic"),
                ("cal", ":italic"),
            )
        },
    }
