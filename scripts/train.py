"""Train the DRCC critics online and write results, trajectory and checkpoint to the Hydra run folder.

    python scripts/train.py                          # the paper's experiment (Sec. IV)
    python scripts/train.py experiment=vl2010        # the known-solution check
    python scripts/train.py -m critic=quadratic seed=0,1,2
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

sys.path.insert(0, os.getcwd())  # user classes named by _target_ may live beside where the run starts

from drcc_torch.cli import run_training  # noqa: E402

CONF = str(Path(__file__).resolve().parent.parent / "conf")


@hydra.main(version_base="1.3", config_path=CONF, config_name="config")
def main(cfg: DictConfig) -> None:
    run_training(cfg, Path(HydraConfig.get().runtime.output_dir))


if __name__ == "__main__":
    main()
