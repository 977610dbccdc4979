"""Per-element constants (:mod:`drcc_torch.models.per_element`): jobs that differ in a component's declared
constants run as one batched program with the numbers of separate runs; anything else keeps them apart."""

from __future__ import annotations

import pytest
import torch

from conftest import make_cfg
from drcc_torch.models.cost import Cost
from drcc_torch.models.excitation import SumOfSinusoids
from drcc_torch.models.layout import per_agent
from drcc_torch.models.learning import NormalizedGradient
from drcc_torch.models.per_element import NotStackable, entries, inverse, scalar, side_by_side, tile
from drcc_torch.models.systems import SingleLinkArm
from drcc_torch.workflow.batched import NotMergeable, group_key, merge, per_element_keys
from drcc_torch.workflow.config import build_experiment

F64 = {"dtype": torch.float64, "device": "cpu"}


def test_numbers_tensors_and_matrices_side_by_side():
    """A number becomes ``(B,)``, a scalar or per-agent tensor ``(1, B)`` / ``(N, B)``, a matrix ``(n, n, B)``,
    job ``j``'s value repeated over its elements; equal constants stay as they are."""
    laws = [NormalizedGradient(alpha=a) for a in (1.0, 2.0, 3.0)]
    law = side_by_side(laws, [1, 2, 1], **F64)
    assert law.alpha.tolist() == [1.0, 2.0, 2.0, 3.0] and law._stacked == {"alpha"}
    assert [l.alpha for l in laws] == [1.0, 2.0, 3.0]  # the jobs' own laws untouched
    same = [NormalizedGradient(alpha=2.0) for _ in range(2)]
    assert side_by_side(same, [1, 1], **F64) is same[0]

    arms = [
        SingleLinkArm(gravity=4.905, damping=[0.2, 0.3, 0.4]),
        SingleLinkArm(gravity=5.0, damping=0.25),
    ]
    arm = side_by_side(arms, [2, 1], **F64)
    assert arm.gravity.shape == (1, 3) and arm.gravity.tolist() == [[4.905, 4.905, 5.0]]
    assert arm.damping.tolist() == [[0.2, 0.2, 0.25], [0.3, 0.3, 0.25], [0.4, 0.4, 0.25]]
    assert (
        "gravity" in dict(arm.named_buffers()) and arms[0].gravity.ndim == 0
    )  # a buffer of the copy only
    assert (
        per_agent(arm.damping) is arm.damping
    )  # (N, B) broadcasts against (N, B) components as it is

    costs = [
        Cost.from_spec([10.0, q], 0.01, 0.05, 2, 1, discount=d) for q, d in ((5.0, 0.0), (6.0, 0.5))
    ]
    cost = side_by_side(costs, [1, 2], **F64)
    assert cost.Q.shape == (2, 2, 3) and cost.discount.tolist() == [0.0, 0.5, 0.5]
    assert cost.R_self is costs[0].R_self  # the same in both jobs: as it was
    (q00, q01), (q10, q11) = entries(cost.Q)
    assert (q00, q01, q10) == (
        10.0,
        0.0,
        0.0,
    )  # equal over the batch: numbers (folded into compiled code)
    assert q11.tolist() == [5.0, 6.0, 6.0]
    assert scalar(cost.discount) is cost.discount and scalar(torch.tensor([2.0, 2.0])) == 2.0
    r = torch.tensor([[[2.0, 4.0]]])  # a 1x1 matrix per element
    assert inverse(r).tolist() == [[[0.5, 0.25]]]


def test_tile_repeats_per_element_constants_only():
    law = side_by_side([NormalizedGradient(alpha=a) for a in (1.0, 2.0)], [1, 1], **F64)
    assert tile(law, 3).alpha.tolist() == [1.0, 2.0] * 3 and law.alpha.tolist() == [1.0, 2.0]
    plain = NormalizedGradient(alpha=2.0)
    assert tile(plain, 3) is plain


def test_differences_that_are_not_per_element_are_refused():
    with pytest.raises(NotStackable, match="t_end"):
        side_by_side([SumOfSinusoids(1.0, 10.0), SumOfSinusoids(2.0, 20.0)], [1, 1], **F64)
    with pytest.raises(NotStackable, match="classes differ"):
        side_by_side([SumOfSinusoids(), SingleLinkArm()], [1, 1], **F64)
    with pytest.raises(NotStackable, match="include_gamma"):
        side_by_side(
            [NormalizedGradient(include_gamma=True), NormalizedGradient(include_gamma=False)],
            [1, 1],
            **F64,
        )


#: jobs of three batch sizes differing in every kind of declared constant: the arm's (scalar and per agent), the
#: cost (a diagonal Q, R, discount, coupling gain), the excitation amplitude, the bound and the law's
JOBS = [
    [
        f"seed={k}",
        f"batch.size={k + 1}",
        f"system.gravity={4.905 + k}",
        f"system.damping=[0.2,{0.2 + 0.1 * k},0.3]",
        f"cost.Q=[{10 + k},{10 - k}]",
        f"cost.R_self={0.01 * (k + 1)}",
        f"cost.discount={0.1 * k}",
        f"cost.coupling_gain={1 + 0.5 * k}",
        f"excitation.amplitude={1 + k}",
        f"uncertainty.bound_scale={1 + k}",
    ]
    for k in range(3)
]
COMMON = ["logger=none", "sim.t_final=0.3", "init.state=[-1,1]", "excitation=sum_of_sinusoids"]
LAWS = {
    "least_squares": ["learning.eta={}", "learning.nu={}"],
    "normalized_gradient": ["learning.alpha={}"],
    "adam": ["learning.lr={}"],
}


