"""Problems with known optimal solutions: VL2010's V* (DESIGN §8) and the LQR Riccati solution."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import torch

from conftest import make_cfg
from drcc_torch.workflow.config import build_experiment

VL_OPT = np.array([0.5, 1.0, 0.0])


def _weights(overrides):
    rollout = build_experiment(make_cfg(overrides)).run()
    assert not rollout.diverged.any()
    return rollout, rollout.final_params[0, 0].numpy()


def test_vl2010_converges_on_a_shorter_horizon():
    """40 s at dt = 0.02 already brings the weights within 0.01 of V* (and below 0.1 by 20 s)."""
    rollout, w = _weights(
        ["experiment=vl2010", "sim.t_final=40", "sim.dt=0.02", "sim.log_every=50"]
    )
    t = rollout.t.numpy()
    w_20 = rollout.params[np.searchsorted(t, 20.0), 0, 0].numpy()
    assert np.abs(w_20 - VL_OPT).max() < 0.1
    assert np.abs(w - VL_OPT).max() < 0.01
    assert (
        np.abs(rollout.params[0, 0, 0].numpy() - VL_OPT).max() > 0.4
    )  # it did learn: started at 1s


@pytest.mark.slow
def test_vl2010_full_horizon_default():
    _, w = _weights(["experiment=vl2010"])
    assert np.abs(w - VL_OPT).max() < 0.01


def test_linear_follower_learns_the_riccati_solution():
    A = np.array([[0.0, 1.0], [-1.0, -1.0]])
    B = np.array([[0.0], [1.0]])
    P = scipy.linalg.solve_continuous_are(A, B, np.eye(2), np.eye(1))
    expected = np.array([P[0, 0], P[1, 1], 2 * P[0, 1]])  # basis [E1², E2², E1E2]
    _, w = _weights(
        [
            "experiment=vl2010",
            "system=linear",
            f"system.A={A.tolist()}",
            f"system.B={B.tolist()}",
            "sim.t_final=60",
            "sim.dt=0.02",
            "sim.log_every=50",
        ]
    )
    np.testing.assert_allclose(w, expected, atol=1e-4)


def test_linear_follower_autograd_regressor_matches_analytic_run():
    common = ["experiment=vl2010", "system=linear", "sim.t_final=5", "sim.dt=0.02"]
    a = build_experiment(make_cfg(common + ["learning.regressor=analytic"])).run()
    b = build_experiment(make_cfg(common + ["learning.regressor=autograd"])).run()
    torch.testing.assert_close(a.params, b.params, rtol=0, atol=1e-10)
