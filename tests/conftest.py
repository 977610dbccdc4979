"""Shared fixtures: configs composed from the package's own ``conf/`` with Hydra's compose API."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"


def make_cfg(overrides: list[str]) -> DictConfig:
    """The config ``scripts/train.py`` would see with these overrides."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        # the baselines (tests/test_baselines.py) are left out unless a test asks for them: they cost about one
        # more frozen run per training run
        return compose("config", overrides=["progress=false", "ablation.baselines=[]", *overrides])


@pytest.fixture(autouse=True)
def _one_thread():
    torch.set_num_threads(1)
    yield


def train(
    out: Path,
    *overrides: str,
    cwd: Path = ROOT,
    extra: list[str] | None = None,
    multirun: bool = False,
) -> subprocess.CompletedProcess:
    """Runs ``scripts/train.py`` in a subprocess with its output folder at ``out``."""
    where = f"hydra.sweep.dir={out}" if multirun else f"hydra.run.dir={out}"
    cmd = [
        sys.executable,
        str(ROOT / "scripts" / "train.py"),
        *(["-m"] if multirun else []),
        *(extra or []),
        where,
        "progress=false",
        # a single run leaves the baselines out unless a test asks (a multirun keeps them: the sweep tests
        # check job folders as a user's sweep writes them, baselines included)
        *([] if multirun else ["ablation.baselines=[]"]),
        *overrides,
    ]
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=900)


@pytest.fixture(scope="session")
def paper_run(tmp_path_factory):
    """The default ``python scripts/train.py`` (the paper experiment), run once per test session: with parallel
    workers (pytest-xdist), by the first worker that needs it, the others waiting for it and reading its folder
    and output (a default run is about 30 s here)."""
    from filelock import FileLock  # a dependency of torch's

    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent  # the session's folder, which every worker's own folder is in
    out, saved = root / "paper_run", root / "paper_run.json"
    with FileLock(str(root / "paper_run.lock")):
        if not saved.exists():
            out.mkdir()
            proc = train(out)
            saved.write_text(
                json.dumps(
                    {"returncode": proc.returncode, "stdout": proc.stdout, "stderr": proc.stderr}
                )
            )
        done = json.loads(saved.read_text())
    proc = subprocess.CompletedProcess(
        ["scripts/train.py"], done["returncode"], done["stdout"], done["stderr"]
    )
    assert proc.returncode == 0, proc.stderr
    return out, proc


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    """A short finished run's folder (tests copy it before they damage it)."""
    out = tmp_path_factory.mktemp("victim") / "run"
    proc = train(out, "logger=none", "sim.t_final=0.2")
    assert proc.returncode == 0, proc.stderr
    return out


def copy_run(src: Path, dst: Path) -> Path:
    """A copy of the run folder ``src`` at ``dst``."""
    import shutil

    shutil.copytree(src, dst)
    return dst


def resume_in_process(run_dir: Path, out: Path, *extra: str) -> None:
    """What ``train.py resume=DIR`` does, in this process: DIR's overrides (checked), then the command's."""
    from drcc_torch.workflow.cli import with_resumed_overrides
    from drcc_torch.workflow.train import run_training

    argv = with_resumed_overrides(["train.py", f"resume={run_dir}", *extra])
    run_training(make_cfg(argv[1:]), out)
