"""The Python API (#38 item 8): ``compose`` without global side effects, ``Experiment.replace`` of the horizon and
step, ``train`` returning the run it wrote (its trajectory and figures)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import drcc_torch
from drcc_torch.errors import ConfigError

SHORT = ["logger=none", "sim.t_final=0.5", "ablation.baselines=[]", "progress=false"]


def test_compose_leaves_torch_s_generator_and_threads_as_they_were():
    """What the build draws (a network's initial weights, initial states in a range) comes from ``seed``,
    the same on every call and equal to what the command line's seeded build draws (``runtime=True``); the
    caller's generator state and thread count are untouched unless ``runtime=True``."""
    overrides = [*SHORT, "critic=mlp", "batch.size=3", "init.state=[-1,1]", "seed=7"]
    threads = torch.get_num_threads()
    torch.manual_seed(12345)
    state = torch.get_rng_state()
    a = drcc_torch.compose(overrides)
    b = drcc_torch.compose(overrides)
    assert torch.equal(torch.get_rng_state(), state) and torch.get_num_threads() == threads
    assert torch.equal(a.params_init, b.params_init) and torch.equal(a.x_init, b.x_init)
    assert float(a.params_init.std()) > 0.01 and float(a.x_init.abs().max()) <= 1.0  # drawn
    other = drcc_torch.compose([*overrides[:-1], "seed=8"])
    assert not torch.equal(other.params_init, a.params_init)
    try:
        c = drcc_torch.compose([*overrides, "torch_threads=2"], runtime=True)
        assert torch.get_num_threads() == 2
        assert not torch.equal(torch.get_rng_state(), state)  # the global seed, as the command line
        assert torch.equal(c.params_init, a.params_init)
    finally:
        torch.set_num_threads(threads)


def test_replace_changes_the_horizon_and_step_checked():
    exp = drcc_torch.compose(SHORT)
    longer = exp.replace(t_final=1.0)
    assert longer.settings.t_final == 1.0 and longer.settings.num_steps == 200
    assert exp.settings.t_final == 0.5  # the original is unchanged
    coarse = exp.replace(dt=0.01, t_final=1.0)
    assert coarse.settings.num_steps == 100
    rollout = coarse.run()
    assert float(rollout.t[-1]) == pytest.approx(1.0, abs=1e-12)
    with pytest.raises(ConfigError, match="dt: must divide t_final"):
        exp.replace(dt=0.03)
    with pytest.raises(ConfigError, match="t_final: must be a positive finite number"):
        exp.replace(t_final=-1.0)


def test_train_returns_the_run_it_wrote(tmp_path):
    run = drcc_torch.train([*SHORT, "checkpoint.every=null"], tmp_path / "run")
    assert isinstance(run, drcc_torch.LoadedRun) and run.rollout is not None
    assert torch.equal(run.params, run.rollout.final.y[1].to(run.params))
    traj = run.trajectory
    np.testing.assert_allclose(traj["x"], run.rollout.x.numpy(), rtol=0, atol=0)
    assert traj["t"][-1] == pytest.approx(0.5)
    assert (tmp_path / "run" / "results.json").is_file() and run.paths
    loaded = drcc_torch.load_run(tmp_path / "run")  # the same folder read back: the same weights
    assert torch.equal(loaded.params, run.params)
    figures = run.figures()
    assert list(figures) == [
        "tracking",
        "consensus_errors",
        "critic_weights",
        "control_inputs",
        "tracking_error_uncertainty",
    ]
    import matplotlib.pyplot as plt

    for fig in figures.values():
        assert fig.axes
        plt.close(fig)
    with pytest.raises(IndexError):
        run.figures(batch=3)
