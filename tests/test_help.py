"""Every entry point's ``--help``: exit status 0, every line within 80 columns, the program named as invoked,
no path that only a checkout has (a wheel holds the package and its configs, not scripts/, docs/ or the
README), and ``drcc-train``'s values, groups and launchers those of the composed config and of Hydra. The
console scripts other than ``drcc-train`` answer ``--help`` without importing torch (drcc_torch/commands.py).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

import drcc_torch
from drcc_torch.workflow.api import compose_config
from drcc_torch.workflow.cli import invoked_as

ROOT = Path(__file__).resolve().parents[1]
WIDTH = 80
#: what a wheel lacks: the checkout's folders and files beside the package
CHECKOUT_ONLY = re.compile(r"\b(scripts|docs|tests|benchmarks|reports)/|README\.md|DESIGN|\.ci/")
#: drcc-train's common keys, as its help lists them
COMMON = (
    "sim.t_final",
    "sim.dt",
    "batch.size",
    "seed",
    "checkpoint.every",
    "resume",
    "figures",
    "device",
)


def _console_script(target: str, argv0: str, *args: str) -> list[str]:
    """A command that runs ``module:function`` as its console script does: ``sys.argv[0]`` the script's path."""
    module, function = target.split(":")
    code = (
        f"import sys; sys.argv = [{argv0!r}, *sys.argv[1:]]; "
        f"from {module} import {function}; {function}()"
    )
    return [sys.executable, "-c", code, *args]


def _scripts() -> dict[str, str]:
    """``[project.scripts]`` of pyproject.toml: console script -> ``module:function``."""
    tomllib = pytest.importorskip("tomllib")
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]


def _run(cmd: list[str]) -> subprocess.CompletedProcess:
    # a wide terminal: argparse's layout must still stop at 80 columns
    env = {**os.environ, "COLUMNS": "200"}
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120, env=env)


