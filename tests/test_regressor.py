"""Analytic ``Φ = ∇σ(E) Ė`` and the autograd ``∂e_i/∂θ_i`` agree to round-off (DESIGN §3)."""

from __future__ import annotations

import pytest
import torch

from drcc_torch.cost import Cost
from drcc_torch.critics import QuadraticCritic
from drcc_torch.dynamics import ClosedLoop
from drcc_torch.excitation import NoExcitation
from drcc_torch.graph import Topology
from drcc_torch.leaders import LinearLeader, PaperLeader
from drcc_torch.learning import NormalizedGradient
from drcc_torch.systems import LinearSystem, SingleLinkArm
from drcc_torch.uncertainty import NoUncertainty, PaperUncertainty

PAPER_A = [[0.0, 0.1, 0.1], [0.5, 0.0, 0.5], [0.4, 0.4, 0.0]]


def _loop(system, topology, leader, uncertainty=None, m=1):
    n = system.state_dim
    cost = Cost.from_spec(torch.eye(n).tolist(), 0.3, 0.7, n, m)
    return ClosedLoop(
        system, topology, leader, QuadraticCritic(n), cost, NormalizedGradient(1.0),
        uncertainty or NoUncertainty(), NoExcitation(),
    )


def _state(loop, B, gen):
    N, n, p = loop.num_agents, loop.state_dim, loop.critic.num_params
    x = torch.randn(B, N, n, generator=gen, dtype=torch.float64)
    params = torch.randn(B, N, p, generator=gen, dtype=torch.float64) * 3
    z = loop.leader.init_state(B, torch.float64, "cpu")
    return (x, params, z, torch.zeros(B, N, 2, dtype=torch.float64))


@pytest.mark.parametrize("n", [2, 3, 4])
def test_analytic_equals_autograd_linear_systems(n):
    gen = torch.Generator().manual_seed(n)
    A = torch.randn(n, n, generator=gen, dtype=torch.float64)
    B = torch.randn(n, 2, generator=gen, dtype=torch.float64)
    S = torch.randn(n, n, generator=gen, dtype=torch.float64) * 0.3
    leader = LinearLeader(S.tolist(), torch.randn(n, generator=gen, dtype=torch.float64).tolist())
    loop = _loop(LinearSystem(A.tolist(), B.tolist()), Topology(PAPER_A, [1.0, 0.0, 0.0]), leader, m=2)
    y = _state(loop, 5, gen)
    t = torch.tensor(0.7, dtype=torch.float64)
    ana = loop.regressor(t, y, "analytic")
    auto = loop.regressor(t, y, "autograd")
    assert ana.shape == (5, 3, n * (n + 1) // 2)
    assert ana.abs().max() > 0.1  # a non-trivial comparison
    torch.testing.assert_close(ana, auto, rtol=0, atol=1e-10)


def test_analytic_equals_autograd_paper_topology_nonlinear():
    gen = torch.Generator().manual_seed(0)
    loop = _loop(SingleLinkArm(gravity=[4.905, 4.0, 5.0]), Topology(PAPER_A, [1.0, 0.0, 0.0]), PaperLeader(), PaperUncertainty())
    y = _state(loop, 7, gen)
    t = torch.tensor(1.3, dtype=torch.float64)
    torch.testing.assert_close(loop.regressor(t, y, "analytic"), loop.regressor(t, y, "autograd"), rtol=0, atol=1e-10)


def test_autograd_without_detaching_neighbours_would_differ():
    """The neighbours' controls must be detached: with them attached the gradient changes (a guard on the test)."""
    gen = torch.Generator().manual_seed(1)
    loop = _loop(SingleLinkArm(), Topology(PAPER_A, [1.0, 0.0, 0.0]), PaperLeader())
    x, params, z, _ = _state(loop, 3, gen)
    t = torch.tensor(0.2, dtype=torch.float64)
    x0, x0_rate, _ = loop.leader.evaluate(t, z)
    error = loop.error(x, x0)
    F, G = loop.system.drift(x), loop.system.input_matrix(x)
    theta = params.clone().requires_grad_(True)
    u = loop.policy(error, theta, G)
    rate = F + (G * u[..., None, :]).sum(-1)
    edot = loop.lc[:, None] * rate - loop.adjacency @ rate - loop.pinning[:, None] * x0_rate[:, None, :]
    e = (
        ((error @ loop.Q) * error).sum(-1)
        + ((u @ loop.R_self) * u).sum(-1)
        + ((u @ loop.R_neighbor) * u).sum(-1) @ loop.neighbor_mask.T
        + (loop.critic.grad(error, theta) * edot).sum(-1)
    )
    attached = torch.autograd.grad(e.sum(), theta)[0]
    assert (attached - loop.regressor(t, (x, params, z, None), "autograd")).abs().max() > 1e-3
