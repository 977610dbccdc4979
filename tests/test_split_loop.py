"""The compiled fast path's component layout (drcc_torch.split_loop) against the (B, N, n) field.

Run eagerly, so that many configurations are cheap: one evaluation of the vector field and one full step
(metrics and divergence masks included) must give the (B, N, n) path's numbers to round-off. The compiled
runs (tests/test_hot_path.py) then check the same layout inside torch.compile.
"""

from __future__ import annotations

import pytest
import torch

from conftest import make_cfg
from drcc_torch.config import build_experiment
from drcc_torch.dynamics import ClosedLoop
from drcc_torch.graph import Topology
from drcc_torch.integrators import RK4
from drcc_torch.split_loop import SplitField
from drcc_torch.stepper import Carry, Stepper, _METRICS
from drcc_torch.systems import SingleLinkArm, System
from drcc_torch.uncertainty import PaperUncertainty, Uncertainty

CASES = {
    "paper": [],
    "vl2010 with probing": ["experiment=vl2010", "excitation.t_end=10"],
    "linear n=3, linear leader": ["system=linear", "system.A=[[0,1,0],[0,0,1],[-1,-2,-3]]", "system.B=[[0],[0.5],[1]]",
                                  "leader=linear", "leader.S=[[0,1,0],[-1,0,0],[0,0,-1]]", "leader.initial=[1,0,2]",
                                  "cost=unit", "init.state=[-1,1]"],
    "polynomial critic (default hooks)": ["experiment=vl2010", "critic=polynomial", "critic.degree=4"],
    "per-agent arm, per-element uncertainty": ["system.gravity=[4.9,5.0,5.1]", "system.gain=[0.1,0.2,0.3]",
                                               "uncertainty.scale=[1.0,2.0,0.5,3.0]"],
    "no gamma, no uncertainty": ["learning.include_gamma=false", "uncertainty=none"],
}


def _experiment(overrides: list[str]):
    exp = build_experiment(make_cfg(["batch.size=4", "init.state=[-1,1]", *overrides]))
    gen = torch.Generator().manual_seed(3)
    exp.params_init = exp.params_init + torch.rand(exp.params_init.shape, generator=gen, dtype=torch.float64)
    return exp


def _state(exp):
    x, params, z, q = exp.initial_state()
    return x, params, z, torch.rand(q.shape, generator=torch.Generator().manual_seed(4), dtype=q.dtype)


def _assert_field_agrees(field: ClosedLoop, y, t: float = 0.37) -> None:
    assert SplitField.applies(field)
    split = SplitField(field)
    rates, signals = field(torch.tensor(t, dtype=torch.float64), y)
    s_rates, aux = split(torch.tensor(t, dtype=torch.float64), split.split(y))
    for name, a, b in zip(("x", "params", "z", "q"), split.join(s_rates), rates):
        torch.testing.assert_close(a, b, rtol=1e-12, atol=1e-12, msg=name)
    for name, a, b in zip(signals._fields, split.signals(aux), signals):
        torch.testing.assert_close(a, b.expand_as(a), rtol=1e-12, atol=1e-12, msg=name)


@pytest.mark.parametrize("case", list(CASES))
def test_split_field_equals_the_tensor_field(case):
    exp = _experiment(CASES[case])
    _assert_field_agrees(exp.field, _state(exp))


class PlainArm(SingleLinkArm):
    """A user's system without component methods: the base class's defaults (join, call, split) serve it."""

    drift_parts = System.drift_parts
    input_matrix_parts = System.input_matrix_parts


class PlainUncertainty(PaperUncertainty):
    forward_parts = Uncertainty.forward_parts
    bound_parts = Uncertainty.bound_parts


def test_default_component_methods_keep_per_agent_and_per_element_parameters():
    exp = _experiment(["uncertainty.scale=[1.0,2.0,0.5,3.0]"])
    f = exp.field
    arm = PlainArm(gravity=[4.9, 5.0, 5.1], gain=[0.1, 0.2, 0.3])
    unc = PlainUncertainty(scale=[1.0, 2.0, 0.5, 3.0])
    field = ClosedLoop(arm, f.topology, f.leader, f.critic, _cost(f), f.learning, unc, f.excitation)
    _assert_field_agrees(field, _state(exp))


