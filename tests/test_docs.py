"""The README and the documentation pages: the README's test command is what CI runs, the README stays a
guide (at most 200 lines), and every relative link of the README and of docs/ reaches a file of the
checkout (``mkdocs build --strict``, in the test command, checks the site's own links and references)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: a Markdown link or image: ``[text](target)``, the target without its ``#anchor``
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s#]+)(?:#[^)]*)?\)")


def _commands() -> list[str]:
    block = README.read_text().split("```bash\n", 1)[1].split("```", 1)[0]
    return [line for line in block.splitlines() if line.strip()]


def test_the_readme_s_test_command_is_what_ci_runs():
    install_and_run, test = _commands()[:2]
    assert "scripts/train.py" in install_and_run and "pytest" in test
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert test in ci, f".ci/run must run the README's test command exactly:\n{test}"
    assert "mkdocs build --strict" in test  # broken links and references fail CI


def test_the_readme_is_a_guide_not_a_notebook():
    text = README.read_text()
    assert len(text.splitlines()) <= 200
    for heading in (
        "Install",
        "Reproduce",
        "Sweep",
        "Swap the critic",
        "From Python",
        "Citing",
        "License",
    ):
        assert re.search(rf"^## {heading}", text, re.M), heading
    assert (ROOT / "LICENSE").is_file() and (ROOT / "CITATION.cff").is_file()


@pytest.mark.parametrize(
    "page", [README, *sorted((ROOT / "docs").rglob("*.md"))], ids=lambda p: str(p.relative_to(ROOT))
)
def test_every_relative_link_reaches_a_file(page: Path):
    missing = [
        target
        for target in LINK.findall(page.read_text())
        if "://" not in target
        and not target.startswith("mailto:")
        and not (page.parent / target).exists()
    ]
    assert not missing, f"{page.relative_to(ROOT)}: links to {missing}"
