"""The polynomial and MLP critics: basis order, degree 2 = quadratic, analytic gradients against autograd."""

from __future__ import annotations

import math

import pytest
import torch

from conftest import make_cfg
from drcc_torch.workflow.config import build_experiment
from drcc_torch.models.critics import QuadraticCritic
from drcc_torch.models.critics.mlp import ACTIVATIONS, MLPCritic
from drcc_torch.models.critics.polynomial import PolynomialCritic
from drcc_torch.errors import ConfigError

F64 = torch.float64


def _gen(seed: int = 0) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def _randn(*shape: int, seed: int = 0) -> torch.Tensor:
    return torch.randn(*shape, generator=_gen(seed), dtype=F64)


# -- polynomial -----------------------------------------------------------------------------------------
def test_polynomial_basis_names_and_features_n2_degree4():
    c = PolynomialCritic(2, degree=4)
    assert c.basis_names() == [
        "E1^2",
        "E2^2",
        "E1E2",
        "E1^4",
        "E1^3E2",
        "E1^2E2^2",
        "E1E2^3",
        "E2^4",
    ]
    assert c.num_params == 8
    e1, e2 = 1.5, -0.7
    expected = [e1**2, e2**2, e1 * e2, e1**4, e1**3 * e2, e1**2 * e2**2, e1 * e2**3, e2**4]
    got = c.features(torch.tensor([e1, e2], dtype=F64))
    torch.testing.assert_close(got, torch.tensor(expected, dtype=F64), rtol=1e-15, atol=0)


def test_polynomial_basis_names_n3_degree4_order():
    names = PolynomialCritic(3, degree=4).basis_names()
    assert names[:6] == ["E1^2", "E2^2", "E3^2", "E1E2", "E1E3", "E2E3"]
    assert names[6:12] == ["E1^4", "E1^3E2", "E1^3E3", "E1^2E2^2", "E1^2E2E3", "E1^2E3^2"]
    assert names[-1] == "E3^4" and len(names) == len(set(names))


@pytest.mark.parametrize("n", [2, 3])
@pytest.mark.parametrize("degree", [2, 4, 6])
def test_polynomial_num_params_is_the_monomial_count(n, degree):
    expected = sum(math.comb(n + d - 1, d) for d in range(2, degree + 1, 2))
    c = PolynomialCritic(n, degree=degree)
    assert c.num_params == expected == len(c.basis_names())
    assert c.features(_randn(4, n)).shape == (4, expected)
    assert c.initial_params(5, 3).shape == (5, 3, expected)


def test_polynomial_num_params_hand_counts():
    assert PolynomialCritic(2, degree=6).num_params == 3 + 5 + 7
    assert PolynomialCritic(3, degree=6).num_params == 6 + 15 + 28


@pytest.mark.parametrize("n", [2, 3, 4])
def test_polynomial_degree2_is_the_quadratic_critic(n):
    poly, quad = PolynomialCritic(n, degree=2), QuadraticCritic(n)
    assert poly.basis_names() == quad.basis_names() and poly.num_params == quad.num_params
    E, Edot, theta = (
        _randn(6, 3, n, seed=1),
        _randn(6, 3, n, seed=2),
        _randn(6, 3, quad.num_params, seed=3),
    )
    for a, b in [
        (poly.features(E), quad.features(E)),
        (poly.value(E, theta), quad.value(E, theta)),
        (poly.grad(E, theta), quad.grad(E, theta)),
        (poly.feature_jvp(E, Edot), quad.feature_jvp(E, Edot)),
    ]:
        assert a.shape == b.shape and torch.equal(a, b)
    torch.testing.assert_close(poly.initial_params(2, 3), quad.initial_params(2, 3), rtol=0, atol=0)


def _with_zeros(E: torch.Tensor) -> torch.Tensor:
    E = E.clone()
    E[0, 0, :] = 0.0  # the origin
    E[1, 0, 0] = 0.0  # one coordinate exactly zero
    E[1, 1, -1] = 0.0
    return E


