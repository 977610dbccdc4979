"""Formulations in which an optimal value exists (LEARNING.md §2), the running cost and the safeguards."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import torch

from drcc_torch.errors import ConfigError
from drcc_torch.models.critics import QuadraticCritic
from drcc_torch.models.leaders import PaperLeader
from drcc_torch.models.layout import full
from drcc_torch.sim.state import joint_internal
from drcc_torch.workflow.config import build_experiment
from tests.conftest import make_cfg

VL = ["experiment=vl2010", "excitation=none", "ablation.frozen=false", "logger=none"]
A3 = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, -2.0, -1.5]]
B3 = [[0.0], [0.0], [1.0]]


def test_discounted_cost_learns_the_discounted_riccati_solution():
    """With ``γ``: ``AᵀP + PA − γP − PBBᵀP + I = 0``, the CARE of ``A − (γ/2) I``."""
    gamma = 0.5
    A = np.array(A3) - 0.5 * gamma * np.eye(3)
    P = scipy.linalg.solve_continuous_are(A, np.array(B3), np.eye(3), np.eye(1))
    rows, cols = np.triu_indices(3, 1)
    W = np.concatenate([np.diag(P), 2 * P[rows, cols]])
    undiscounted = scipy.linalg.solve_continuous_are(
        np.array(A3), np.array(B3), np.eye(3), np.eye(1)
    )
    assert np.abs(np.diag(undiscounted) - np.diag(P)).max() > 0.1  # the discount changes the answer
    for regressor in ("analytic", "autograd"):
        rollout = build_experiment(
            make_cfg(
                VL
                + [
                    "system=linear",
                    f"system.A={A3}",
                    f"system.B={B3}",
                    "init.state=[[1,1,1]]",
                    f"cost.discount={gamma}",
                    "learning=extrapolation",
                    f"learning.regressor={regressor}",
                    "sim.dt=0.02",
                    "sim.t_final=20",
                ]
            )
        ).run()
        assert np.abs(rollout.final_params[0, 0].numpy() - W).max() < 0.01 * np.abs(W).max(), (
            regressor
        )


def test_feedforward_keeps_a_follower_on_the_leader():
    """``F(x0) + G(x0) u_ff = ẋ0`` for the arms and the (consistent) paper leader, at any time."""
    exp = build_experiment(
        make_cfg(["logger=none", "cost.feedforward=known", "batch.size=2", "init.state=[-1,1]"])
    )
    f = exp.field
    y = joint_internal(exp.initial_state())
    for t in (0.0, 0.7, 3.1):
        _, _, x0, x0_rate, *_ = f._at(t, y)
        like = y[0][0]
        u_ff = f.feedforward(x0, x0_rate, like)
        xl = tuple(full(c, like) for c in x0)
        F, G = f.system.drift_sf(xl), f.system.input_matrix_sf(xl)
        for k in range(2):
            rate = full(F[k], like) + sum(full(g, like) * u for g, u in zip(G[k], u_ff))
            torch.testing.assert_close(rate, full(x0_rate[k], like), rtol=0, atol=1e-12)
    assert float(u_ff[0].abs().max()) > 1.0  # the arms need a real input to follow the leader


def test_exosystem_leader_is_the_papers_leader():
    """leader=paper_exosystem (v0' = S v0, x0 = C v0) gives (31)'s consistent x0(t) and ẋ0(t), in closed form
    and as integrated by the run."""
    exp = build_experiment(
        make_cfg(
            ["logger=none", "leader=paper_exosystem", "sim.t_final=3", "ablation.frozen=false"]
        )
    )
    exo, paper = exp.field.leader, PaperLeader()
    for t in (0.0, 1.3, 7.7):
        torch.testing.assert_close(exo.state(t), paper.state(t), rtol=0, atol=1e-12)
        torch.testing.assert_close(exo.rate(t), paper.rate(t), rtol=0, atol=1e-12)
    v = exp.run().final.y[2][0]  # the integrated exosystem state at t = 3 (RK4, dt = 0.005)
    torch.testing.assert_close(v, exo.exo_state(3.0), rtol=0, atol=1e-9)


def test_leader_observer_error_follows_its_linear_dynamics():
    """cost.feedforward=observer: the estimation errors ``ε_i = η_i − v0`` obey ``ε̇ = (I ⊗ S − κ H ⊗ I) ε``
    (``H = L + diag(c)``) from ``η_i(0) = 0``, so at ``t`` they equal ``expm(t (I ⊗ S − κ H ⊗ I)) ε(0)``, and
    they decay at ``κ λmin(Re eig H)``."""
    kappa, T = 2.0, 3.0
    exp = build_experiment(
        make_cfg(
            [
                "logger=none",
                "leader=paper_exosystem",
                "cost.feedforward=observer",
                f"cost.observer_gain={kappa}",
                f"sim.t_final={T}",
                "ablation.frozen=false",
            ]
        )
    )
    f = exp.field
    N, k = f.num_agents, f.leader.exo_dim
    H = f.topology.laplacian_np + np.diag(f.topology.pinning_np)
    S = f.leader.S.numpy()
    z0 = exp.initial_state()[2][0].numpy()
    assert z0.shape == (k + k * N,) and np.all(z0[k:] == 0)
    eps0 = np.tile(-z0[:k], N)  # per follower: η_i(0) − v0(0)
    eps = scipy.linalg.expm(T * (np.kron(np.eye(N), S) - kappa * np.kron(H, np.eye(k)))) @ eps0
    z = exp.run().final.y[2][0].numpy()
    v0 = z[:k]
    np.testing.assert_allclose(v0, scipy.linalg.expm(T * S) @ z0[:k], rtol=0, atol=1e-9)
    eta = z[k:].reshape(k, N).T  # η_{i,c} at k + c·N + i
    np.testing.assert_allclose((eta - v0).ravel(), eps, rtol=0, atol=1e-8)
    rate = kappa * np.linalg.eigvals(H).real.min()
    assert np.linalg.norm(eps) < 1.5 * np.exp(-rate * T) * np.linalg.norm(eps0) * np.sqrt(
        N
    )  # it converges


@pytest.mark.slow
def test_paper_cooperative_with_the_leader_observer_tracks_as_with_the_known_leader():
    """experiment=paper_cooperative with the followers estimating the leader (leader=paper_exosystem,
    cost.feedforward=observer, κ = 5): after settling the estimates have converged, and the tracking is the
    known leader's to 0.005; the frozen critic's worst error stays above 1.8x the learned one's."""
    known = build_experiment(make_cfg(["logger=none", "experiment=paper_cooperative"])).run()
    seen = build_experiment(
        make_cfg(
            [
                "logger=none",
                "experiment=paper_cooperative",
                "leader=paper_exosystem",
                "cost.feedforward=observer",
            ]
        )
    ).run()
    key = "tracking_error_max_after_settle"
    learned, reference = seen.metrics[key][0].numpy(), known.metrics[key][0].numpy()
    np.testing.assert_allclose(learned, reference, rtol=0, atol=0.005)
    assert learned.max() < 0.25
    assert seen.metrics_frozen[key][0].numpy().max() > 1.8 * learned.max()


@pytest.mark.slow
def test_paper_feedforward_preset_tracks_and_beats_its_frozen_critic():
    """experiment=paper_feedforward (weights 1, extrapolation, safeguards on): every follower below 0.3 after
    settling. The 3x target margin over the frozen critic is not reached (2.0x; docs/learning.md), and
    the safeguards act at most steps: what this test pins is what the preset achieves today."""
    rollout = build_experiment(make_cfg(["experiment=paper_feedforward", "logger=none"])).run()
    learned = rollout.metrics["tracking_error_max_after_settle"]
    frozen = rollout.metrics_frozen["tracking_error_max_after_settle"]
    assert float(learned.max()) < 0.3
    assert float(frozen.max()) > 2.0 * float(learned.max())
    assert (
        float(rollout.metrics["safeguard_rate"].min()) > 0.5
    )  # the bound and projection do the work


def test_running_cost_integrates_the_cost_after_settle():
    """VL2010 (one follower, c = 1, Q = I, R = 1): ``∫_{settle}^T (‖E‖² + u²) dt`` from the recorded trajectory."""
    exp = build_experiment(
        make_cfg(VL + ["sim.t_final=4", "metrics.settle_time=1", "sim.log_every=1", "sim.dt=0.005"])
    )
    rollout = exp.run()
    t = rollout.t.numpy()
    r = (rollout.error[:, 0, 0] ** 2).sum(-1).numpy() + (rollout.u[:, 0, 0] ** 2).sum(-1).numpy()
    keep = t >= 1.0 - 1e-12
    expected = np.trapezoid(r[keep], t[keep])
    assert expected > 0.01
    assert abs(float(rollout.metrics["running_cost"][0, 0]) - expected) < 1e-4 * expected


def test_projection_keeps_the_critic_positive_definite():
    critic = QuadraticCritic(3)
    gen = torch.Generator().manual_seed(0)
    params = (
        torch.randn(6, 4, 5, generator=gen, dtype=torch.float64) * 3
    )  # (p, N, B), many indefinite
    out = critic.project(params, 0.1)
    lam = torch.linalg.eigvalsh(critic.matrix(out.movedim(0, -1)))
    assert float(lam.min()) > 0.1 - 1e-12
    assert (
        float(torch.linalg.eigvalsh(critic.matrix(params.movedim(0, -1))).min()) < 0
    )  # there was work to do
    definite = critic.project(out, 0.1)
    torch.testing.assert_close(definite, out, rtol=0, atol=1e-12)  # a projection: idempotent


def test_safeguards_act_and_are_counted():
    """(23) with the literal leader turns a critic indefinite (DESIGN §7.2); projected, it stays ⪰ εI."""
    common = [
        "logger=none",
        "ablation.frozen=false",
        "leader=paper_literal",
        "sim.t_final=4",
        "learning.alpha=30",
    ]
    free = build_experiment(make_cfg(common)).run()
    guarded = build_experiment(
        make_cfg(common + ["learning.projection=1.0", "learning.weight_bound=150"])
    ).run()
    assert float(free.metrics["value_min_eig"].min()) < 1.0
    assert float(guarded.metrics["value_min_eig"].min()) >= 1.0 - 1e-9
    assert float(guarded.final_params.norm(dim=-1).max()) <= 150 + 1e-9
    assert float(guarded.metrics["safeguard_rate"].max()) > 0
    assert float(free.metrics["safeguard_rate"].max()) == 0


def test_projection_needs_a_quadratic_critic():
    with pytest.raises(ConfigError) as info:
        build_experiment(make_cfg(["critic=mlp", "learning.projection=0.1"]))
    assert info.value.key == "learning.projection"
    with pytest.raises(
        ConfigError, match="exosystem"
    ) as info:  # the observer estimates an exosystem leader
        build_experiment(make_cfg(["cost.feedforward=observer"]))
    assert info.value.key == "cost.feedforward"
    with pytest.raises(ConfigError) as info:
        build_experiment(make_cfg(["cost.discount=-1"]))
    assert info.value.key == "cost.discount"


@pytest.mark.slow
@pytest.mark.parametrize(
    "leader",
    [["cost.feedforward=known"], ["cost.feedforward=observer", "leader=paper_exosystem"]],
    ids=["known", "observer"],
)
def test_safeguards_and_feedforward_compiled_equal_eager(leader):
    common = [
        "logger=none",
        "ablation.frozen=false",
        "sim.t_final=0.3",
        *leader,
        "cost.discount=0.1",
        "init.weights=1",
        "learning=extrapolation",
        "learning.projection=0.6",
        "learning.weight_bound=1.5",
    ]
    eager = build_experiment(make_cfg(common)).run()
    compiled = build_experiment(make_cfg(common + ["sim.compile=true"])).run()
    np.testing.assert_allclose(compiled.params.numpy(), eager.params.numpy(), rtol=0, atol=1e-10)
    np.testing.assert_allclose(compiled.x.numpy(), eager.x.numpy(), rtol=0, atol=1e-10)
    for key in ("running_cost", "safeguard_rate"):
        np.testing.assert_allclose(
            compiled.metrics[key].numpy(), eager.metrics[key].numpy(), rtol=0, atol=1e-10
        )
    assert float(eager.metrics["safeguard_rate"].max()) > 0


def test_coupling_gain_scales_the_applied_control_and_its_cost_only():
    """``cost.coupling_gain = c``: the plant receives ``c·μ_i + u_ff`` and pays ``EᵀQE + c²(μᵀRμ + ...)``;
    the residual (22) (the greedy policy's HJB) and the regressor do not change."""
    terms = {}
    for c in (1.0, 2.5):
        exp = build_experiment(
            make_cfg(
                [
                    "logger=none",
                    "cost.feedforward=known",
                    "batch.size=2",
                    "init.state=[-1,1]",
                    f"cost.coupling_gain={c}",
                ]
            )
        )
        f = exp.field
        y = joint_internal(exp.initial_state())
        x, params, x0, x0_rate, _, error, F, G, *_ = f._at(0.3, y)
        u_ff = f.feedforward(x0, x0_rate, x[0])
        terms[c] = (
            f.learning_terms(error, params, F, G, x0_rate, None, "analytic", u_ff),
            u_ff,
            f.policy(error, params, G)[0],
            error,
            f,
        )
    (one, u_ff, mu, error, f), (two, *_) = terms[1.0], terms[2.5]
    torch.testing.assert_close(two.residual, one.residual, rtol=0, atol=0)
    for a, b in zip(two[2], one[2]):  # the regressor
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    torch.testing.assert_close(two.u[0], 2.5 * mu[0] + u_ff[0], rtol=1e-14, atol=1e-12)
    Q = 10.0 * (error[0] ** 2 + error[1] ** 2)
    torch.testing.assert_close(two.cost - Q, 2.5**2 * (one.cost - Q), rtol=1e-12, atol=1e-10)
    assert float((one.cost - Q).abs().max()) > 1.0  # a real control cost to scale


def test_the_network_threshold_is_the_linearised_networks_own():
    """The arms linearised at ``cos x1 = −½`` (where gravity destabilises), each follower's own Riccati design
    (input ``(d_i + g_i)B``, scipy): the network ``I⊗A − c·blkdiag((d_i + g_i) B K_i)(H⊗I)`` computed here by
    hand grows at ``c = 1`` and decays from the threshold on; at the origin, and at the leader's most
    destabilising point (``x1 = 2``, ``cos x1 = −0.42``), it is stable at the paper's ``c = 1``."""
    import drcc_torch
    from drcc_torch.sim.baselines import network_growth, network_threshold

    exp = drcc_torch.compose(["logger=none"])
    topo = exp.field.topology
    H = topo.laplacian_np + np.diag(topo.pinning_np)
    lc = np.diag(H)
    A, B, R = np.array([[0.0, 1.0], [0.5 * 4.905, -0.2]]), np.array([[0.0], [0.1]]), 0.01
    K = [
        lc[i]
        * B
        @ (B.T / R)
        @ scipy.linalg.solve_continuous_are(A, lc[i] * B, 10 * np.eye(2), R * np.eye(1))
        for i in range(3)
    ]

    def growth(c: float) -> float:
        M = np.kron(np.eye(3), A) - c * scipy.linalg.block_diag(*K) @ np.kron(H, np.eye(2))
        return float(np.linalg.eigvals(M).real.max())

    at = np.array([np.arccos(-0.5), 0.0])
    for c in (0.5, 1.0, 1.5, 2.0):
        assert network_growth(exp, c, at) == pytest.approx(growth(c), rel=1e-9, abs=1e-12)
    threshold = network_threshold(exp, at)
    assert growth(1.0) > 0.05 and growth(threshold - 1e-3) > 0 and growth(threshold + 1e-3) < 0
    assert threshold == pytest.approx(1.0546, abs=1e-3)
    assert network_threshold(exp) == 0.0  # the origin: stable at any gain
    assert network_threshold(exp, np.array([2.0, 0.0])) < 1.0


def test_paper_cooperative_converges_with_no_safeguard_and_beats_its_frozen_critic():
    """experiment=paper_cooperative: no safeguard configured or needed, the weights settle near the arms'
    Riccati range (w1 ∈ [5, 20]), every follower below 0.21 after settling, the frozen critic's worst
    tracking error 1.8x the learned one (the 3x target is out of reach of any critic solving this cost:
    docs/learning.md), and the applied control's running cost no larger than the frozen critic's."""
    rollout = build_experiment(make_cfg(["experiment=paper_cooperative", "logger=none"])).run()
    m, f = rollout.metrics, rollout.metrics_frozen
    assert not bool(rollout.diverged.any())
    assert float(m["safeguard_rate"].max()) == 0.0
    W = rollout.final_params[0]
    assert bool((W[:, 0] > 5).all() and (W[:, 0] < 20).all() and (W[:, 2] > 1.5).all()), W
    learned, frozen = (
        m["tracking_error_max_after_settle"][0],
        f["tracking_error_max_after_settle"][0],
    )
    assert float(learned.max()) < 0.21
    assert float(frozen.max()) > 1.8 * float(learned.max())
    assert float(m["running_cost"][0].sum()) < float(f["running_cost"][0].sum())
