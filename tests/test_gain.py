"""The gain of the least-squares laws (LEARNING.md §3, docs/learning.md "Gains that stay positive definite"):
its factor's rate against the gain's own equation, and a long run whose gain stays symmetric positive definite
and whose weights stay at the optimum."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from drcc_torch.models.learning import Extrapolation, LeastSquares, Points
from drcc_torch.workflow.config import build_experiment
from tests.conftest import make_cfg

VL = ["experiment=vl2010", "excitation=none", "ablation.frozen=false", "logger=none"]
VL_OPT = np.array([0.5, 1.0, 0.0])


def _oracle(L, phis, es, weights, nu, beta, bound):
    """``(θ̇, Γ̇)`` of one follower written from the law's equations: ``Γ = L Lᵀ``,
    ``θ̇ = −Σ w Γ Φ e / ρ``, ``Γ̇ = β·[tr Γ ≤ Γ̄] Γ − Σ w Γ Φ Φᵀ Γ / ρ²``, ``ρ = 1 + ν ΦᵀΓΦ``."""
    G = L @ L.T
    theta = np.zeros(len(L))
    rate = beta * (np.trace(G) <= bound) * G
    for phi, e, w in zip(phis, es, weights):
        rho = 1.0 + nu * phi @ G @ phi
        theta -= w * G @ phi * e / rho
        rate -= w * np.outer(G @ phi, G @ phi) / rho**2
    return theta, rate


def _factor(p, N, B, gen, scale=1.0):
    """Random well-conditioned factors, state-first ``(p, p, N, B)``."""
    L = torch.eye(p, dtype=torch.float64)[:, :, None, None] + 0.3 * torch.randn(
        p, p, N, B, generator=gen, dtype=torch.float64
    )
    return scale * L


@pytest.mark.parametrize(
    "p", [3, 20]
)  # components and a stacked tensor (a network's weights: the einsum path)
@pytest.mark.parametrize(
    "scale", [1.0, 3.0]
)  # tr Γ below and above the bound: forgetting on and off
def test_least_squares_factor_rate_gives_the_gain_rate(p, scale):
    N, B = 2, 3
    gen = torch.Generator().manual_seed(p)
    law = LeastSquares(eta=0.7, nu=0.05, beta=0.9, gain_bound=5.0 * p)
    L = _factor(p, N, B, gen, scale)
    phi = torch.randn(p, N, B, generator=gen, dtype=torch.float64)
    e = torch.randn(N, B, generator=gen, dtype=torch.float64)
    regressor = phi if p > 16 else tuple(phi.unbind(0))
    theta_rate, (L_rate,) = law.rates(e, regressor, (L,), None)
    theta_rate = torch.stack(list(theta_rate)) if isinstance(theta_rate, tuple) else theta_rate
    forgetting = []
    for n in range(N):
        for b in range(B):
            Lnb, Ldot = L[:, :, n, b].numpy(), L_rate[:, :, n, b].numpy()
            want_theta, want_gain = _oracle(
                Lnb, [phi[:, n, b].numpy()], [float(e[n, b])], [0.7], 0.05, 0.9, 5.0 * p
            )
            np.testing.assert_allclose(
                theta_rate[:, n, b].numpy(), want_theta, rtol=1e-12, atol=1e-12
            )
            np.testing.assert_allclose(
                Ldot @ Lnb.T + Lnb @ Ldot.T, want_gain, rtol=1e-11, atol=1e-11
            )
            forgetting.append(np.trace(Lnb @ Lnb.T) <= 5.0 * p)
    assert (
        all(forgetting) if scale == 1.0 else not any(forgetting)
    )  # both branches of the bound are exercised


def test_extrapolation_factor_rate_gives_the_gain_rate_with_the_points():
    p, N, B, M = 3, 2, 2, 4
    gen = torch.Generator().manual_seed(7)
    law = Extrapolation(points=M, eta=0.5, eta_points=5.0, nu=0.01, beta=1.0, gain_bound=10.0)
    L = _factor(p, N, B, gen)
    phi = torch.randn(
        p, N, (M + 1) * B, generator=gen, dtype=torch.float64
    )  # the state's tile first
    e = torch.randn(N, (M + 1) * B, generator=gen, dtype=torch.float64)
    points = Points(e, tuple(phi.unbind(0)), M)
    theta_rate, (L_rate,) = law.rates(e[:, :B], tuple(phi[:, :, :B].unbind(0)), (L,), points)
    theta_rate = torch.stack(list(theta_rate))
    weights = [0.5] + [5.0 / M] * M
    for n in range(N):
        for b in range(B):
            cols = [m * B + b for m in range(M + 1)]
            Lnb, Ldot = L[:, :, n, b].numpy(), L_rate[:, :, n, b].numpy()
            want_theta, want_gain = _oracle(
                Lnb,
                [phi[:, n, c].numpy() for c in cols],
                [float(e[n, c]) for c in cols],
                weights,
                0.01,
                1.0,
                10.0,
            )
            np.testing.assert_allclose(
                theta_rate[:, n, b].numpy(), want_theta, rtol=1e-12, atol=1e-12
            )
            np.testing.assert_allclose(
                Ldot @ Lnb.T + Lnb @ Ldot.T, want_gain, rtol=1e-11, atol=1e-11
            )


def test_gain_metrics_of_a_known_factor():
    law = LeastSquares()
    U = torch.tensor([[2.0, 1.0], [0.0, 0.5]], dtype=torch.float64).expand(
        1, 1, 2, 2
    )  # Γ = UᵀU = [[4, 2], [2, 1.25]]
    torch.testing.assert_close(
        law.gain_of(U)[0, 0], torch.tensor([[4.0, 2.0], [2.0, 1.25]], dtype=torch.float64)
    )
    metrics = law.gain_metrics((U,))
    eig = np.linalg.eigvalsh(np.array([[4.0, 2.0], [2.0, 1.25]]))
    assert float(metrics["gain_min_eig"]) == pytest.approx(eig[0], rel=1e-12)
    assert float(metrics["gain_asymmetry"]) < 1e-15


def test_the_gain_stays_symmetric_positive_definite_over_80_s():
    """VL2010 by extrapolation without a probe, coarse step, 80 s: integrating Γ itself, its antisymmetric
    rounding part grew as e^{βt} and the run diverged at 37-39 s; the factor keeps the weights at W*."""
    rollout = build_experiment(
        make_cfg(
            VL
            + [
                "learning=extrapolation",
                "learning.points=9",
                "sim.dt=0.05",
                "sim.log_every=20",
                "sim.t_final=80",
            ]
        )
    ).run()
    assert not bool(rollout.diverged.any())
    keep = rollout.t >= 10.0 - 1e-9
    assert (
        float(np.abs(rollout.params[keep, 0, 0].numpy() - VL_OPT).max()) < 1e-3
    )  # from 10 s to 80 s
    assert float(np.abs(rollout.final_params[0, 0].numpy() - VL_OPT).max()) < 1e-9
    assert float(rollout.metrics["gain_asymmetry"]) < 1e-14
    assert 1e-3 < float(rollout.metrics["gain_min_eig"])
    (U,) = rollout.final.y[4]
    assert (
        float(torch.trace((U.mT @ U)[0, 0])) <= 10.0 * 1.01
    )  # tr Γ held at the bound by the forgetting switch


def test_a_run_folder_reports_the_gain_in_results_and_tensorboard(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from drcc_torch.workflow.train import run_training

    run_training(
        make_cfg(
            VL
            + [
                "logger=tensorboard",
                "learning=least_squares",
                "sim.t_final=1",
                "sim.dt=0.02",
                "checkpoint.every=null",
            ]
        ),
        tmp_path,
    )
    res = json.loads((tmp_path / "results.json").read_text())
    ckpt = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    (U,) = ckpt["run_state"]["y"][4]  # public: Γ = UᵀU
    eig = np.linalg.eigvalsh((U.mT @ U).numpy())[..., 0]
    np.testing.assert_allclose(res["metrics"]["gain_min_eig"], eig, rtol=1e-10)
    assert 0 <= res["metrics"]["gain_asymmetry"][0][0] < 1e-15
    ea = EventAccumulator(str(tmp_path))
    ea.Reload()
    assert ea.Scalars("final/gain_min_eig_worst")[-1].value == pytest.approx(
        float(eig.min()), rel=1e-6
    )
    assert ea.Scalars("final/gain_asymmetry_worst")[-1].step == 1000
    for i in range(eig.shape[1]):  # per follower: its worst element
        assert ea.Scalars(f"final/gain_min_eig/agent{i + 1}")[-1].value == pytest.approx(
            float(eig[:, i].min()), rel=1e-6
        )


def test_a_checkpoint_that_held_the_gain_itself_continues_from_its_factor(tmp_path):
    """Version 1 integrated Γ; version 2 its factor. A version-1 checkpoint resumes from Γ's Cholesky factor and
    continues as the run that was not interrupted (to rounding); one whose Γ is indefinite is refused."""
    from drcc_torch.workflow.io import RunFolderError
    from drcc_torch.workflow.train import run_training

    common = VL + ["learning=least_squares", "sim.dt=0.02", "checkpoint.every=null"]
    full, first, resumed = tmp_path / "full", tmp_path / "first", tmp_path / "resumed"
    run_training(make_cfg(common + ["sim.t_final=2"]), full)
    run_training(make_cfg(common + ["sim.t_final=1"]), first)
    path = first / "checkpoint.pt"
    ckpt = torch.load(path, weights_only=True)
    (U,) = ckpt["run_state"]["y"][4]
    ckpt["version"], ckpt["run_state"]["y"][4] = 1, [U.mT @ U]  # what version 1 wrote: Γ
    torch.save(ckpt, path)
    run_training(make_cfg(common + [f"resume={first}", "sim.t_final=2"]), resumed)
    a, b = (json.loads((p / "results.json").read_text()) for p in (full, resumed))
    np.testing.assert_allclose(b["critic_params"], a["critic_params"], rtol=1e-9, atol=1e-12)
    ckpt["run_state"]["y"][4] = [-torch.eye(3, dtype=torch.float64).expand(1, 1, 3, 3)]
    torch.save(ckpt, path)
    with pytest.raises(RunFolderError, match="not positive definite"):
        run_training(make_cfg(common + [f"resume={first}", "sim.t_final=2"]), tmp_path / "refused")