@pytest.mark.parametrize("law", sorted(LAWS))
def test_a_group_over_every_kind_of_constant_runs_as_its_jobs_run(law):
    """One group (one key), one batched run, and each job's share of it (the frozen ablation's too) equal to the
    job's own run: exactly, every operation being elementwise over the batch."""
    values = ((1.0, 0.005), (2.0, 0.01), (0.5, 0.02))
    cfgs = [
        make_cfg(
            COMMON + [f"learning={law}"] + job + [t.format(v) for t, v in zip(LAWS[law], vals)]
        )
        for job, vals in zip(JOBS, values)
    ]
    assert len({group_key(c) for c in cfgs}) == 1
    exps = [build_experiment(c) for c in cfgs]
    batch = merge(exps)
    assert batch.batch_size == 6 and batch.field.cost.Q.shape == (2, 2, 6)
    together = batch.run()
    start = 0
    for e in exps:
        alone, part = e.run(), slice(start, start + e.batch_size)
        for name in ("x", "params", "residual"):
            torch.testing.assert_close(
                getattr(together, name)[:, part], getattr(alone, name), rtol=0, atol=1e-12
            )
        torch.testing.assert_close(together.frozen.x[:, part], alone.frozen.x, rtol=0, atol=1e-12)
        start += e.batch_size
    assert not torch.equal(together.x[:, 0], together.x[:, 1])  # the constants made a difference


def test_a_group_over_the_leaders_initial_state_with_the_leader_observer():
    """An exosystem leader's initial state per element (the trajectory's phase), with the distributed observer
    estimating it: each job's share equals its own run."""
    common = [
        "logger=none",
        "sim.t_final=0.3",
        "init.state=[-1,1]",
        "leader=paper_exosystem",
        "cost.feedforward=observer",
    ]
    cfgs = [
        make_cfg(
            common
            + [f"leader.initial=[{s},{c},0.0,1.0]", f"cost.observer_gain={k}", f"batch.size={k}"]
        )
        for s, c, k in ((0.0, 1.0, 1), (1.0, 0.0, 2))
    ]
    assert group_key(cfgs[0]) == group_key(cfgs[1])
    exps = [build_experiment(c) for c in cfgs]
    together = merge(exps).run()
    assert not torch.allclose(together.x0[:, 0], together.x0[:, 1])  # two leader trajectories
    for e, part in zip(exps, (slice(0, 1), slice(1, 3))):
        alone = e.run()
        for name in ("x", "params", "x0"):
            torch.testing.assert_close(
                getattr(together, name)[:, part], getattr(alone, name), rtol=0, atol=1e-12
            )


def test_per_element_keys_come_from_the_classes():
    keys = per_element_keys(make_cfg(COMMON + ["learning=least_squares"]))
    assert {
        "system.gravity",
        "cost.Q",
        "cost.discount",
        "learning.eta",
        "excitation.amplitude",
        "uncertainty.scale",
    } <= set(keys)
    assert "learning.gain_init" not in keys and "excitation.t_end" not in keys
    base = make_cfg(COMMON)
    assert group_key(make_cfg(COMMON + ["excitation.t_end=5"])) != group_key(base)
    assert group_key(make_cfg(COMMON + ["cost.feedforward=known"])) != group_key(base)
    assert group_key(make_cfg(COMMON + ["system.gravity=3", "cost.Q=4"])) == group_key(base)


class _Misbroadcast(SingleLinkArm):
    """Declares ``gain`` per element but reshapes it the wrong way: ``(1, B)`` read as ``(B, 1)``, a silent
    transpose when ``B = N``."""

    def input_matrix_sf(self, x):
        return (0.0,), (self.gain.reshape(-1, 1) if self.gain.ndim else self.gain,)


def test_the_probe_refuses_constants_that_do_not_broadcast():
    """The batched field is compared with each job's at the initial state: a wrong broadcast (same shapes,
    other numbers) makes the group run one by one instead of giving other numbers."""
    cfgs = [
        make_cfg(COMMON + [f"system.gain={g}", "batch.size=3" if g == 0.1 else "batch.size=1"])
        for g in (0.1, 0.2)
    ]
    exps = [build_experiment(c) for c in cfgs]
    merge(exps)  # the arm's own maps broadcast
    bad = [e.replace(system=_Misbroadcast(gain=g)) for e, g in zip(exps, (0.1, 0.2))]
    bad = [
        bad[0].replace(x_init=bad[0].x_init[:2], params_init=bad[0].params_init[:2]),
        bad[1],
    ]  # B = N = 3
    with pytest.raises(NotMergeable, match="differs from job"):
        merge(bad)
