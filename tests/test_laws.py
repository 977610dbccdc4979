"""The learning laws beyond (23) against known optima (LEARNING.md §3, docs/learning.md): VL2010's
``V* = ½x1² + x2²`` and scipy's Riccati solutions, without a probing signal."""

from __future__ import annotations

import logging

import numpy as np
import pytest
import scipy.linalg
import torch

from drcc_torch.errors import ConfigError
from drcc_torch.models.layout import full, join
from drcc_torch.sim.engine import packaged
from drcc_torch.sim.state import joint_internal
from drcc_torch.workflow.config import build_experiment
from tests.conftest import make_cfg

VL = ["experiment=vl2010", "excitation=none", "ablation.frozen=false", "logger=none"]
VL_OPT = np.array([0.5, 1.0, 0.0])


def _run(overrides):
    return build_experiment(make_cfg(overrides)).run()


def _error_after(rollout, optimum, t_from):
    """``max_k |W_k − W*_k|`` over the recorded points from ``t_from`` on (follower 1, element 0)."""
    keep = rollout.t >= t_from - 1e-9
    return float(np.abs(rollout.params[keep, 0, 0].numpy() - optimum).max())


def test_extrapolation_finds_vl2010_optimum_without_a_probe():
    rollout = _run(VL + ["learning=extrapolation", "sim.t_final=20"])
    assert _error_after(rollout, VL_OPT, 10.0) < 0.01  # target: within 0.01 after at most 50 s
    assert np.abs(rollout.params[0, 0, 0].numpy() - VL_OPT).max() > 0.5  # it started far (W = 1)


def test_normalized_gradient_without_a_probe_stalls():
    """(23) with no probing signal: Φ → 0 as the state settles and the weights stop far from W*."""
    rollout = _run(VL + ["sim.t_final=20"])
    assert np.abs(rollout.final_params[0, 0].numpy() - VL_OPT).max() > 0.3
    # and the run's own data say so: its excitation is a small fraction of a probed run's
    probed = _run(["experiment=vl2010", "ablation.frozen=false", "logger=none", "sim.t_final=20"])
    assert float(rollout.metrics["excitation_min"]) < 0.2 * float(probed.metrics["excitation_min"])


@pytest.mark.slow  # 16 s; least squares runs in the default suite through Bellman-error extrapolation's tests
def test_least_squares_with_the_probe_finds_vl2010_optimum():
    rollout = _run(
        [
            "experiment=vl2010",
            "ablation.frozen=false",
            "logger=none",
            "learning=least_squares",
            "sim.t_final=60",
        ]
    )
    assert np.abs(rollout.final_params[0, 0].numpy() - VL_OPT).max() < 1e-3


def _riccati_weights(A, B):
    n = len(A)
    P = scipy.linalg.solve_continuous_are(
        np.array(A), np.array(B), np.eye(n), np.eye(np.array(B).shape[1])
    )
    rows, cols = np.triu_indices(n, 1)
    return np.concatenate([np.diag(P), 2 * P[rows, cols]])  # basis: squares, then E_kE_l (k < l)


LINEAR = {
    "n3": ([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, -2.0, -1.5]], [[0.0], [0.0], [1.0]]),
    # two inputs; x1, x2 open-loop unstable (eigenvalue +sqrt(0.2))
    "n4_unstable": (
        [[0.0, 1.0, 0.0, 0.0], [0.2, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, -2.0, -0.5]],
        [[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]],
    ),
}


def linear_chain(name: str, t_final: float) -> list[str]:
    """The overrides of the linear system ``LINEAR[name]`` learned by extrapolation from x = 1 (``sim.dt=0.02``)."""
    A, B = LINEAR[name]
    return [
        "system=linear",
        f"system.A={A}",
        f"system.B={B}",
        f"init.state=[{[1.0] * len(A)}]",
        "learning=extrapolation",
        "sim.dt=0.02",
        f"sim.t_final={t_final}",
    ]


@pytest.mark.parametrize("name", sorted(LINEAR))
def test_extrapolation_finds_the_riccati_solution(name):
    A, B = LINEAR[name]
    n = len(A)
    ctrb = np.hstack([np.linalg.matrix_power(np.array(A), k) @ np.array(B) for k in range(n)])
    assert np.linalg.matrix_rank(ctrb) == n
    if name.endswith("unstable"):
        assert np.linalg.eigvals(np.array(A)).real.max() > 0.4
    W = _riccati_weights(A, B)
    rollout = _run(VL + linear_chain(name, 20))
    w = rollout.final_params[0, 0].numpy()
    assert np.abs(w - W).max() < 0.01 * np.abs(W).max()
    assert (
        np.abs(rollout.params[0, 0, 0].numpy() - W).max() > 0.2 * np.abs(W).max()
    )  # it started far


def test_extrapolation_polynomial_critic_finds_the_quadratic_optimum():
    """A degree-4 polynomial's optimum on VL2010 is V*: quadratic block [0.5, 1, 0], the rest 0."""
    rollout = _run(
        VL + ["learning=extrapolation", "critic=polynomial", "critic.degree=4", "sim.t_final=20"]
    )
    optimum = np.concatenate([VL_OPT, np.zeros(5)])
    assert _error_after(rollout, optimum, 15.0) < 0.005  # target: within 0.005 in at most 150 s


