"""Systems, leaders, uncertainty, Γ, the quadratic critic and matrix settings against hand computations."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from drcc_torch.models.critics import QuadraticCritic
from drcc_torch.errors import ConfigError
from drcc_torch.models.excitation import SumOfSinusoids
from drcc_torch.models.topology import Topology
from drcc_torch.models.leaders import LinearLeader, PaperLeader, exosystem_period
from drcc_torch.models.matrices import as_matrix
from drcc_torch.models.systems import VL2010, LinearSystem, SingleLinkArm
from drcc_torch.models.uncertainty import PaperUncertainty, gamma


def test_single_link_arm_state_space_form():
    arm = SingleLinkArm()
    x = torch.tensor([[0.3, -1.2]], dtype=torch.float64)
    np.testing.assert_allclose(arm.drift(x)[0].numpy(), [-1.2, -4.905 * math.sin(0.3) + 0.2 * 1.2])
    np.testing.assert_allclose(arm.input_matrix(x)[0].numpy(), [[0.0], [0.1]])
    assert float(arm.input_bound) == pytest.approx(0.1)


def test_single_link_arm_per_agent_constants_and_physical_form():
    arm = SingleLinkArm(gravity=[1.0, 2.0, 3.0])
    x = torch.full((4, 3, 2), 0.5, dtype=torch.float64)
    np.testing.assert_allclose(
        arm.drift(x)[0, :, 1].numpy(), -np.array([1.0, 2.0, 3.0]) * math.sin(0.5) - 0.1
    )
    printed = SingleLinkArm.from_physical()  # (30) with Table I: +4.9 sin q
    assert float(printed.gravity) == pytest.approx(-4.9)
    assert float(printed.damping) == pytest.approx(0.2)
    assert float(printed.gain) == pytest.approx(0.1)


def test_vl2010_optimal_control_solves_its_hjb():
    """With V* = 0.5x1² + x2², u* = −(cos2x1 + 2)x2 zeroes the HJB residual (Q = I, R = 1)."""
    sys_ = VL2010()
    x = torch.randn(50, 2, dtype=torch.float64)
    grad = torch.stack((x[:, 0], 2 * x[:, 1]), -1)
    g = sys_.input_matrix(x)[..., 0]
    u = -0.5 * (g * grad).sum(-1)
    np.testing.assert_allclose(u.numpy(), -(torch.cos(2 * x[:, 0]) + 2).numpy() * x[:, 1].numpy())
    xdot = sys_.drift(x) + g * u[:, None]
    hjb = (x**2).sum(-1) + u**2 + (grad * xdot).sum(-1)
    assert hjb.abs().max() < 1e-12


def test_linear_system_shapes_and_errors():
    s = LinearSystem([[0, 1], [-2, -3]], [[0], [1]])
    x = torch.tensor([[[1.0, 2.0]]], dtype=torch.float64)
    np.testing.assert_allclose(s.drift(x)[0, 0].numpy(), [2.0, -8.0])
    assert s.input_matrix(x).shape == (1, 1, 2, 1)
    with pytest.raises(ConfigError, match="^B: ") as err:
        LinearSystem([[0, 1], [-2, -3]], [[0], [1], [2]])
    assert err.value.key == "B"
    with pytest.raises(ConfigError, match="^A: ") as err:
        LinearSystem([[0, 1, 2], [-2, -3, 1]], [[0], [1]])
    assert err.value.key == "A"


@pytest.mark.parametrize("variant", ["consistent", "literal"])
def test_paper_leader_rate_is_the_derivative(variant):
    leader = PaperLeader(variant)
    for t in (0.0, 0.37, 2.5, 11.0):
        h = 1e-6
        fd = (leader.state(t + h) - leader.state(t - h)) / (2 * h)
        np.testing.assert_allclose(leader.rate(t).numpy(), fd.numpy(), atol=1e-8)
    t = 0.9
    x0 = leader.state(t).numpy()
    sign = 1.0 if variant == "consistent" else -1.0
    np.testing.assert_allclose(
        x0,
        [math.sin(2 * t) - math.cos(0.5 * t), 2 * math.cos(2 * t) + sign * 0.5 * math.sin(0.5 * t)],
    )
    consistent = abs(x0[1] - leader.rate(t).numpy()[0]) < 1e-12
    assert consistent == (variant == "consistent")


@pytest.mark.parametrize("variant", ["consistent", "literal"])
@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_paper_leader_at_a_tensor_time_is_its_closed_form(variant, dtype):
    """At a float64 0-d time (a traced or compiled step's) the leader's values come from one matrix product
    with (sin 2t, sin 0.5t, cos 2t, cos 0.5t): the numbers of (31) term by term, in float64 also where the
    module is cast to float32 (its coefficients are powers of two)."""
    leader = PaperLeader(variant).to(dtype)
    for t in (0.0, 0.37, 2.5, 29.995):
        state, rate, _ = leader.evaluate(torch.tensor(t, dtype=torch.float64), torch.zeros(0, 1))
        want_state, want_rate, _ = leader.evaluate(t, torch.zeros(0, 1))
        got = [float(v) for v in (*state, *rate)]
        assert all(v.dtype == torch.float64 and v.ndim == 0 for v in (*state, *rate))
        np.testing.assert_allclose(got, [*want_state, *want_rate], rtol=0, atol=1e-15)


def test_linear_leader_closed_form():
    leader = LinearLeader([[0.0, 1.0], [-1.0, 0.0]], [1.0, 0.0])
    np.testing.assert_allclose(leader.state(math.pi / 2).numpy(), [0.0, -1.0], atol=1e-12)


@pytest.mark.parametrize(
    ("S", "want"),
    [
        ([[0, 2, 0, 0], [-2, 0, 0, 0], [0, 0, 0, 0.5], [0, 0, -0.5, 0]], 4 * math.pi),
        ([[0, 1], [-1, 0]], 2 * math.pi),
        ([[0, 1], [0, 0]], None),  # a double integrator: not periodic
        ([[-1, 0], [0, -2]], None),
        ([[0, math.sqrt(2), 0, 0], [-math.sqrt(2), 0, 0, 0], [0, 0, 0, 1], [0, 0, -1, 0]], None),
    ],
)
def test_exosystem_period(S: list, want: float | None):
    got = exosystem_period(np.asarray(S, dtype=float))
    assert (got is None) if want is None else got == pytest.approx(want, rel=1e-12)


def test_paper_uncertainty_and_bound():
    unc = PaperUncertainty()
    x = torch.tensor([[0.4, -0.7]], dtype=torch.float64)
    assert float(unc(x)[0, 0]) == pytest.approx(5 * math.sin(0.4) * math.cos(-0.7))
    assert float(unc.bound(x)[0]) == pytest.approx(math.hypot(0.4, -0.7))


def test_gamma_hand_computed():
    """Γ_i = ½Ḡ²(d_i+c_i)²Π̄_i² + ½|N_i| Σ_j a_ij² Ḡ² Π̄_j² on the paper graph, Ḡ = 0.1 (DESIGN §7.5)."""
    topo = Topology([[0.0, 0.1, 0.1], [0.5, 0.0, 0.5], [0.4, 0.4, 0.0]], [1.0, 0.0, 0.0])
    pb2 = torch.tensor(
        [[1.0], [4.0], [9.0]], dtype=torch.float64
    )  # Π̄² per follower, state-first (N, B)
    out = gamma(pb2, torch.tensor(0.1, dtype=torch.float64) ** 2, topo.ops()).T
    G2 = 0.01
    expected = [
        0.5 * G2 * 1.2**2 * 1 + 0.5 * 2 * (0.1**2 * G2 * 4 + 0.1**2 * G2 * 9),
        0.5 * G2 * 1.0**2 * 4 + 0.5 * 2 * (0.5**2 * G2 * 1 + 0.5**2 * G2 * 9),
        0.5 * G2 * 0.8**2 * 9 + 0.5 * 2 * (0.4**2 * G2 * 1 + 0.4**2 * G2 * 4),
    ]
    np.testing.assert_allclose(out[0].numpy(), expected, rtol=1e-12)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_quadratic_critic_basis_value_grad(n):
    critic = QuadraticCritic(n)
    assert critic.num_params == n * (n + 1) // 2
    E = torch.randn(6, 3, n, dtype=torch.float64)
    W = torch.randn(6, 3, critic.num_params, dtype=torch.float64)
    feats = [E[..., k] ** 2 for k in range(n)] + [
        E[..., k] * E[..., l] for k in range(n) for l in range(k + 1, n)
    ]
    torch.testing.assert_close(critic.features(E), torch.stack(feats, -1))
    P = critic.matrix(W)
    torch.testing.assert_close(critic.value(E, W), torch.einsum("...i,...ij,...j->...", E, P, E))
    Er = E.clone().requires_grad_(True)
    (auto,) = torch.autograd.grad(critic.value(Er, W).sum(), Er)
    torch.testing.assert_close(critic.grad(E, W), auto, rtol=0, atol=1e-12)


def test_quadratic_basis_for_n2_is_the_papers():
    assert QuadraticCritic(2).basis_names() == ["E1^2", "E2^2", "E1E2"]


def test_init_weights_forms():
    c = QuadraticCritic(2, init_weights=[1.0, 2.0, 3.0])
    assert c.initial_params(2, 3).shape == (2, 3, 3)
    assert c.initial_params(2, 3)[1, 2].tolist() == [1.0, 2.0, 3.0]
    c = QuadraticCritic(2, init_weights=[[1, 2, 3], [4, 5, 6]])
    assert c.initial_params(1, 2)[0, 1].tolist() == [4.0, 5.0, 6.0]
    with pytest.raises(ConfigError, match="^init_weights: "):
        QuadraticCritic(2, init_weights=[1.0, 2.0]).initial_params(1, 3)
    with pytest.raises(ConfigError, match="^init_weights: "):
        QuadraticCritic(2, init_weights=[[1, 2, 3]]).initial_params(1, 3)


def test_matrix_settings():
    np.testing.assert_array_equal(as_matrix(2.0, "k", 3).numpy(), 2 * np.eye(3))
    np.testing.assert_array_equal(as_matrix([1, 2], "k", 2).numpy(), np.diag([1.0, 2.0]))
    np.testing.assert_array_equal(as_matrix([[1, 2], [3, 4]], "k", 2).numpy(), [[1, 2], [3, 4]])
    with pytest.raises(ConfigError, match="k: must be 2x2"):
        as_matrix([1, 2, 3], "k", 2)
    with pytest.raises(ConfigError, match="k:"):
        as_matrix("abc", "k", 2)


def test_sum_of_sinusoids_signal():
    ex = SumOfSinusoids(amplitude=2.0, t_end=5.0)
    t = 1.7
    n = (
        math.sin(t) ** 2 * math.cos(t)
        + math.sin(2 * t) ** 2 * math.cos(0.1 * t)
        + math.sin(-1.2 * t) ** 2 * math.cos(0.5 * t)
        + math.sin(t) ** 5
    )
    assert ex.value(t) == pytest.approx(2.0 * n)
    assert ex.value(5.0) == 0.0