def _checked(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode == 0, proc.stderr
    wide = [line for line in proc.stdout.splitlines() if len(line) > WIDTH]
    assert not wide, wide
    return proc.stdout


# -------------------------------------------------------------------------------------------- drcc-train


def _examples(text: str) -> list[str]:
    """The example commands of drcc-train's help (each under its ``#`` comment; a continued one by its first
    line)."""
    lines = text.split("== Examples ==\n")[1].split("\n\n")[0].splitlines()
    return [
        line[2:] for line in lines if line.startswith("  ") and not line.startswith(("  #", "   "))
    ]


@pytest.fixture(scope="module")
def train_help() -> str:
    """``drcc-train --help`` as the installed console script runs it."""
    return _checked(
        _run(_console_script(_scripts()["drcc-train"], "/usr/local/bin/drcc-train", "--help"))
    )


@pytest.mark.parametrize(
    "cmd, prog",
    [
        ([sys.executable, "scripts/train.py", "--help"], "python scripts/train.py"),
        ([sys.executable, str(ROOT / "scripts" / "train.py"), "-h"], "python scripts/train.py"),
        ([sys.executable, "-m", "drcc_torch", "--help"], "python -m drcc_torch"),
    ],
)
def test_the_train_help_names_the_program_as_invoked(cmd, prog):
    text = _checked(_run(cmd))
    assert text.startswith(f"usage: {prog} ")
    assert len(_examples(text)) == 5 and all(c.startswith(f"{prog}") for c in _examples(text))
    assert f'eval "$({prog} -sc install=bash)"' in text


def test_the_console_script_s_help(train_help):
    assert train_help.startswith("usage: drcc-train [-m] ")
    assert "is powered by Hydra" not in train_help
    assert len(_examples(train_help)) == 5
    assert all(c == "drcc-train" or c.startswith("drcc-train ") for c in _examples(train_help))
    assert not CHECKOUT_ONLY.search(train_help), CHECKOUT_ONLY.search(train_help)


def test_the_train_help_gives_the_composed_config_s_values(train_help):
    """The common keys with the values a run without overrides has (``sim.t_final=30.0``: the paper
    experiment's horizon, which overrides config.yaml's), and the values of a command's own overrides."""
    cfg = compose_config([], return_hydra_config=True)
    shown = dict(re.findall(r"^  ([a-z_.]+)=(\S+) ", train_help, re.M))
    assert set(COMMON) | {"experiment"} <= shown.keys()
    for key in COMMON:
        if key != "resume":
            assert shown[key] == str(OmegaConf.select(cfg, key)), key
    assert float(shown["sim.t_final"]) == cfg.sim.t_final == 30.0
    assert shown["experiment"] == cfg.hydra.runtime.choices.experiment == "paper"
    assert OmegaConf.select(cfg, "resume", default="missing") is None  # the key exists
    text = _checked(_run([sys.executable, "scripts/train.py", "experiment=vl2010", "--help"]))
    assert "\n  sim.t_final=150.0 " in text and "\n  experiment=vl2010 " in text


def test_the_train_help_lists_every_group_with_its_options(train_help):
    groups = sorted(
        p.name for p in (ROOT / "conf").iterdir() if p.is_dir() and p.name not in ("hydra",)
    )
    assert len(groups) == 12
    for group in groups:
        assert re.search(rf"^  {group} +\S", train_help, re.M), group  # a line on what it is
        options = sorted(p.stem for p in (ROOT / "conf" / group).glob("*.yaml"))
        assert f"\n{group}: {', '.join(options)}\n" in train_help  # Hydra's own list of the options


def test_the_train_help_s_launchers_are_hydra_s(train_help):
    """Every launcher the help names is an option of hydra/launcher (Hydra's list: conf/hydra/launcher/ and
    the installed plugins'), and each of conf/hydra/launcher/ is named."""
    section = train_help.split("== Launchers ==")[1].split("\n\n")[0]
    named = re.findall(r"^  (\w+) ", section, re.M)
    hydra_help = _run([sys.executable, "scripts/train.py", "--hydra-help"]).stdout  # Hydra's own
    line = next(x for x in hydra_help.splitlines() if x.startswith("hydra/launcher: "))
    options = set(line.split(": ", 1)[1].split(", "))
    assert len(named) >= 5 and set(named) <= options, (named, options)
    assert {p.stem for p in (ROOT / "conf" / "hydra" / "launcher").glob("*.yaml")} <= set(named)
    assert {"batched", "joblib"} <= set(named)


@pytest.mark.parametrize(
    "argv0, prog",
    [
        ("/venv/bin/drcc-train", "drcc-train"),
        ("drcc-train", "drcc-train"),
        ("scripts/train.py", "python scripts/train.py"),
        (str(ROOT / "scripts" / "train.py"), "python scripts/train.py"),  # the working folder: ROOT
        ("/elsewhere/train.py", "python train.py"),
        (str(ROOT / "drcc_torch" / "__main__.py"), "python -m drcc_torch"),
    ],
)
def test_the_program_as_invoked(argv0, prog, monkeypatch):
    monkeypatch.chdir(ROOT)
    assert invoked_as(argv0) == prog


# ------------------------------------------------- drcc-evaluate, drcc-summarize, drcc-plot, drcc-reproduce

#: runs a console script's function with ``--help`` and reports on its last line which heavy modules it imported
_PROBE = """
import json, sys
sys.argv = [{argv0!r}, "--help"]
from {module} import {function}
try:
    {function}()
    code = None
except SystemExit as exc:
    code = exc.code
heavy = [m for m in ("torch", "numpy", "hydra", "matplotlib", "drcc_torch.workflow.cli") if m in sys.modules]
print(json.dumps({{"code": code, "heavy": heavy}}))
"""


@pytest.mark.parametrize(
    "script", ["drcc-evaluate", "drcc-summarize", "drcc-plot", "drcc-reproduce"]
)
def test_a_console_script_s_help_is_short_and_imports_no_torch(script):
    module, function = _scripts()[script].split(":")
    probe = _PROBE.format(argv0=f"/venv/bin/{script}", module=module, function=function)
    proc = _run([sys.executable, "-c", probe])
    *text, report = proc.stdout.rstrip("\n").splitlines()
    report = json.loads(report)
    assert report == {"code": 0, "heavy": []}, (report, proc.stderr)
    proc.stdout = "\n".join(text)
    text = _checked(proc)
    assert text.startswith(f"usage: {script} ") and 5 <= len(text.splitlines()) <= 30
    assert not CHECKOUT_ONLY.search(text), CHECKOUT_ONLY.search(text)


@pytest.mark.parametrize("script", ["evaluate.py", "summarize.py", "reproduce_paper.py"])
def test_a_script_s_help(script):
    text = _checked(_run([sys.executable, f"scripts/{script}", "--help"]))
    assert text.startswith(f"usage: {script} ")


def test_evaluate_without_a_run_folder_prints_its_usage():
    proc = _run([sys.executable, "scripts/evaluate.py", "batch.size=2"])
    assert proc.returncode == 2 and proc.stderr.startswith("usage: evaluate.py run_dir=DIR ")


# -------------------------------------------------------------------------------------------- the package


def test_importing_the_package_imports_no_torch():
    """The package's names are imported when first used: ``import drcc_torch`` alone (as every console
    script's module does) leaves torch unimported, and every name of ``__all__`` is there."""
    code = "import sys, drcc_torch; print('torch' in sys.modules)"
    assert _run([sys.executable, "-c", code]).stdout.strip() == "False"
    assert all(getattr(drcc_torch, name) is not None for name in drcc_torch.__all__)
    assert set(drcc_torch.__all__) <= set(dir(drcc_torch))
    assert drcc_torch.compose is drcc_torch.workflow.api.compose
    with pytest.raises(AttributeError):
        drcc_torch.no_such_name  # noqa: B018
