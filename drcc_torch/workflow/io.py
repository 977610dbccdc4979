"""What a run leaves in its output folder (DESIGN §6): ``results.json``, ``trajectory.npz``, ``checkpoint.pt``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import torch

from drcc_torch.sim.experiment import Experiment
from drcc_torch.sim.rollout import TRAJECTORY_KEYS, Rollout
from drcc_torch.sim.state import RunState, concat

__all__ = ["results_dict", "write_run", "read_checkpoint", "read_trajectory", "CHECKPOINT_VERSION"]

CHECKPOINT_VERSION = 1


def results_dict(rollout: Rollout) -> dict:
    """The content of ``results.json``: deterministic for a fixed config and seed (no timings)."""
    return {
        "batch_size": rollout.batch_size,
        "num_agents": rollout.num_agents,
        "t_final": float(rollout.t[-1]),
        "critic_params": rollout.final_params.cpu().tolist(),
        "diverged": rollout.diverged.cpu().tolist(),
        "diverged_at": [None if math.isnan(v) else v for v in rollout.diverged_at.cpu().tolist()],
        "metrics": {k: v.cpu().tolist() for k, v in rollout.metrics.items()},
        **({} if rollout.frozen is None else
           {"metrics_frozen": {k: v.cpu().tolist() for k, v in rollout.frozen.metrics.items()}}),
    }


def write_run(out_dir: str | Path, experiment: Experiment, rollout: Rollout, previous: dict | None = None) -> dict[str, Path]:
    """Writes DESIGN §6's files (and ``stats.json``, the timings) to ``out_dir``; returns their paths.

    Args:
        previous: the trajectory of the run this one continues (``resume``); it is prepended.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {name: out / f for name, f in (
        ("results", "results.json"), ("trajectory", "trajectory.npz"), ("checkpoint", "checkpoint.pt"), ("stats", "stats.json"),
    )}
    paths["results"].write_text(json.dumps(results_dict(rollout), indent=1))
    paths["stats"].write_text(json.dumps(rollout.stats, indent=1))
    traj = {k: v.cpu().numpy() for k, v in rollout.trajectory().items()}
    if previous is not None:
        # the previous run's last point is the resume time: off the log grid, or recorded again by this run
        keep = previous["t"] < previous["t"][-1] - 1e-12
        traj = {k: np.concatenate((previous[k][keep], traj[k])) for k in TRAJECTORY_KEYS}
    np.savez_compressed(paths["trajectory"], **traj)
    critic = experiment.field.critic
    torch.save(
        {
            "version": CHECKPOINT_VERSION,
            "config": experiment.config,
            "critic_class": f"{type(critic).__module__}.{type(critic).__qualname__}",
            "critic_state": critic.state_dict(),
            "params": rollout.final_params.cpu(),
            "state": rollout.final_state.cpu(),
            "t": float(rollout.t[-1]),
            "dt": experiment.settings.dt,
            "run_state": rollout.final.to("cpu").to_dict(),
            # the frozen-critic ablation's elements, to continue them with the run (ablation.frozen)
            "history": {k: v.cpu() for k, v in rollout.history.items()},
            **({} if rollout.frozen is None else {
                "frozen_run_state": rollout.frozen.final.to("cpu").to_dict(),
                "frozen_history": {k: v.cpu() for k, v in rollout.frozen.history.items()},
            }),
        },
        paths["checkpoint"],
    )
    return paths


def read_checkpoint(run_dir: str | Path) -> dict:
    """Loads ``checkpoint.pt`` of a run folder (CPU tensors)."""
    path = Path(run_dir) / "checkpoint.pt"
    if not path.is_file():
        raise FileNotFoundError(f"{run_dir}: no checkpoint.pt (is this a drcc_torch run folder?)")
    return torch.load(path, map_location="cpu", weights_only=False)


#: module paths of drcc_torch 0.1's flat layout, for the ``_target_`` of configs saved in older run folders
_MOVED = {
    "systems": "models.systems", "leaders": "models.leaders", "uncertainty": "models.uncertainty",
    "cost": "models.cost", "excitation": "models.excitation", "learning": "models.learning",
    "critics": "models.critics", "graph": "models.topology",
}
_INTEGRATORS = {"rk4": "drcc_torch.sim.integrators.RK4", "euler": "drcc_torch.sim.integrators.Euler"}


def upgrade_config(config: dict) -> dict:
    """A run folder's saved config in today's terms: ``_target_`` paths of the flat package layout moved to
    their subpackages, and ``integrator: {name: rk4}`` as a ``_target_`` (what runs of earlier versions
    saved), so that ``load_run`` and ``resume=`` still read them. Other configs come back unchanged."""

    def upgrade(node: object) -> object:
        if isinstance(node, list):
            return [upgrade(v) for v in node]
        if not isinstance(node, dict):
            return node
        out = {k: upgrade(v) for k, v in node.items()}
        target = out.get("_target_")
        if isinstance(target, str) and target.startswith("drcc_torch."):
            head, _, tail = target[len("drcc_torch."):].partition(".")
            if head in _MOVED:
                out["_target_"] = f"drcc_torch.{_MOVED[head]}.{tail}"
        return out

    config = upgrade(config)
    integrator = config.get("integrator")
    if isinstance(integrator, dict) and "_target_" not in integrator and integrator.get("name") in _INTEGRATORS:
        config["integrator"] = {"_target_": _INTEGRATORS[integrator["name"]]}
    return config


def read_trajectory(run_dir: str | Path) -> dict[str, np.ndarray]:
    with np.load(Path(run_dir) / "trajectory.npz") as f:
        return {k: f[k] for k in f.files}


def run_state_from_checkpoint(
    ckpt: dict, device: torch.device | str, dtype: torch.dtype
) -> tuple[RunState, dict[str, torch.Tensor] | None]:
    """The state to continue from and the run's history (``Rollout.history``; ``None`` in checkpoints
    older than it): the run's elements, followed by the frozen-critic ablation's where the checkpoint has them."""
    state = RunState.from_dict(ckpt["run_state"], device=device, dtype=dtype)
    history = ckpt.get("history")
    if "frozen_run_state" in ckpt:
        state = state.cat(RunState.from_dict(ckpt["frozen_run_state"], device=device, dtype=dtype))
        history = concat(history, ckpt["frozen_history"])
    return state, history
