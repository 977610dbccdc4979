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
    assert float(state[2]) == 25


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
