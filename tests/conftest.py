"""Shared fixtures: configs composed from the package's own ``conf/`` with Hydra's compose API."""

from __future__ import annotations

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
