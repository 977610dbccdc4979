"""Run folders: ones written by earlier versions (the flat package layout, ``integrator: {name: …}``) load."""

from __future__ import annotations

import torch

import drcc_torch
from drcc_torch.workflow.io import read_checkpoint, upgrade_config, write_run


def _older(config: dict) -> dict:
    """``config`` as drcc_torch 0.1 saved it: flat module paths and the integrator by name."""
    flat = {
        "models.systems": "systems",
        "models.leaders": "leaders",
        "models.topology": "graph",
        "models.critics": "critics",
        "models.learning": "learning",
        "models.uncertainty": "uncertainty",
        "models.cost": "cost",
        "models.excitation": "excitation",
    }
    old = {k: dict(v) if isinstance(v, dict) else v for k, v in config.items()}
    for group, node in old.items():
        if isinstance(node, dict) and isinstance(node.get("_target_"), str):
            for new, was in flat.items():
                node["_target_"] = node["_target_"].replace(
                    f"drcc_torch.{new}.", f"drcc_torch.{was}."
                )
    old["integrator"] = {"name": "rk4"}
    return old


def test_a_run_folder_of_the_flat_layout_loads(tmp_path):
    exp = drcc_torch.compose(["logger=none", "progress=false", "sim.t_final=0.2"])
    write_run(tmp_path, exp, exp.run())
    ckpt = read_checkpoint(tmp_path)
    old = _older(ckpt["config"])
    assert (
        old["system"]["_target_"] == "drcc_torch.systems.SingleLinkArm"
    )  # the rewrite did something
    assert upgrade_config(old) == ckpt["config"]
    new_run = drcc_torch.load_run(tmp_path)
    torch.save({**ckpt, "config": old}, tmp_path / "checkpoint.pt")
    old_run = drcc_torch.load_run(tmp_path)
    E, x = (
        torch.tensor([0.1, -0.2], dtype=torch.float64),
        torch.tensor([0.3, 0.1], dtype=torch.float64),
    )
    for agent in range(3):
        torch.testing.assert_close(
            old_run.value(E, agent=agent), new_run.value(E, agent=agent), rtol=0, atol=0
        )
        torch.testing.assert_close(
            old_run.control(E, x, agent=agent), new_run.control(E, x, agent=agent), rtol=0, atol=0
        )


def test_a_trajectory_renamed_past_its_checkpoint_is_trimmed_on_resume(tmp_path):
    """A kill between the trajectory's rename and the checkpoint's leaves a trajectory that runs past the
    checkpoint; the resumed run drops those points (it records them again), so its trajectory is the
    uninterrupted run's, with strictly increasing times."""
    import shutil

    import numpy as np

    from conftest import make_cfg
    from drcc_torch.workflow.io import read_trajectory
    from drcc_torch.workflow.train import run_training

    common = ["logger=none", "checkpoint.every=null", "ablation.frozen=false", "sim.dt=0.01"]
    for name, t_final in (("full", 2), ("first", 1), ("longer", 1.5)):
        run_training(make_cfg([*common, f"sim.t_final={t_final}"]), tmp_path / name)
    shutil.copy(tmp_path / "longer" / "trajectory.npz", tmp_path / "first" / "trajectory.npz")
    run_training(
        make_cfg([*common, f"resume={tmp_path / 'first'}", "sim.t_final=2"]), tmp_path / "resumed"
    )
    full, resumed = (read_trajectory(tmp_path / name) for name in ("full", "resumed"))
    assert (np.diff(resumed["t"]) > 0).all()
    np.testing.assert_array_equal(resumed["t"], full["t"])
    for key in ("x", "params", "u"):
        np.testing.assert_allclose(resumed[key], full[key], rtol=0, atol=1e-12)
