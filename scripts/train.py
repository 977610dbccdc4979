"""Train the DRCC critics online and write results, trajectory, checkpoint, TensorBoard logs and figures.

    python scripts/train.py                          # the paper's experiment (Sec. IV)
    python scripts/train.py experiment=vl2010        # the known-solution check
    python scripts/train.py -m critic=quadratic seed=0,1,2 hydra/launcher=joblib
    python scripts/train.py resume=outputs/DATE/TIME sim.t_final=60   # continue a run
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

sys.path.insert(0, os.getcwd())  # user classes named by _target_ may live beside where the run starts

from drcc_torch.workflow.api import run_overrides  # noqa: E402
from drcc_torch.workflow.train import run_training  # noqa: E402

CONF = str(Path(__file__).resolve().parent.parent / "conf")


def _with_resumed_overrides(argv: list[str]) -> list[str]:
    """``resume=DIR``: the continued run is composed from DIR's own overrides, then this command's."""
    resume = [a for a in argv if a.startswith("resume=")]
    if not resume or resume[-1] in ("resume=null", "resume="):
        return argv
    run_dir = resume[-1].split("=", 1)[1]
    if not (Path(run_dir) / ".hydra" / "overrides.yaml").is_file():
        print(f"error: invalid config: resume: {run_dir} is not a run folder of scripts/train.py", file=sys.stderr)
        sys.exit(2)
    previous, _ = run_overrides(run_dir)
    return argv[:1] + previous + argv[1:]


@hydra.main(version_base="1.3", config_path=CONF, config_name="config")
def main(cfg: DictConfig) -> None:
    hc = HydraConfig.get()
    run_training(cfg, Path(hc.runtime.output_dir), list(hc.overrides.task))


if __name__ == "__main__":
    sys.argv = _with_resumed_overrides(sys.argv)
    main()