@pytest.mark.parametrize("n,degree", [(2, 4), (3, 4), (2, 6), (3, 6)])
def test_polynomial_grad_and_jvp_against_autograd(n, degree):
    c = PolynomialCritic(n, degree=degree)
    p = c.num_params
    E = _with_zeros(_randn(3, 4, n, seed=4))
    theta, Edot = _randn(3, 4, p, seed=5), _randn(3, 4, n, seed=6)

    Er = E.clone().requires_grad_(True)
    (auto_grad,) = torch.autograd.grad(c.value(Er, theta).sum(), Er)
    torch.testing.assert_close(c.grad(E, theta), auto_grad, rtol=0, atol=1e-10)

    jac = torch.autograd.functional.jacobian(lambda e: c.features(e), E[1, 0])  # (p, n)
    torch.testing.assert_close(
        c.feature_jvp(E[1, 0], Edot[1, 0]), jac @ Edot[1, 0], rtol=0, atol=1e-10
    )
    torch.testing.assert_close(c.feature_jacobian(E[1, 0]), jac, rtol=0, atol=1e-10)
    # every (b, i) at once: the jvp is the gradient of features · v
    v = _randn(3, 4, p, seed=7)
    Er = E.clone().requires_grad_(True)
    (vjp,) = torch.autograd.grad((c.features(Er) * v).sum(), Er)
    torch.testing.assert_close(
        (c.feature_jvp(E, Edot) * v).sum(-1), (vjp * Edot).sum(-1), rtol=0, atol=1e-10
    )
    # at the origin σ and ∇σ vanish
    assert torch.equal(c.features(E[0, 0]), torch.zeros(p, dtype=F64))
    assert torch.equal(c.grad(E[0, 0], theta[0, 0]), torch.zeros(n, dtype=F64))
    # a linear-in-parameter critic: value = θ·σ and grad = ∇σᵀθ
    torch.testing.assert_close(c.value(E, theta), (c.features(E) * theta).sum(-1), rtol=0, atol=0)


def test_polynomial_grad_hand_computed_n2_degree4():
    c = PolynomialCritic(2, degree=4)
    theta = torch.tensor([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0], dtype=F64)
    e1, e2 = 0.5, -2.0
    g1 = 2 * e1 + 3 * e2 + 4 * 4 * e1**3 + 5 * 3 * e1**2 * e2 + 6 * 2 * e1 * e2**2 + 7 * e2**3
    g2 = 2 * 2 * e2 + 3 * e1 + 5 * e1**3 + 6 * 2 * e1**2 * e2 + 7 * 3 * e1 * e2**2 + 8 * 4 * e2**3
    got = c.grad(torch.tensor([e1, e2], dtype=F64), theta)
    torch.testing.assert_close(got, torch.tensor([g1, g2], dtype=F64), rtol=1e-14, atol=0)


def test_polynomial_initial_weights_forms():
    c = PolynomialCritic(
        2, degree=4
    )  # a scalar sets the quadratic block; quartic weights start at init_higher
    expected = torch.tensor([1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0], dtype=F64).expand(2, 3, 8)
    assert torch.equal(c.initial_params(2, 3), expected)
    c = PolynomialCritic(2, degree=4, init_weights=2.0, init_higher=0.5)
    assert c.initial_params(1, 1)[0, 0].tolist() == [2.0, 2.0, 2.0, 0.5, 0.5, 0.5, 0.5, 0.5]
    flat = list(range(8))
    c = PolynomialCritic(2, degree=4, init_weights=flat)
    assert c.initial_params(2, 3)[1, 2].tolist() == flat
    rows = [[float(i * 10 + k) for k in range(8)] for i in range(3)]
    c = PolynomialCritic(2, degree=4, init_weights=rows)
    assert c.initial_params(2, 3)[1].tolist() == rows
    with pytest.raises(ConfigError, match="^init_weights: "):
        PolynomialCritic(2, degree=4, init_weights=[1.0, 2.0, 3.0]).initial_params(1, 3)


def test_polynomial_float32_after_to():
    c = PolynomialCritic(3, degree=6).to(torch.float32)
    E, theta = _randn(2, 3, 3).float(), _randn(2, 3, c.num_params).float()
    assert c.grad(E, theta).dtype == torch.float32 and c.feature_jvp(E, E).dtype == torch.float32
    torch.testing.assert_close(
        c.grad(E, theta).double(),
        PolynomialCritic(3, degree=6).grad(E.double(), theta.double()),
        rtol=1e-4,
        atol=1e-4,
    )


