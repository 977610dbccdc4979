"""Write the configuration reference, docs/reference/configuration.md, from the YAML files of conf/.

    python scripts/config_reference.py            # (re)write the page
    python scripts/config_reference.py --check    # exit 1 if the committed page is out of date

The meanings are the YAML files' own comments: a key's line comment (``key: value  # meaning``, continued
on comment lines indented past the key), or a comment block right above the key; an option's description
is its file's leading comment block. PyYAML and OmegaConf drop comments, so they are read here by a small
indentation-aware line reader; the values come from OmegaConf, and the defaults of the top-level keys from
the config Hydra composes with no overrides (the default experiment applied).
tests/test_config_reference.py checks that the committed page is what this script writes, and that every
key has a meaning.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"
PAGE = ROOT / "docs" / "reference" / "configuration.md"
COMMAND = "python scripts/config_reference.py"

#: the component groups, in the order of conf/config.yaml's defaults list, then the experiment presets
GROUPS = (
    "system",
    "topology",
    "leader",
    "uncertainty",
    "critic",
    "cost",
    "learning",
    "excitation",
    "integrator",
    "logger",
    "experiment",
)
#: top-level nodes of conf/config.yaml that are not settings: the defaults list and Hydra's own config
NOT_SETTINGS = ("defaults", "hydra")

_KEY = re.compile(r"([A-Za-z_][\w]*)\s*:(?:\s+|$)(.*)$")
_PACKAGE = re.compile(r"#\s*@package\b")


# -- reading comments ------------------------------------------------------------------------------------


@dataclass
class Comments:
    """What a YAML file's comments say: its leading comment block, each key's meaning (dotted key as in
    the file), and the meaning of each entry of its defaults list (by group, ``override`` dropped)."""

    description: str = ""
    meanings: dict[str, str] = field(default_factory=dict)
    defaults: dict[str, str] = field(default_factory=dict)
    global_package: bool = False


def split_comment(text: str) -> tuple[str, str]:
    """``value  # comment`` -> ``("value", "comment")``: a ``#`` after whitespace, outside quotes."""
    quote = ""
    for i, ch in enumerate(text):
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or text[i - 1].isspace()):
            return text[:i].strip(), text[i + 1 :].strip()
    return text.strip(), ""


def read_comments(path: Path) -> Comments:
    """The comments of the YAML file ``path``, read line by line (see the module docstring)."""
    out = Comments()
    lines = path.read_text().splitlines()
    description: list[str] = []
    start = 0
    for start, line in enumerate(
        lines
    ):  # the leading block: comments and blank lines before any key
        stripped = line.strip()
        if stripped and not stripped.startswith("#"):
            break
        if _PACKAGE.match(stripped):
            out.global_package = True
        elif stripped:
            description.append(stripped[1:].strip())
    else:
        start = len(lines)
    out.description = " ".join(d for d in description if d)

    stack: list[
        tuple[int, str]
    ] = []  # (indent, key) of the mapping keys enclosing the current line
    pending: list[str] = []  # comment lines above the next key
    last: tuple[dict[str, str], str, int] | None = None  # where a continued line comment goes
    for line in lines[start:]:
        stripped = line.lstrip()
        indent = len(line) - len(stripped)
        if not stripped:
            pending, last = [], None
            continue
        if stripped.startswith("#"):
            text = stripped[1:].strip()
            if last is not None and indent > last[2] and not pending:
                table, key, _ = last
                table[key] = f"{table[key]} {text}".strip()
            else:
                pending.append(text)
                last = None
            continue
        while stack and stack[-1][0] >= indent:
            stack.pop()
        if stripped.startswith("-"):  # a list item: part of its key's value, or a defaults entry
            if stack and stack[0][1] == "defaults":
                item, comment = split_comment(stripped[1:].strip())
                name = item.split(":")[0].strip().removeprefix("override").strip().lstrip("/")
                out.defaults[name] = " ".join([*pending, comment]).strip()
                last = (out.defaults, name, indent) if comment else None
            else:
                last = None
            pending = []
            continue
        match = _KEY.match(stripped)
        if match is None:  # the continuation of a value spread over lines
            pending, last = [], None
            continue
        key, rest = match.groups()
        dotted = ".".join([*(k for _, k in stack), key])
        value, comment = split_comment(rest)
        out.meanings[dotted] = " ".join([*pending, comment]).strip()
        last = (out.meanings, dotted, indent) if comment else None
        pending = []
        if not value:  # a mapping (or a block list) follows
            stack.append((indent, key))
    return out


# -- the tables ------------------------------------------------------------------------------------------


