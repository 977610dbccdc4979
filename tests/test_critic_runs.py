"""Critics in full runs: a user's critic by _target_, the MLP batched, polynomial and MLP on VL2010."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import torch

import drcc_torch
from drcc_torch.errors import ConfigError
from conftest import make_cfg, train
from drcc_torch.workflow.config import build_experiment

ROOT = Path(__file__).resolve().parents[1]


def doc_block(page: str, lang: str, containing: str) -> str:
    """The fenced ``lang`` block of a docs page that contains ``containing``."""
    for kind, body in re.findall(
        r"```(\w+)\n(.*?)```", (ROOT / "docs" / page).read_text(), flags=re.S
    ):
        if kind == lang and containing in body:
            return body
    raise AssertionError(f"docs/{page}: no {lang} block with {containing!r}")


def test_user_critic_by_target_learns_vl2010(tmp_path, monkeypatch):
    """Exactly the worked example of docs/custom_critic.md."""
    work = tmp_path / "work"
    (work / "conf" / "critic").mkdir(parents=True)
    (work / "my_critics.py").write_text(
        doc_block("custom_critic.md", "python", "class DiagonalCritic")
    )
    (work / "conf" / "critic" / "diagonal.yaml").write_text(
        doc_block("custom_critic.md", "yaml", "DiagonalCritic")
    )
    out = tmp_path / "out"
    proc = train(
        out,
        "experiment=vl2010",
        "critic=diagonal",
        "sim.t_final=40",
        "sim.dt=0.02",
        cwd=work,
        extra=["--config-dir", str(work / "conf")],
    )
    assert proc.returncode == 0, proc.stderr
    w = np.array(json.loads((out / "results.json").read_text())["critic_params"][0][0])
    np.testing.assert_allclose(w, [0.5, 1.0], atol=0.02)  # V* = 0.5 x1² + x2² has no cross term
    monkeypatch.syspath_prepend(
        str(work)
    )  # the user's module must be importable to load the run back
    with pytest.raises(
        ConfigError, match=r"critic._target_=my_critics.DiagonalCritic.*trust=\[my_critics\]"
    ):
        drcc_torch.load_run(out)  # a folder's own classes load only when trusted
    run = drcc_torch.load_run(out, trust=["my_critics"])
    E = torch.tensor([[0.3, -0.2]], dtype=torch.float64)
    assert float(run.value(E)) == pytest.approx(w[0] * 0.09 + w[1] * 0.04)


def test_mlp_batch_of_64_equals_runs_of_one():
    exp = build_experiment(
        make_cfg(
            [
                "experiment=vl2010",
                "critic=mlp",
                "batch.size=64",
                "init.state=[-1,1]",
                "sim.t_final=0.2",
                "sim.dt=0.02",
            ]
        )
    )
    assert exp.params_init.shape == (64, 1, 336)
    together = exp.run()
    assert not together.diverged.any()
    assert (together.params[-1] - together.params[0]).abs().max() > 1e-6  # it learned something
    for b in range(64):
        single = exp.with_initial_states(exp.x_init[b : b + 1]).run()
        torch.testing.assert_close(single.params[:, 0], together.params[:, b], rtol=0, atol=1e-12)
        torch.testing.assert_close(single.x[:, 0], together.x[:, b], rtol=0, atol=1e-12)


POLY_VL2010 = [
    "experiment=vl2010",
    "critic=polynomial",
    "critic.degree=4",
    "init.state=[[0.3,0.3]]",
    "excitation.amplitude=1.5",
    "learning.alpha=20",
    "sim.t_final=600",
    "excitation.t_end=580",
]


@pytest.mark.slow
def test_polynomial_degree4_learns_vstar_on_vl2010():
    """About 5 minutes: the quartic directions are weakly excited, so the probe runs long and a little larger."""
    r = build_experiment(make_cfg(POLY_VL2010)).run()
    w = r.final_params[0, 0].numpy()
    np.testing.assert_allclose(w[:3], [0.5, 1.0, 0.0], atol=0.02)
    assert np.abs(w[3:]).max() < 0.02


def _relative_rms_on_grid(value, vstar, points: int = 41) -> float:
    g = torch.linspace(-1.0, 1.0, points, dtype=torch.float64)
    E = torch.cartesian_prod(g, g)
    err = value(E) - vstar(E)
    return float(err.pow(2).mean().sqrt() / vstar(E).pow(2).mean().sqrt())


@pytest.mark.slow
def test_mlp_pd_learns_vstar_on_vl2010(tmp_path):
    """About 3 minutes: the experiment's own defaults (law (23), α = 10, 80 s probe, 150 s). Seed 1, because
    seed 0's initial network happens to be within 10 % of V* already; seed 1's starts 93 % off."""
    overrides = ["experiment=vl2010", "critic=mlp_pd", "seed=1"]
    proc = train(tmp_path, *overrides, "logger=none")
    assert proc.returncode == 0, proc.stderr
    run = drcc_torch.load_run(tmp_path)
    vstar = lambda E: 0.5 * E[:, 0] ** 2 + E[:, 1] ** 2  # noqa: E731
    assert _relative_rms_on_grid(run.value, vstar) < 0.15
    # the start is no answer already: V̂ at t = 0 is off by more than half
    exp = build_experiment(make_cfg(overrides))
    theta0 = exp.params_init[0, 0]
    assert (
        _relative_rms_on_grid(lambda E: exp.field.critic.value(E, theta0.expand(len(E), -1)), vstar)
        > 0.5
    )
    results = json.loads((tmp_path / "results.json").read_text())
    assert (
        results["metrics"]["tracking_error_final"][0][0] < 1e-6
    )  # the closed loop reached the origin
    assert results["diverged"] == [False]