def _relative_rms(critic, params):
    g = torch.linspace(-1, 1, 41, dtype=torch.float64)
    E = torch.stack(torch.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 1, 2)
    V = critic.value(E, params.expand(E.shape[0], 1, -1))[:, 0]
    V_star = 0.5 * E[:, 0, 0] ** 2 + E[:, 0, 1] ** 2
    return float(torch.sqrt(((V - V_star) ** 2).mean() / (V_star**2).mean()))


@pytest.mark.slow  # 10 s of an autograd MLP critic, about 50 s (the law on networks in the default suite: test_module_critic)
def test_extrapolation_network_critic_fits_vl2010_value():
    exp = build_experiment(
        make_cfg(VL + ["learning=extrapolation", "critic=mlp_pd", "sim.t_final=10"])
    )
    rollout = exp.run()
    before = _relative_rms(exp.field.critic, exp.params_init[0])
    after = _relative_rms(exp.field.critic, rollout.final_params[0])
    assert after < 0.05  # target: within 5 % relative RMS of V* on [-1, 1]²
    assert after < 0.5 * before


def test_extrapolation_autograd_regressor_equals_analytic():
    common = VL + ["learning=extrapolation", "sim.t_final=1", "sim.dt=0.02"]
    a = _run(common + ["learning.regressor=analytic"])
    b = _run(common + ["learning.regressor=autograd"])
    np.testing.assert_allclose(b.params.numpy(), a.params.numpy(), rtol=0, atol=1e-10)
    assert np.abs(a.params[-1] - a.params[0]).max() > 0.05


def test_extrapolation_points_are_the_field_at_each_perturbed_joint_state():
    """Three arms with neighbours, B = 2: the residual and regressor at the state and at the M points (one
    tiled evaluation) equal the field's own learning terms evaluated point by point at x_j = x0 + δ_j."""
    exp = build_experiment(
        make_cfg(
            [
                "logger=none",
                "learning=extrapolation",
                "learning.points=5",
                "batch.size=2",
                "init.state=[-1,1]",
                "init.weights=[[1,2,0.5],[3,1,0],[2,2,1]]",
            ]
        )
    )
    f = exp.field
    y = joint_internal(exp.initial_state())
    t = torch.tensor(0.3, dtype=torch.float64)
    x, params, x0, x0_rate, *_ = f._at(t, y)
    (e0, _, phi0, _), points = f.at_points(x, params, x0, x0_rate)
    error = f.graph.error(x, x0)
    gam = f.gamma(full(f.uncertainty.bound_sf(x), x[0]))
    e, _, phi, _ = f.learning_terms(
        error, params, f.system.drift_sf(x), f.system.input_matrix_sf(x), x0_rate, gam, f.regressor
    )
    torch.testing.assert_close(e0, e, rtol=0, atol=1e-12)  # the state's own tile
    torch.testing.assert_close(join(phi0), join(phi), rtol=0, atol=1e-12)
    offsets = torch.stack(f._offsets)  # (n, N, M)
    B, M = 2, 5
    for m in range(M):
        xm = tuple(full(c, x[0]) + o[:, m : m + 1] for c, o in zip(x0, offsets))
        error = f.graph.error(xm, x0)
        gam = f.gamma(full(f.uncertainty.bound_sf(xm), xm[0]))
        e, _, phi, _ = f.learning_terms(
            error,
            params,
            f.system.drift_sf(xm),
            f.system.input_matrix_sf(xm),
            x0_rate,
            gam,
            f.regressor,
        )
        tile = slice((m + 1) * B, (m + 2) * B)  # the state's tile first
        torch.testing.assert_close(points.residual[:, tile], e, rtol=0, atol=1e-12)
        torch.testing.assert_close(
            join(points.regressor)[:, :, tile], join(phi), rtol=0, atol=1e-12
        )
    assert (
        float(offsets.abs().max()) <= 1.0 and float(offsets.std()) > 0.3
    )  # spread over [-radius, radius]


@pytest.mark.parametrize(
    "override, key",
    [
        ("learning.points=0", "learning.points"),
        ("learning.center=origin", "learning.center"),
        ("learning.radius=-1", "learning.radius"),
        ("learning.beta=-0.5", "learning.beta"),
        ("learning.gain_init=0", "learning.gain_init"),
    ],
)
def test_bad_law_settings_name_their_key(override, key):
    with pytest.raises(ConfigError) as info:
        build_experiment(make_cfg(["learning=extrapolation", override]))
    assert info.value.key == key


@pytest.mark.slow
@pytest.mark.parametrize("law", ["extrapolation", "least_squares"])
def test_new_laws_compiled_equal_eager(law, tmp_path, monkeypatch, caplog):
    """Packaged (kept on disk for later processes, not compiled in the process), with the eager numbers."""
    monkeypatch.setenv("TORCHINDUCTOR_CACHE_DIR", str(tmp_path))
    packaged.forget()
    common = VL + [f"learning={law}", "sim.t_final=0.5", "sim.dt=0.02"]
    eager = _run(common)
    with caplog.at_level(logging.WARNING, logger="drcc_torch.sim"):
        compiled = _run(common + ["sim.compile=true"])
    assert not [m for m in caplog.messages if "could not be packaged" in m]
    assert list(tmp_path.rglob("*.pt2"))
    np.testing.assert_allclose(compiled.params.numpy(), eager.params.numpy(), rtol=0, atol=1e-10)
    np.testing.assert_allclose(compiled.x.numpy(), eager.x.numpy(), rtol=0, atol=1e-10)
