"""The package's comments and docstrings say what and why, not when or on which machine: dated measurements,
benchmark protocols and one day's timings belong in the dated records under docs/decisions/, which the code
points to by name."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCANNED = ("drcc_torch", "hydra_plugins")
#: files whose strings print measurements at run time on purpose (the paper study's report)
EXEMPT = {Path("drcc_torch/studies/paper.py")}

#: what a line of the package may not say, each with a line it catches
PATTERNS = {
    # a date, except in a pointer to a decision record (docs/decisions/DATE-topic.md)
    r"(?<!docs/decisions/)\b20\d\d-\d\d-\d\d\b": "# on 2026-12-14 the run took 4 s",
    r"last page": "# as the last page showed",
    r"this hour": "# the fastest this hour",
    r"slower day": "# 19 s on a slower day",
    r"faster day": "# 9 s on a faster day",
    r"by the hour": "# drifts by the hour",
    r"not understood": "# disagreed (not understood)",
    r"alternated": "# three alternated pairs",
    # a measurement's circumstances; saying that something was not measured is allowed
    r"(?<!not )[Mm]easured (on|before)": "# Measured on the paper segment",
    r"2-core": "# on a 2-core x86 CPU",
    r"\(\d+ since\)": "# 414 operations (377 since)",
}
COMPILED = [re.compile(p) for p in PATTERNS]


def _sources() -> list[Path]:
    files = [p for top in SCANNED for p in sorted((ROOT / top).rglob("*.py"))]
    return [p for p in files if p.relative_to(ROOT) not in EXEMPT]


def _hits(text: str) -> list[tuple[int, str]]:
    """``(line number, pattern)`` of every line of ``text`` that a pattern matches."""
    return [
        (n, rx.pattern)
        for n, line in enumerate(text.splitlines(), 1)
        for rx in COMPILED
        if rx.search(line)
    ]


def test_sources_are_scanned():
    names = {p.relative_to(ROOT).as_posix() for p in _sources()}
    assert (
        "drcc_torch/sim/engine/autocompile.py" in names
        and "drcc_torch/studies/paper.py" not in names
    )
    assert any(name.startswith("hydra_plugins/") for name in names)


def test_comments_state_what_and_why():
    found = [
        f"{p.relative_to(ROOT).as_posix()}:{n}: {pattern!r}"
        for p in _sources()
        for n, pattern in _hits(p.read_text(encoding="utf-8"))
    ]
    assert not found, (
        "dated measurements or benchmark notes in the code (move them to docs/decisions/):\n"
        + "\n".join(found)
    )


@pytest.mark.parametrize("pattern", list(PATTERNS))
def test_each_pattern_catches_its_sample(pattern):
    sample = PATTERNS[pattern]
    assert re.search(pattern, sample), sample
    assert _hits(f"x = 1\n{sample}\n") == [(2, pattern)]


@pytest.mark.parametrize(
    "line",
    [
        "# see docs/decisions/2026-12-22-autocompile-cost-model.md",
        "# a GPU wants the whole batch in each kernel; not measured on a GPU yet",
        "# spans at most about SEGMENT_S seconds (measured per call)",
    ],
)
def test_allowed_lines_pass(line):
    assert _hits(line) == []
