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
