"""``scripts/train.py`` end to end: the paper experiment's defaults, the files of DESIGN §6, user classes."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest
import torch

from conftest import ROOT, make_cfg, train
from drcc_torch.workflow.io import read_trajectory

METRICS = (
    "tracking_error_final",
    "consensus_error_final",
    "tracking_error_max_after_settle",
    "iae",
    "control_energy",
    "hjb_residual_final",
)


def test_paper_default_tracks_within_bound(paper_run):
    """The default run (uncertainty on): no divergence, every follower within 0.3 of the leader for t ≥ 10 s."""
    out, _ = paper_run
    res = json.loads((out / "results.json").read_text())
    assert res["batch_size"] == 1 and res["num_agents"] == 3
    assert res["diverged"] == [False]
    settle = np.array(res["metrics"]["tracking_error_max_after_settle"])
    assert settle.shape == (1, 3)
    assert settle.max() < 0.3
    traj = read_trajectory(out)
    t = traj["t"]
    track = np.linalg.norm(traj["x"] - traj["x0"][:, :, None, :], axis=-1)
    assert track[t >= 10].max() < 0.3
    assert track[0].max() > 0.5  # the followers did start away from the leader


def test_run_folder_contents(paper_run):
    out, proc = paper_run
    res = json.loads((out / "results.json").read_text())
    for key in ("batch_size", "num_agents", "t_final", "critic_params", "diverged", "metrics"):
        assert key in res
    assert np.array(res["critic_params"]).shape == (1, 3, 3)
    for key in METRICS:
        assert np.array(res["metrics"][key]).shape == (1, 3)
    traj = read_trajectory(out)
    T = traj["t"].shape[0]
    assert {"t", "x", "x0", "error", "u", "params", "residual"} <= set(traj)
    assert (
        traj["x"].shape == (T, 1, 3, 2)
        and traj["params"].shape == (T, 1, 3, 3)
        and traj["u"].shape == (T, 1, 3, 1)
    )
    assert traj["t"][-1] == pytest.approx(res["t_final"])
    np.testing.assert_allclose(traj["params"][-1], res["critic_params"])
    ckpt = torch.load(out / "checkpoint.pt", weights_only=False)
    np.testing.assert_allclose(ckpt["params"].numpy(), res["critic_params"])
    # the printed table: one row per follower with its weights and tracking error
    for i, row in enumerate(res["critic_params"][0]):
        assert f"{row[0]:8.4f}" in proc.stdout
        assert f"{res['metrics']['tracking_error_final'][0][i]:.4e}" in proc.stdout


def test_table_shows_known_optimum(tmp_path):
    proc = train(tmp_path, "experiment=vl2010", "sim.t_final=2", "sim.dt=0.02")
    assert proc.returncode == 0, proc.stderr
    assert "optimum" in proc.stdout and "0.5000,   1.0000,   0.0000" in proc.stdout


def test_command_line_group_override_beats_experiment():
    cfg = make_cfg(["experiment=vl2010", "system=linear", "leader=paper"])
    assert cfg.system._target_.endswith("LinearSystem")
    assert cfg.leader._target_.endswith("PaperLeader")
    assert cfg.learning.alpha == 10.0  # what the experiment sets survives


def _guide_example() -> str:
    """The system of docs/guide/extending.md, as the page shows it (its first Python block): the tests run
    exactly the code a user copies."""
    text = (ROOT / "docs" / "guide" / "extending.md").read_text()
    return text.split("```python\n", 1)[1].split("```", 1)[0]


USER_MODULE = _guide_example()


def test_user_system_by_target_from_outside_the_package(tmp_path):
    """A class in the user's own module with its own YAML, joined by _target_ through --config-dir."""
    work = tmp_path / "work"
    (work / "myconf" / "system").mkdir(parents=True)
    (work / "my_systems.py").write_text(textwrap.dedent(USER_MODULE))
    (work / "myconf" / "system" / "double_integrator.yaml").write_text(
        "_target_: my_systems.DoubleIntegrator\ndrag: 0.5\n"
    )
    out = tmp_path / "out"
    proc = train(
        out,
        "experiment=vl2010",
        "system=double_integrator",
        "sim.t_final=30",
        "sim.dt=0.02",
        cwd=work,
        extra=["--config-dir", str(work / "myconf")],
    )
    assert proc.returncode == 0, proc.stderr
    log = (out / "train.log").read_text()
    assert "traced" in log and "goes on eagerly" not in log, (
        log
    )  # the guide's class keeps the fast path
    res = json.loads((out / "results.json").read_text())
    # the LQR of the double integrator with drag 0.5 (Q = I, R = 1) from scipy
    import scipy.linalg

    P = scipy.linalg.solve_continuous_are(
        np.array([[0, 1], [0, -0.5]]), np.array([[0], [1]]), np.eye(2), np.eye(1)
    )
    w = np.array(res["critic_params"][0][0])
    np.testing.assert_allclose(w, [P[0, 0], P[1, 1], 2 * P[0, 1]], atol=0.05)
