"""Shared fixtures: configs composed from the package's own ``conf/`` with Hydra's compose API."""

from __future__ import annotations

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
        return compose("config", overrides=["progress=false", *overrides])


@pytest.fixture(autouse=True)
def _one_thread():
    torch.set_num_threads(1)
    yield


def train(out: Path, *overrides: str, cwd: Path = ROOT, extra: list[str] | None = None, multirun: bool = False) -> subprocess.CompletedProcess:
    """Runs ``scripts/train.py`` in a subprocess with its output folder at ``out``."""
    where = f"hydra.sweep.dir={out}" if multirun else f"hydra.run.dir={out}"
    cmd = [sys.executable, str(ROOT / "scripts" / "train.py"), *(["-m"] if multirun else []), *(extra or []), where, "progress=false", *overrides]
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=900)


@pytest.fixture(scope="session")
def paper_run(tmp_path_factory):
    """The default ``python scripts/train.py`` (the paper experiment), run once per test session."""
    out = tmp_path_factory.mktemp("paper")
    proc = train(out)
    assert proc.returncode == 0, proc.stderr
    return out, proc
