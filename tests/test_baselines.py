"""Baselines beside a learned result (:mod:`drcc_torch.sim.baselines`): the Riccati gains against scipy and
hand-computed graph quantities, the controllers they make against the protocols they stand for, and what a run
folder reports."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.linalg
import torch

import drcc_torch
from drcc_torch.errors import ConfigError
from drcc_torch.models.layout import flip, join
from drcc_torch.sim import baselines
from drcc_torch.sim.state import joint_internal
from tests.conftest import make_cfg

#: the paper's arm (30) linearised at the origin, its input matrix and the paper's cost (DESIGN §7)
A = np.array([[0.0, 1.0], [-4.905, -0.2]])
B = np.array([[0.0], [0.1]])
Q, R = 10.0 * np.eye(2), np.array([[0.01]])
#: the paper's graph: d_i + g_i (row sums of the adjacency plus the pinning)
LC = np.array([0.1 + 0.1 + 1.0, 0.5 + 0.5, 0.4 + 0.4])

SHORT = ["logger=none", "sim.t_final=2", "ablation.frozen=false"]


def test_the_linearisation_and_the_gains_are_the_paper_arms():
    exp = drcc_torch.compose(SHORT)
    a, b = baselines.linearisation(exp)
    np.testing.assert_allclose(a, np.broadcast_to(A, (3, 2, 2)), rtol=0, atol=1e-12)
    np.testing.assert_allclose(b, np.broadcast_to(B, (3, 2, 1)), rtol=0, atol=1e-15)
    P = baselines.care_gains(exp)
    for i in range(3):
        want = scipy.linalg.solve_continuous_are(A, LC[i] * B, Q, R)
        np.testing.assert_allclose(P[i], want, rtol=1e-12)
    P0, c = baselines.zld_gain(exp)
    np.testing.assert_allclose(P0, scipy.linalg.solve_continuous_are(A, B, Q, R), rtol=1e-12)
    adjacency = np.array([[0.0, 0.1, 0.1], [0.5, 0.0, 0.5], [0.4, 0.4, 0.0]])  # (30)'s graph
    L = np.diag(adjacency.sum(1)) - adjacency + np.diag([1.0, 0, 0])
    assert c == pytest.approx(0.5 / np.linalg.eigvals(L).real.min(), rel=1e-12)
    assert c == pytest.approx(1.4719, abs=1e-4)  # Zhang, Lewis & Das's number for this graph: 1.47


@pytest.mark.parametrize("name", ["zld", "care"])
def test_a_baseline_critic_applies_its_protocol(name, monkeypatch):
    """At a random state, the frozen critic's control (21) is the protocol's: ZLD's ``−c K E_i`` with the
    common gain, or each follower's own LQR ``−(d_i + g_i) R⁻¹ Bᵀ P_i E_i``."""
    exp = drcc_torch.compose(SHORT)
    B_, N = exp.batch_size, 3
    captured = {}
    real = baselines.frozen_side_by_side

    def keep(experiment, params):
        captured["params"] = params
        return real(experiment, params)

    rollout = exp.run()
    monkeypatch.setattr(baselines, "frozen_side_by_side", keep)
    baselines.run_baselines(exp, rollout, (name,))
    (params,) = captured["params"]
    gen = torch.Generator().manual_seed(1)
    x = torch.randn(B_, N, 2, generator=gen, dtype=torch.float64)
    frozen = exp.frozen(params)
    y = list(frozen.initial_state())
    y[0] = x
    _, sig = frozen.field(0.7, joint_internal(tuple(y)))
    u = flip(join(sig.u))[0]  # (N, m)
    E = flip(join(sig.error))[0]  # (N, n)
    if name == "zld":
        P0, c = baselines.zld_gain(exp)
        K = np.linalg.solve(R, B.T @ P0)
        want = np.stack([-c * K @ E[i].numpy() for i in range(N)])
    else:
        P = baselines.care_gains(exp)
        want = np.stack([-LC[i] * np.linalg.solve(R, B.T @ P[i]) @ E[i].numpy() for i in range(N)])
    np.testing.assert_allclose(u.numpy(), want, rtol=1e-10, atol=1e-12)


