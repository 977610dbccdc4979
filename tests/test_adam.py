"""learning=adam: torch.optim.Adam's update, applied once per integrator step to ½e²."""

from __future__ import annotations

import numpy as np
import torch

from conftest import make_cfg
from drcc_torch.workflow.config import build_experiment
from drcc_torch.models.learning import Adam


def test_functional_adam_equals_torch_optim_adam():
    gen = torch.Generator().manual_seed(0)
    theta0 = torch.randn(4, 3, 5, generator=gen, dtype=torch.float64)
    grads = [torch.randn(4, 3, 5, generator=gen, dtype=torch.float64) for _ in range(25)]
    ref = theta0.clone().requires_grad_(True)
    opt = torch.optim.Adam([ref], lr=0.05, betas=(0.8, 0.99), eps=1e-6)
    law = Adam(lr=0.05, betas=(0.8, 0.99), eps=1e-6)
    theta, state = theta0.clone(), law.init_state(theta0)
    for g in grads:
        ref.grad = g.clone()
        opt.step()
        theta, state = law.update(theta, g, state)
    torch.testing.assert_close(theta, ref.detach(), rtol=0, atol=1e-12)
    assert state[2].shape == (4, 3, 1) and bool((state[2] == 25).all())


def test_adam_learns_vl2010_quadratic():
    exp = build_experiment(
        make_cfg(
            [
                "experiment=vl2010",
                "learning=adam",
                "learning.lr=0.01",
                "sim.t_final=40",
                "sim.dt=0.02",
            ]
        )
    )
    r = exp.run()
    w = r.final_params[0, 0].numpy()
    np.testing.assert_allclose(w, [0.5, 1.0, 0.0], atol=0.02)
    assert np.abs(r.params[0, 0, 0].numpy() - [0.5, 1.0, 0.0]).max() > 0.4


def test_a_version_2_checkpoint_of_an_adam_run_continues_it_exactly(tmp_path):
    """Version 2 kept Adam's moments beside the joint state, its update count one number; version 3 keeps them
    in the joint state's last slot, the count one per element and follower. A version-2 checkpoint (rewritten
    here from a version-3 one as version 2 wrote it) resumes as the run that was not interrupted."""
    import json

    from drcc_torch.workflow.io import CHECKPOINT_VERSION, migrate
    from drcc_torch.workflow.train import run_training

    common = [
        "experiment=vl2010",
        "learning=adam",
        "learning.lr=0.01",
        "logger=none",
        "progress=false",
        "ablation.frozen=false",
        "sim.dt=0.02",
        "checkpoint.every=null",
        "batch.size=2",
        "init.state=[-1,1]",
    ]
    full, first, resumed = tmp_path / "full", tmp_path / "first", tmp_path / "resumed"
    run_training(make_cfg(common + ["sim.t_final=2"]), full)
    run_training(make_cfg(common + ["sim.t_final=1"]), first)
    path = first / "checkpoint.pt"
    ckpt = torch.load(path, weights_only=True)
    assert ckpt["version"] == CHECKPOINT_VERSION == 3
    m, v, count = ckpt["run_state"]["y"][4]
    assert count.shape == (2, 1, 1) and bool((count == 50).all())  # 1 s of 0.02 s steps
    old = dict(ckpt, version=2)
    old["run_state"] = dict(ckpt["run_state"], opt=[m, v, count[0, 0, 0].clone()])
    old["run_state"]["y"] = [*ckpt["run_state"]["y"][:4], []]
    torch.save(old, path)
    again = migrate(torch.load(path, weights_only=True))
    for a, b in zip(again["run_state"]["y"][4], (m, v, count)):
        assert torch.equal(a, b)
    run_training(make_cfg(common + [f"resume={first}", "sim.t_final=2"]), resumed)
    a, b = (json.loads((p / "results.json").read_text()) for p in (full, resumed))
    np.testing.assert_allclose(b["critic_params"], a["critic_params"], rtol=0, atol=1e-12)
    first_params = json.loads((first / "results.json").read_text())["critic_params"]
    assert (
        np.abs(np.subtract(a["critic_params"], first_params)).max() > 1e-3
    )  # it learned after t = 1