@pytest.mark.parametrize("degree", [3, 5, 0, -2, 1, 2.5, "4", True])
def test_polynomial_bad_degree(degree):
    with pytest.raises(ConfigError, match="^degree: "):
        PolynomialCritic(2, degree=degree)


# -- MLP ------------------------------------------------------------------------------------------------
def _mlp(structure: str, **kw) -> MLPCritic:
    return MLPCritic(
        3, hidden=kw.pop("hidden", (7, 5)), structure=structure, output_dim=4, eps=0.3, **kw
    )


def _params(c: MLPCritic, B: int = 5, N: int = 3, seed: int = 11) -> torch.Tensor:
    # random biases too, so that φ(0) ≠ 0 and the shift matters
    return c.initial_params(B, N) + 0.3 * _randn(B, N, c.num_params, seed=seed)


STRUCTS = ["mlp", "mlp_pd"]


def test_mlp_parameter_counts():
    assert MLPCritic(2).num_params == (2 * 16 + 16) + (16 * 16 + 16) + 16 == 336
    assert (
        MLPCritic(2, structure="mlp_pd").num_params
        == (2 * 16 + 16) + (16 * 16 + 16) + 8 * 16
        == 448
    )
    assert _mlp("mlp").num_params == (3 * 7 + 7) + (7 * 5 + 5) + 5
    assert _mlp("mlp_pd").num_params == (3 * 7 + 7) + (7 * 5 + 5) + 4 * 5
    assert MLPCritic(2, hidden=[]).num_params == 2


@pytest.mark.parametrize("structure", STRUCTS)
@pytest.mark.parametrize("activation", sorted(ACTIVATIONS))
def test_mlp_grad_against_autograd(structure, activation):
    c = _mlp(structure, activation=activation)
    E, theta = _randn(5, 3, 3, seed=1), _params(c)
    E[0, 0] = 0.0
    Er = E.clone().requires_grad_(True)
    (auto_grad,) = torch.autograd.grad(c.value(Er, theta).sum(), Er)
    torch.testing.assert_close(c.grad(E, theta), auto_grad, rtol=0, atol=1e-10)
    assert c.grad(E, theta).abs().max() > 1e-3  # not trivially zero


@pytest.mark.parametrize("structure", STRUCTS)
def test_mlp_value_is_zero_at_the_origin(structure):
    c = _mlp(structure)
    theta = _params(c)
    v0 = c.value(torch.zeros(5, 3, 3, dtype=F64), theta)
    assert v0.shape == (5, 3) and v0.abs().max() < 1e-15
    assert c.value(_randn(5, 3, 3), theta).abs().min() > 0  # the network itself is not zero


def test_mlp_pd_is_bounded_below_by_eps():
    c = _mlp("mlp_pd")
    E, theta = 2.0 * _randn(5, 3, 3, seed=3), _params(c)
    gap = c.value(E, theta) - 0.3 * (E * E).sum(-1)
    assert gap.min() >= 0 and gap.max() > 1e-3
    # the "mlp" structure is not positive definite in general: it takes negative values somewhere
    m = _mlp("mlp")
    assert m.value(E, _params(m)).min() < 0


@pytest.mark.parametrize("structure", STRUCTS)
def test_mlp_batched_matches_single_evaluations(structure):
    c = _mlp(structure)
    B, N = 5, 3
    E, theta = _randn(B, N, 3, seed=4), _params(c, B, N)
    assert theta.shape == (B, N, c.num_params)
    V, G = c.value(E, theta), c.grad(E, theta)
    assert V.shape == (B, N) and G.shape == (B, N, 3)
    for b in range(B):
        for i in range(N):
            torch.testing.assert_close(
                V[b, i], c.value(E[b, i], theta[b, i]), rtol=1e-14, atol=1e-14
            )
            torch.testing.assert_close(
                G[b, i], c.grad(E[b, i], theta[b, i]), rtol=1e-14, atol=1e-14
            )