def test_baselines_side_by_side_equal_their_separate_runs_and_the_mean_is_over_a_period():
    exp = drcc_torch.compose(["logger=none", "sim.t_final=15", "ablation.frozen=false"])
    rollout = exp.run()
    mean, window = baselines.learned_mean(exp, rollout)
    assert window == pytest.approx(4 * math.pi)  # the paper leader's period
    last = rollout.t >= rollout.t[-1] - 4 * math.pi - 1e-9
    torch.testing.assert_close(mean, rollout.params[last].mean(0), rtol=0, atol=0)
    together = baselines.run_baselines(exp, rollout)
    assert list(together) == list(baselines.NAMES)
    alone = exp.frozen(mean).run()
    for key in ("tracking_error_max_after_settle", "running_cost", "control_peak"):
        torch.testing.assert_close(
            together["learned_mean"].metrics[key], alone.metrics[key], rtol=1e-12, atol=1e-12
        )


def test_control_peak_is_the_largest_recorded_input_and_survives_a_resume(tmp_path):
    from drcc_torch.workflow.train import run_training

    common = ["logger=none", "checkpoint.every=null", "ablation.baselines=[]", "sim.dt=0.01"]
    full = run_training(make_cfg(common + ["sim.t_final=3"]), tmp_path / "full")["rollout"]
    peak = full.u.abs().amax((0, -1))
    torch.testing.assert_close(full.metrics["control_peak"], peak, rtol=0, atol=0)
    run_training(make_cfg(common + ["sim.t_final=1.5"]), tmp_path / "first")
    resumed = run_training(
        make_cfg(common + [f"resume={tmp_path / 'first'}", "sim.t_final=3"]), tmp_path / "second"
    )["rollout"]
    torch.testing.assert_close(resumed.metrics["control_peak"], peak, rtol=0, atol=1e-12)


def test_a_run_folder_reports_every_baseline(tmp_path, capsys):
    from drcc_torch.workflow.train import run_training

    run_training(
        make_cfg(
            ["logger=none", "sim.t_final=1", "checkpoint.every=null", "ablation.baselines=auto"]
        ),
        tmp_path,
    )
    res = json.loads((tmp_path / "results.json").read_text())
    assert set(res["metrics_baseline"]) == set(baselines.NAMES)
    for part in res["metrics_baseline"].values():
        assert {"tracking_error_final", "running_cost", "control_peak"} <= set(part)
    out = capsys.readouterr().out
    for name in ("learned", "frozen initial", *baselines.NAMES):
        (row,) = [r for r in out.splitlines() if r.startswith(f"  {name} ")]
        # the run ends before metrics.settle_time: no tracking after settling (nan), the peak a number
        assert row.split()[-3] == "nan" and float(row.split()[-1]) > 0, row
    assert "peak |u_i|" in out and "-inf" not in out


def test_baselines_can_be_chosen_or_turned_off():
    exp = drcc_torch.compose(["logger=none", "ablation.baselines=[care]"])
    assert exp.settings.baselines == ("care",)
    assert drcc_torch.compose(["logger=none", "ablation.baselines=[]"]).settings.baselines == ()
    assert (
        drcc_torch.compose(["logger=none", "batch.size=65", "init.state=[-1,1]"]).settings.baselines
        == ()
    )
    with pytest.raises(ConfigError, match="ablation.baselines"):
        drcc_torch.compose(["logger=none", "ablation.baselines=[lqr]"])


def test_a_batched_groups_baselines_are_each_jobs_own():
    """Two jobs that differ in the arm's gravity and the cost's Q, merged into one batch (a batched sweep's
    group): each element's baselines use its own linearisation and cost, and equal the job's separate ones."""
    from drcc_torch.workflow.batched import merge

    common = ["logger=none", "sim.t_final=1", "ablation.frozen=false"]
    jobs = [
        drcc_torch.compose([*common, "system.gravity=4.905", "cost.Q=10"]),
        drcc_torch.compose([*common, "system.gravity=9.81", "cost.Q=30"]),
    ]
    batch = merge(jobs)
    group = baselines.run_baselines(batch, batch.run(), ("zld", "care"))
    for j, job in enumerate(jobs):
        alone = baselines.run_baselines(job, job.run(), ("zld", "care"))
        for name in ("zld", "care"):
            for key in ("tracking_error_max_after_settle", "running_cost", "control_peak"):
                torch.testing.assert_close(
                    group[name].metrics[key][j : j + 1],
                    alone[name].metrics[key],
                    rtol=1e-10,
                    atol=1e-12,
                    equal_nan=True,
                )
    peaks = group["care"].metrics["control_peak"]
    assert (peaks[0] - peaks[1]).abs().min() > 1e-3  # the two jobs' gains differ
