"""The configuration reference, docs/reference/configuration.md: the committed page is what
``python scripts/config_reference.py`` writes from conf/ now (so a change to conf/ without regenerating fails
here), it lists every key of the composed default config, and every key of every group option has a meaning
taken from its YAML comment (a new key without one fails, naming the file and key)."""

from __future__ import annotations

import difflib
import importlib.util
import sys
from pathlib import Path

import pytest
from hydra.utils import get_object

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "config_reference.py"
PAGE = ROOT / "docs" / "reference" / "configuration.md"
FIX = "run `python scripts/config_reference.py` and commit docs/reference/configuration.md"


@pytest.fixture(scope="module")
def ref():
    """scripts/config_reference.py as a module (scripts/ is no package)."""
    spec = importlib.util.spec_from_file_location("config_reference", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        sys.modules.pop(spec.name, None)


@pytest.fixture(scope="module")
def page(ref) -> str:
    return ref.render(ROOT / "conf")


def _section(page: str, heading: str) -> str:
    """The text under ``heading`` (a Markdown heading line) up to the next heading."""
    start = page.index(f"\n{heading}\n")
    end = page.find("\n#", start + len(heading) + 2)
    return page[start : end if end >= 0 else None]


def _row(section: str, key: str) -> list[str]:
    """The cells of the table row of ``key`` in ``section``."""
    for line in section.splitlines():
        if line.startswith(f"| `{key}` |"):
            return [c.strip() for c in line.strip("|").split(" | ")]
    raise AssertionError(f"no row for {key}")


def test_the_committed_page_is_what_the_script_writes(page: str) -> None:
    committed = PAGE.read_text() if PAGE.is_file() else ""
    if committed != page:
        diff = difflib.unified_diff(
            committed.splitlines(), page.splitlines(), "committed", "generated", lineterm="", n=0
        )
        shown = "\n".join(list(diff)[:40])
        pytest.fail(f"docs/reference/configuration.md is out of date with conf/: {FIX}\n{shown}")


def test_the_page_says_it_is_generated_and_how(page: str) -> None:
    head = page.split("\n## ", 1)[0]
    assert "python scripts/config_reference.py" in head and "do not edit" in head


def test_every_key_of_the_composed_default_config_is_on_the_page(ref, page: str) -> None:
    """A setting in the top-level table, a group's key in the table of the option the default run uses."""
    tree, choices = ref.composed(ROOT / "conf")
    top = _section(page, "## Top-level keys")
    missing = []
    for key in ref.leaves(tree):
        group = key.split(".", 1)[0]
        where = _section(page, f"### {group}={choices[group]}") if group in ref.GROUPS else top
        if f"| `{key}` |" not in where:
            missing.append(key)
    assert not missing, f"keys of the default config missing from the page: {missing}; {FIX}"
    groups = _section(page, "## Config groups")
    assert all(f"| `{g}` | `{choices[g]}` |" in groups for g in ref.GROUPS), groups


def test_every_key_has_a_meaning(ref) -> None:
    """Every key of conf/config.yaml's settings, every group of its defaults list and every key of every
    option has a comment; every option a description (its file's leading comment block)."""
    settings, groups, _ = ref.top_level(ROOT / "conf")
    without = [f"conf/config.yaml: {r.key}" for r in settings if not r.meaning]
    without += [f"conf/config.yaml: defaults entry {r.key}" for r in groups if not r.meaning]
    for group, options in ref.options(ROOT / "conf").items():
        assert options, f"no options found for group {group}"
        for opt in options:
            where = opt.path.relative_to(ROOT)
            if not opt.description:
                without.append(f"{where}: its leading comment block (the option's description)")
            without += [f"{where}: {r.key}" for r in opt.rows if not r.meaning]
    assert not without, (
        "add a comment saying what the key is (`key: value  # meaning`):\n  " + "\n  ".join(without)
    )


def test_spot_values(page: str) -> None:
    """Values read off the YAML files by hand."""
    top = _section(page, "## Top-level keys")
    assert _row(top, "sim.dt")[1].startswith("`0.005`")
    assert _row(top, "sim.t_final")[1] == "`30.0` (experiment=paper; conf/config.yaml: `20.0`)"
    assert _row(top, "init.weights")[1].startswith("`100.0` (experiment=paper")
    assert _row(top, "sim.divergence_bound")[1] == "`1.0e6`"
    assert _row(top, "seed")[1] == "`0`"
    extrapolation = _section(page, "### learning=extrapolation")
    assert _row(extrapolation, "learning.points")[1] == "`25`"
    assert _row(extrapolation, "learning.eta_points")[1] == "`5.0`"
    arm = _section(page, "### system=single_link_arm")
    assert _row(arm, "system._target_")[1] == "`drcc_torch.models.systems.SingleLinkArm`"
    assert _row(arm, "system.gravity")[1] == "`4.905`"
    paper = _section(page, "### topology=paper")
    assert _row(paper, "topology.pinning")[1] == "`[1.0, 0.0, 0.0]`"
    vl = _section(page, "### learning=vl2010")
    assert (
        "Extends `learning=normalized_gradient`" in vl and _row(vl, "learning.alpha")[1] == "`10.0`"
    )


def test_every_target_names_an_existing_class_or_function(ref) -> None:
    for options in ref.options(ROOT / "conf").values():
        for opt in options:
            for row in opt.rows:
                if row.key.endswith("._target_"):
                    assert callable(get_object(row.value)), f"{opt.path}: {row.key} = {row.value}"


def test_the_comment_reader(ref, tmp_path: Path) -> None:
    """Line comments, their continuation lines, a comment block above a key, ``#`` inside quotes, nested
    keys, and the defaults list."""
    yaml = tmp_path / "x.yaml"
    yaml.write_text(
        "# @package _global_\n"
        "# What the option is,\n"
        "# on two lines.\n"
        "defaults:\n"
        "  - override /system: linear   # the plant\n"
        "  - _self_\n"
        "a: 1            # first\n"
        "                # and continued\n"
        "b: 'x # y'      # quoted hash\n"
        "# above c\n"
        "c: 3\n"
        "d:\n"
        "  e: [1, 2]     # nested\n"
        "  f:\n"
        "    - 1\n"
        "    - 2\n"
        "g: null\n"
    )
    c = ref.read_comments(yaml)
    assert c.global_package and c.description == "What the option is, on two lines."
    assert c.defaults == {"system": "the plant", "_self_": ""}
    assert c.meanings == {
        "defaults": "",
        "a": "first and continued",
        "b": "quoted hash",
        "c": "above c",
        "d": "",
        "d.e": "nested",
        "d.f": "",
        "g": "",
    }
    option = ref.read_option("experiment", yaml)
    assert [(r.key, r.value) for r in option.rows] == [
        ("a", "1"),
        ("b", "x # y"),
        ("c", "3"),
        ("d.e", "[1, 2]"),
        ("d.f", "[1, 2]"),
        ("g", "null"),
    ]
    assert option.selects == [("system", "linear")] and option.extends == []