@pytest.mark.parametrize("structure", STRUCTS)
@pytest.mark.parametrize("activation", sorted(ACTIVATIONS))
def test_mlp_second_order_in_theta_matches_finite_difference(structure, activation):
    """The learning law differentiates ``∇V̂ · Ė`` w.r.t. ``θ`` through ``grad``."""
    c = _mlp(structure, activation=activation)
    E, v, theta = _randn(5, 3, 3, seed=5), _randn(5, 3, 3, seed=6), _params(c)
    th = theta.clone().requires_grad_(True)
    (dtheta,) = torch.autograd.grad((c.grad(E, th) * v).sum(), th)
    assert dtheta.shape == theta.shape and dtheta.abs().max() > 1e-3

    def f(t: torch.Tensor) -> torch.Tensor:
        return (c.grad(E, t) * v).sum()

    direction = _randn(5, 3, c.num_params, seed=7)
    h = 1e-5
    fd = (f(theta + h * direction) - f(theta - h * direction)) / (2 * h)
    torch.testing.assert_close((dtheta * direction).sum(), fd, rtol=1e-6, atol=1e-7)
    # a few single coordinates too
    for b, i, k in [(0, 0, 0), (2, 1, 10), (4, 2, c.num_params - 1)]:
        e = torch.zeros_like(theta)
        e[b, i, k] = 1.0
        fd_k = (f(theta + h * e) - f(theta - h * e)) / (2 * h)
        torch.testing.assert_close(dtheta[b, i, k], fd_k, rtol=1e-6, atol=1e-7)


def test_mlp_seeded_initial_params():
    a, b = MLPCritic(2, seed=3), MLPCritic(2, seed=3)
    pa = a.initial_params(4, 3)
    assert pa.shape == (4, 3, a.num_params) and pa.dtype == F64
    assert torch.equal(pa, b.initial_params(4, 3))
    assert not torch.allclose(pa, MLPCritic(2, seed=4).initial_params(4, 3))
    # every batch element starts from the same per-follower networks, each follower from its own
    assert torch.equal(pa[0], pa[3])
    assert not torch.allclose(pa[0, 0], pa[0, 1]) and not torch.allclose(pa[0, 1], pa[0, 2])
    # follower i's network does not depend on the number of followers
    assert torch.equal(a.initial_params(1, 5)[0, :3], pa[0])
    # zero biases, Glorot-uniform weights within their bound
    (w1, b1), (w2, b2), (w3, b3) = a.unflatten(pa[0, 0])
    assert (
        torch.equal(b1, torch.zeros(16, dtype=F64))
        and torch.equal(b2, torch.zeros(16, dtype=F64))
        and b3 is None
    )
    assert (
        w1.shape == (16, 2)
        and w1.abs().max() <= math.sqrt(6 / 18)
        and w1.abs().max() > 0.5 * math.sqrt(6 / 18)
    )
    assert w3.shape == (1, 16)
    assert torch.equal(MLPCritic(2, seed=3, init_scale=0.5).initial_params(1, 3), 0.5 * pa[:1])


@pytest.mark.parametrize(
    "kwargs,key",
    [
        ({"activation": "relu"}, "activation"),
        ({"activation": "nope"}, "activation"),
        ({"hidden": [16, 0]}, "hidden"),
        ({"hidden": [-3]}, "hidden"),
        ({"hidden": [2.5]}, "hidden"),
        ({"hidden": "16"}, "hidden"),
        ({"hidden": [True]}, "hidden"),
        ({"hidden": None}, "hidden"),
        ({"structure": "cnn"}, "structure"),
        ({"structure": "mlp_pd", "output_dim": 0}, "output_dim"),
        ({"eps": -1.0}, "eps"),
        ({"init_scale": 0.0}, "init_scale"),
        ({"seed": -1}, "seed"),
    ],
)
def test_mlp_bad_config(kwargs, key):
    with pytest.raises(ConfigError) as err:
        MLPCritic(2, **kwargs)
    assert err.value.key == key


def test_zoo_configs_build_through_hydra():
    for name, cls, p in [
        ("polynomial", PolynomialCritic, 8),
        ("mlp", MLPCritic, 336),
        ("mlp_pd", MLPCritic, 448),
    ]:
        overrides = [f"critic={name}", "logger=none"]
        if name != "polynomial":
            overrides.append("learning.regressor=autograd")
        exp = build_experiment(make_cfg(overrides))
        critic = exp.field.critic
        assert isinstance(critic, cls) and critic.num_params == p
        N = exp.x_init.shape[1]
        assert exp.params_init.shape == (exp.batch_size, N, p)
