"""What a run leaves in its output folder (DESIGN §6): ``results.json``, ``trajectory.npz``, ``checkpoint.pt``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from drcc_torch.experiment import Experiment
from drcc_torch.trainer import Rollout

__all__ = ["results_dict", "write_run"]


def results_dict(rollout: Rollout) -> dict:
    """The content of ``results.json``."""
    return {
        "batch_size": rollout.batch_size,
        "num_agents": rollout.num_agents,
        "t_final": float(rollout.t[-1]),
        "critic_params": rollout.final_params.cpu().tolist(),
        "diverged": rollout.diverged.cpu().tolist(),
        "diverged_at": [None if np.isnan(v) else v for v in rollout.diverged_at.cpu().tolist()],
        "metrics": {k: v.cpu().tolist() for k, v in rollout.metrics.items()},
        "stats": rollout.stats,
    }


def write_run(out_dir: str | Path, experiment: Experiment, rollout: Rollout) -> dict[str, Path]:
    """Writes the three files of DESIGN §6 to ``out_dir``; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"results": out / "results.json", "trajectory": out / "trajectory.npz", "checkpoint": out / "checkpoint.pt"}
    paths["results"].write_text(json.dumps(results_dict(rollout), indent=1))
    np.savez_compressed(paths["trajectory"], **{k: v.cpu().numpy() for k, v in rollout.trajectory().items()})
    critic = experiment.field.critic
    torch.save(
        {
            "config": experiment.config,
            "critic_class": f"{type(critic).__module__}.{type(critic).__qualname__}",
            "critic_state": critic.state_dict(),
            "params": rollout.final_params.cpu(),
            "state": rollout.final_state.cpu(),
            "t": float(rollout.t[-1]),
            "diverged": rollout.diverged.cpu(),
        },
        paths["checkpoint"],
    )
    return paths
