"""Analytic ``Φ = ∇σ(E) Ė`` and the autograd ``∂e_i/∂θ_i`` agree to round-off (DESIGN §3)."""

from __future__ import annotations

import pytest
import torch

from drcc_torch.models.cost import Cost
from drcc_torch.models.critics import QuadraticCritic
from drcc_torch.sim.field import ClosedLoop
from drcc_torch.models.excitation import NoExcitation
from drcc_torch.models.topology import Topology
from drcc_torch.models.leaders import LinearLeader, PaperLeader
from drcc_torch.models.learning import NormalizedGradient
from drcc_torch.models.systems import LinearSystem, SingleLinkArm
from drcc_torch.models.layout import flip, join
from drcc_torch.sim.state import joint_internal
from drcc_torch.models.uncertainty import NoUncertainty, PaperUncertainty

PAPER_A = [[0.0, 0.1, 0.1], [0.5, 0.0, 0.5], [0.4, 0.4, 0.0]]


def _loop(system, topology, leader, uncertainty=None, m=1):
    n = system.state_dim
    cost = Cost.from_spec(torch.eye(n).tolist(), 0.3, 0.7, n, m)
    return ClosedLoop(
        system,
        topology,
        leader,
        QuadraticCritic(n),
        cost,
        NormalizedGradient(1.0),
        uncertainty or NoUncertainty(),
        NoExcitation(),
    )


def _regressor(loop, t, y, mode):
    """``Φ`` of the public-layout joint state ``y``, ``(B, N, p)``."""
    return flip(join(loop.regressor_at(t, joint_internal(y), mode)))


def _state(loop, B, gen):
    N, n, p = loop.num_agents, loop.state_dim, loop.critic.num_params
    x = torch.randn(B, N, n, generator=gen, dtype=torch.float64)
    params = torch.randn(B, N, p, generator=gen, dtype=torch.float64) * 3
    z = loop.leader.init_state(B, torch.float64, "cpu")
    return (x, params, z, torch.zeros(B, N, 3, dtype=torch.float64), ())


@pytest.mark.parametrize("n", [2, 3, 4])
def test_analytic_equals_autograd_linear_systems(n):
    gen = torch.Generator().manual_seed(n)
    A = torch.randn(n, n, generator=gen, dtype=torch.float64)
    B = torch.randn(n, 2, generator=gen, dtype=torch.float64)
    S = torch.randn(n, n, generator=gen, dtype=torch.float64) * 0.3
    leader = LinearLeader(S.tolist(), torch.randn(n, generator=gen, dtype=torch.float64).tolist())
    loop = _loop(
        LinearSystem(A.tolist(), B.tolist()), Topology(PAPER_A, [1.0, 0.0, 0.0]), leader, m=2
    )
    y = _state(loop, 5, gen)
    t = torch.tensor(0.7, dtype=torch.float64)
    ana = _regressor(loop, t, y, "analytic")
    auto = _regressor(loop, t, y, "autograd")
    assert ana.shape == (5, 3, n * (n + 1) // 2)
    assert ana.abs().max() > 0.1  # a non-trivial comparison
    torch.testing.assert_close(ana, auto, rtol=0, atol=1e-10)


def test_analytic_equals_autograd_paper_topology_nonlinear():
    gen = torch.Generator().manual_seed(0)
    loop = _loop(
        SingleLinkArm(gravity=[4.905, 4.0, 5.0]),
        Topology(PAPER_A, [1.0, 0.0, 0.0]),
        PaperLeader(),
        PaperUncertainty(),
    )
    y = _state(loop, 7, gen)
    t = torch.tensor(1.3, dtype=torch.float64)
    torch.testing.assert_close(
        _regressor(loop, t, y, "analytic"), _regressor(loop, t, y, "autograd"), rtol=0, atol=1e-10
    )


def test_autograd_without_detaching_neighbours_would_differ():
    """The neighbours' controls must be detached: with them attached the gradient changes (a guard on the test)."""
    gen = torch.Generator().manual_seed(1)
    loop = _loop(SingleLinkArm(), Topology(PAPER_A, [1.0, 0.0, 0.0]), PaperLeader())
    x, params, z, q, _ = _state(loop, 3, gen)
    t = 0.2
    x0, x0_rate = loop.leader.state(t), loop.leader.rate(t)  # (n,)
    a = torch.tensor(PAPER_A, dtype=torch.float64)
    c = torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64)
    lc = a.sum(1) + c
    error = loop.topology.consensus_error(x, x0.expand(3, 2))
    F, G = loop.system.drift(x), loop.system.input_matrix(x)
    theta = params.clone().requires_grad_(True)
    grad_v = loop.critic.grad(error, theta)
    u = (
        -0.5 * lc[:, None] * (G * grad_v[..., :, None]).sum(-2) / loop.cost.R_self[0, 0]
    )  # (21), m = 1
    rate = F + (G * u[..., None, :]).sum(-1)
    edot = lc[:, None] * rate - a @ rate - c[:, None] * x0_rate
    e = (
        ((error @ loop.cost.Q) * error).sum(-1)
        + loop.cost.R_self[0, 0] * (u * u).sum(-1)
        + (loop.cost.R_neighbor[0, 0] * (u * u).sum(-1)) @ (a > 0).double().T
        + (grad_v * edot).sum(-1)
    )
    attached = torch.autograd.grad(e.sum(), theta)[0]
    detached = _regressor(loop, t, (x, params, z, q, ()), "autograd")
    e_check = loop.residual(*_field_terms(loop, t, (x, params, z, q, ()))).residual
    torch.testing.assert_close(
        flip(e_check), e.detach(), rtol=0, atol=1e-10
    )  # the hand residual is (22)
    assert (attached - detached).abs().max() > 1e-3


def _field_terms(loop, t, y):
    """The field's ``(E, θ, F, G, ẋ0, Γ)`` for a public-layout ``y``, state-first."""
    _, params, _, x0_rate, _, error, F, G, *_ = loop._at(t, joint_internal(y))
    return error, params, F, G, x0_rate, None