def _cost(f):
    from drcc_torch.cost import Cost

    return Cost(f.Q, f.R_self, f.R_neighbor)


@pytest.mark.parametrize(("topology", "sparse"), [(Topology.random_bounded(40, 3, seed=2), True),
                                                  (Topology.ring(20), False)])
def test_split_field_on_sparse_and_large_dense_graphs(topology, sparse):
    """Edge lists (index_add along the agent axis) and the dense matmul above matrices.SMALL followers."""
    exp = _experiment([])
    f = exp.field
    field = ClosedLoop(f.system, topology, f.leader, f.critic, _cost(f), f.learning, f.uncertainty, f.excitation,
                       sparse=sparse)
    N = topology.num_agents
    gen = torch.Generator().manual_seed(5)
    y = (torch.rand(4, N, 2, generator=gen, dtype=torch.float64) * 2 - 1,
         torch.rand(4, N, 3, generator=gen, dtype=torch.float64) * 10, exp.initial_state()[2],
         torch.zeros(4, N, 2, dtype=torch.float64))
    _assert_field_agrees(field, y)


def test_split_step_equals_step_with_a_diverging_element():
    """Metrics, the divergence test and the freeze of a diverged element, in the component layout."""
    exp = _experiment([])
    x, params, z, q = _state(exp)
    x = x.clone()
    x[2] = 40.0  # element 2 ends the step at |x| ≈ 40.4, beyond the bound; the others stay below 10
    y = (x, torch.rand(params.shape, generator=torch.Generator().manual_seed(6), dtype=x.dtype) * 5, z, q)
    stepper = Stepper(exp.field, RK4(), 0.01, divergence_bound=40.2, settle_time=0.0)
    B, N = x.shape[:2]
    c = Carry(y, torch.rand(B, N, dtype=torch.float64), torch.zeros(B, N, dtype=torch.float64),
              torch.full((B, N), -1.0, dtype=torch.float64), torch.ones(B, dtype=torch.bool),
              torch.full((B,), float("nan"), dtype=torch.float64))
    t = torch.tensor(0.2, dtype=torch.float64)
    want, _ = stepper.step(t, c)
    split = SplitField(exp.field)
    c_split = c._replace(y=split.split(c.y), **{k: getattr(c, k).T.clone(memory_format=torch.contiguous_format) for k in _METRICS})
    got = stepper.step_split(t, c_split, split)
    got = got._replace(y=split.join(got.y), **{k: getattr(got, k).T for k in _METRICS})
    assert want.active.tolist() == [True, True, False, True]
    assert got.active.tolist() == want.active.tolist()
    torch.testing.assert_close(got.diverged_at, want.diverged_at, equal_nan=True)
    for name, a, b in zip(("x", "params", "z", "q"), got.y, want.y):
        torch.testing.assert_close(a, b, rtol=1e-12, atol=1e-12, msg=name)
    for key in _METRICS:
        torch.testing.assert_close(getattr(got, key), getattr(want, key), rtol=1e-12, atol=1e-12, msg=key)


def test_applies_only_where_the_layout_is_equivalent():
    assert not SplitField.applies(_experiment(["learning=adam"]).field)  # discrete law: the (B, N, n) path
    assert not SplitField.applies(_experiment(["learning.regressor=autograd"]).field)
    assert not SplitField.applies(_experiment(["experiment=vl2010", "critic=mlp_pd"]).field)


def test_split_field_with_the_critic_frozen():
    """Evaluating a learned policy (scripts/evaluate.py): θ̇ = 0 in both layouts, the rest unchanged."""
    exp = _experiment([])
    exp.field.frozen = True
    try:
        _assert_field_agrees(exp.field, _state(exp))
    finally:
        exp.field.frozen = False