@dataclass
class Row:
    key: str
    value: str
    meaning: str


@dataclass
class Option:
    """One YAML file of a config group."""

    group: str
    name: str
    path: Path
    description: str
    extends: list[str]
    selects: list[tuple[str, str]]
    rows: list[Row]


def fmt(value: Any) -> str:
    """A value as YAML's flow style writes it (``null``, ``true``, ``[1.0, 2.0]``, ``{low: 0}``)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(fmt(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {fmt(v)}" for k, v in value.items()) + "}"
    if isinstance(value, str):
        return value if value else '""'
    if isinstance(value, float) and math.isfinite(value) and value and not 1e-3 <= abs(value) < 1e5:
        # 1.0e6, 1.0e-8: as the YAML files write them (repr would give 1000000.0, 1e-08)
        mantissa, exponent = f"{value:.12e}".split("e")
        return f"{float(mantissa)!r}e{int(exponent)}"
    return repr(value)


def leaves(node: Any, prefix: str = "") -> dict[str, Any]:
    """Dotted key -> value of every leaf of a plain mapping (lists are values)."""
    if not isinstance(node, dict) or not node:
        return {prefix: node}
    out: dict[str, Any] = {}
    for k, v in node.items():
        out.update(leaves(v, f"{prefix}.{k}" if prefix else str(k)))
    return out


def _load(path: Path) -> dict:
    return OmegaConf.to_container(OmegaConf.load(path), resolve=False)


def _target_meaning(target: str) -> str:
    kind = "class" if target.rsplit(".", 1)[-1][:1].isupper() else "function"
    how = "builds from" if kind == "class" else "calls with"
    return f"the {kind} Hydra {how} this node's keys"


def read_option(group: str, path: Path) -> Option:
    """The rows of one option: its keys (group-prefixed unless the file is ``@package _global_``), values as
    written and meanings from its comments; ``_target_`` is described, not commented."""
    comments = read_comments(path)
    tree = _load(path)
    extends: list[str] = []
    selects: list[tuple[str, str]] = []
    for item in tree.pop("defaults", []) or []:
        if isinstance(item, str):
            if item != "_self_":
                extends.append(item)
        else:
            for k, v in item.items():
                selects.append((k.removeprefix("override").strip().lstrip("/"), str(v)))
    prefix = "" if comments.global_package else group
    rows = []
    for key, value in leaves(tree).items():
        last = key.rsplit(".", 1)[-1]
        meaning = comments.meanings.get(key, "")
        if last == "_target_" and not meaning:
            meaning = _target_meaning(str(value))
        rows.append(Row(f"{prefix}.{key}" if prefix else key, fmt(value), meaning))
    return Option(group, path.stem, path, comments.description, extends, selects, rows)


def options(conf: Path = CONF) -> dict[str, list[Option]]:
    """Every option of every group of :data:`GROUPS`, by name."""
    return {g: [read_option(g, p) for p in sorted((conf / g).glob("*.yaml"))] for g in GROUPS}


def composed(conf: Path = CONF) -> tuple[dict[str, Any], dict[str, str]]:
    """The config ``scripts/train.py`` runs with no overrides (without ``hydra``), and the option Hydra
    chose for each group."""
    with initialize_config_dir(config_dir=str(conf.resolve()), version_base="1.3"):
        cfg = compose("config", return_hydra_config=True)
    choices = {str(k): str(v) for k, v in cfg.hydra.runtime.choices.items()}
    tree = OmegaConf.to_container(cfg, resolve=False)
    tree.pop("hydra")
    return tree, choices


def top_level(conf: Path = CONF) -> tuple[list[Row], list[Row], dict[str, str]]:
    """The settings of conf/config.yaml (``key | default | meaning``, the default experiment applied), the
    groups' default options, and Hydra's choice of option for each group."""
    comments = read_comments(conf / "config.yaml")
    written = _load(conf / "config.yaml")
    for key in NOT_SETTINGS:
        written.pop(key, None)
    tree, choices = composed(conf)
    experiment = choices.get("experiment")
    preset = leaves(_load(conf / "experiment" / f"{experiment}.yaml")) if experiment else {}
    settings = []
    for key, value in leaves(written).items():
        default = f"`{fmt(value)}`"
        if key in preset:
            final = _get(tree, key)
            if final == value:
                default += f" (also set by experiment={experiment})"
            else:
                default = (
                    f"`{fmt(final)}` (experiment={experiment}; conf/config.yaml: `{fmt(value)}`)"
                )
        settings.append(Row(key, default, comments.meanings.get(key, "")))
    groups = []
    for group in GROUPS:
        chosen = choices.get(group, "")
        meaning = comments.defaults.get(group, "")
        groups.append(Row(group, chosen, meaning))
    return settings, groups, choices


def _get(tree: dict, key: str) -> Any:
    node: Any = tree
    for part in key.split("."):
        node = node[part]
    return node


# -- the page --------------------------------------------------------------------------------------------

_WORD_EDGE_UNDERSCORE = re.compile(r"(?<![A-Za-z0-9])_|_(?![A-Za-z0-9])")


def md(text: str) -> str:
    """``text`` as Markdown prose (and table cells): ``|``, ``*``, tag-like ``<`` and underscores that could
    start emphasis escaped, code spans (backticks) left as written."""
    parts = text.split("`")
    for i in range(0, len(parts), 2):  # outside code spans
        p = parts[i].replace("\\", "\\\\").replace("|", "\\|").replace("*", "\\*")
        p = re.sub(r"<(?=[A-Za-z/!?])", "&lt;", p)
        parts[i] = _WORD_EDGE_UNDERSCORE.sub(r"\\_", p)
    for i in range(1, len(parts), 2):
        parts[i] = parts[i].replace("|", "\\|")
    return "`".join(parts)


def _table(header: tuple[str, str, str], rows: list[Row], code_value: bool) -> list[str]:
    out = [f"| {' | '.join(header)} |", "|---|---|---|"]
    for r in rows:
        value = (f"`{r.value}`" if code_value else r.value).replace("|", "\\|")
        out.append(f"| `{r.key}` | {value} | {md(r.meaning)} |")
    return out


def render(conf: Path = CONF) -> str:
    """The page's Markdown."""
    settings, groups, choices = top_level(conf)
    by_group = options(conf)
    lines = [
        f"<!-- Generated by `{COMMAND}` from conf/; do not edit by hand. -->",
        "",
        "# Configuration reference",
        "",
        f"This page is generated from the YAML files of `conf/` by `{COMMAND}`: do not edit it by hand.",
        "The meanings are the files' own comments; to change the page, change `conf/` and run the command",
        "again (`tests/test_config_reference.py` fails while the page is out of date).",
        "",
        "Every key is set on the command line as `key=value` (`python scripts/train.py sim.t_final=10`),",
        "and a group's option as `group=option` (`critic=mlp`). A value `???` is filled in by the run from",
        "the built system and topology; `${...}` is an interpolation of another key.",
        "",
        "## Top-level keys",
        "",
        f"The defaults of a run with no overrides: `conf/config.yaml` with its default experiment"
        f" (`experiment={choices.get('experiment')}`) applied where that sets a key.",
        "",
        *_table(("key", "default", "meaning"), settings, code_value=False),
        "",
        "## Config groups",
        "",
        "The option of each group that a run with no overrides uses (an experiment preset may select"
        " others).",
        "",
        *_table(
            ("group", "default", "meaning"),
            [Row(g.key, g.value, f"{g.meaning} ([options](#{g.key}))") for g in groups],
            code_value=True,
        ),
    ]
    for group in GROUPS:
        meaning = next(r.meaning for r in groups if r.key == group)
        lines += ["", f"## {group}", ""]
        if meaning:
            lines += [md(meaning[0].upper() + meaning[1:]) + ".", ""]
        lines.append(f"Default: `{group}={choices.get(group)}`.")
        for opt in by_group[group]:
            lines += ["", f"### {group}={opt.name}", ""]
            text = f"`{opt.path.relative_to(conf.parent).as_posix()}`"
            if opt.description:
                text += f": {md(opt.description)}"
            lines.append(text)
            if opt.extends:
                base = ", ".join(f"`{group}={e}`" for e in opt.extends)
                lines += ["", f"Extends {base}: its keys, with those below changed or added."]
            if opt.selects:
                picked = ", ".join(f"`{g}={o}`" for g, o in opt.selects)
                lines += ["", f"Selects {picked}."]
            if opt.rows:
                lines += ["", *_table(("key", "value", "meaning"), opt.rows, code_value=True)]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--check", action="store_true", help="exit 1 if the page differs from what would be written"
    )
    parser.add_argument("--out", type=Path, default=PAGE, help=f"default: {PAGE.relative_to(ROOT)}")
    args = parser.parse_args(argv)
    text = render()
    if args.check:
        current = args.out.read_text() if args.out.is_file() else ""
        if current != text:
            print(f"{args.out} is out of date: run `{COMMAND}`", file=sys.stderr)
            return 1
        return 0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(f"wrote {args.out} ({len(text.splitlines())} lines)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
