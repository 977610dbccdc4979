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
    """A kill between a trajectory chunk's rename and the checkpoint's leaves a trajectory that runs past the
    checkpoint; the resumed run drops those points (it records them again), so its trajectory is the
    uninterrupted run's, with strictly increasing times: resumed into a new folder (``resume=DIR``) and in place
    (``resume=auto``, where the chunk past the checkpoint goes)."""
    import shutil

    import numpy as np

    from conftest import make_cfg
    from drcc_torch.workflow.io import read_trajectory, write_status
    from drcc_torch.workflow.train import run_training

    common = ["logger=none", "checkpoint.every=null", "ablation.frozen=false", "sim.dt=0.01"]
    for name, t_final in (("full", 2), ("first", 1), ("longer", 1.5), ("killed", 1)):
        run_training(make_cfg([*common, f"sim.t_final={t_final}"]), tmp_path / name)
    chunk = ("trajectory", "000000.npz")
    shutil.copy(tmp_path.joinpath("longer", *chunk), tmp_path.joinpath("first", *chunk))
    run_training(
        make_cfg([*common, f"resume={tmp_path / 'first'}", "sim.t_final=2"]), tmp_path / "resumed"
    )
    # in place: the next chunk renamed, the checkpoint still at t = 1 (the run killed between the renames)
    killed = tmp_path / "killed"
    with np.load(tmp_path.joinpath("longer", *chunk)) as f:
        past = f["t"] > 1 + 1e-9
        np.savez(killed / "trajectory" / "000001.npz", **{k: f[k][past] for k in f.files})
    write_status(killed, "interrupted", "killed", t=1.0, t_final=1.0)
    run_training(make_cfg([*common, "resume=auto", "sim.t_final=2"]), killed)
    assert sorted(p.name for p in (killed / "trajectory").iterdir()) == ["000000.npz", "000001.npz"]
    full = read_trajectory(tmp_path / "full")
    for resumed in (read_trajectory(tmp_path / "resumed"), read_trajectory(killed)):
        assert (np.diff(resumed["t"]) > 0).all()
        np.testing.assert_array_equal(resumed["t"], full["t"])
        for key in ("x", "params", "u"):
            np.testing.assert_allclose(resumed[key], full[key], rtol=0, atol=1e-12)


def test_periodic_checkpoints_write_each_recorded_point_once(tmp_path):
    """Every periodic checkpoint adds the points recorded since the last one as a chunk: the chunks hold each
    point once, in time order, and join to the trajectory of a run without periodic checkpoints."""
    import numpy as np

    from conftest import make_cfg
    from drcc_torch.workflow.io import read_trajectory
    from drcc_torch.workflow.train import run_training

    common = ["logger=none", "ablation.frozen=false", "sim.dt=0.01", "sim.t_final=2"]
    run_training(make_cfg([*common, "checkpoint.every=0.5"]), tmp_path / "chunked")
    run_training(make_cfg([*common, "checkpoint.every=null"]), tmp_path / "whole")
    chunks = sorted((tmp_path / "chunked" / "trajectory").iterdir())
    assert [p.name for p in chunks] == [
        f"00000{i}.npz" for i in range(4)
    ]  # at 0.5, 1, 1.5 and the end
    times = [np.load(p)["t"] for p in chunks]
    assert all(a[-1] < b[0] for a, b in zip(times, times[1:]))  # no point written twice
    whole, chunked = read_trajectory(tmp_path / "whole"), read_trajectory(tmp_path / "chunked")
    assert sum(len(t) for t in times) == len(whole["t"]) == 21  # t = 0, 0.1, …, 2
    for key, value in whole.items():
        np.testing.assert_array_equal(chunked[key], value, err_msg=key)
