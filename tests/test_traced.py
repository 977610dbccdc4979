"""``sim.trace``: an eager run replays its step from a trace where the trace is exact, and steps from Python
where it is not (a branch on a tensor's value, Python state the trace would freeze, the autograd regressor)."""

from __future__ import annotations

import dataclasses
import logging
import warnings

import pytest
import torch

import drcc_torch
from drcc_torch.errors import ConfigError
from drcc_torch.models.layout import per_agent, shape
from drcc_torch.models.systems import SingleLinkArm
from drcc_torch.sim.engine.traced import plain_shapes

BASE = [
    "logger=none",
    "progress=false",
    "sim.compile=false",
    "ablation.frozen=false",
    "init.state=[-1,1]",
    "batch.size=2",
    "sim.t_final=0.5",
]


def _runs(*overrides: str, experiment=None):
    """The same experiment stepped from Python and replayed from its trace."""
    exp = experiment or drcc_torch.compose([*BASE, *overrides])
    plain = exp.replace(settings=dataclasses.replace(exp.settings, trace=False)).run()
    traced = exp.replace(settings=dataclasses.replace(exp.settings, trace=True)).run()
    return plain, traced


def _gap(a, b) -> float:
    """The largest difference between two rollouts' recorded trajectories, final states and metrics."""
    pairs = [
        (a.x, b.x),
        (a.x0, b.x0),
        (a.error, b.error),
        (a.params, b.params),
        (a.u, b.u),
        (a.residual, b.residual),
        (a.uncertainty, b.uncertainty),
        (a.bound, b.bound),
        *zip(a.final.y[:2], b.final.y[:2]),
        *((a.metrics[k], b.metrics[k]) for k in a.metrics),
    ]
    return max(float((u - v).abs().nan_to_num().max()) for u, v in pairs)


@pytest.mark.parametrize(
    "overrides",
    [
        [],
        ["experiment=vl2010", "learning=least_squares"],
        ["experiment=vl2010", "learning=extrapolation"],
        ["learning=adam"],
        ["learning.projection=0.01", "learning.weight_bound=50"],
        ["leader=paper_exosystem", "cost.feedforward=observer"],
        ["critic=polynomial", "excitation=sum_of_sinusoids"],
        ["sim.sparse=true", "integrator=euler"],
        [
            "metrics.settle_time=0.0125"
        ],  # a chunk from step 3, where no point is recorded: its row is not counted
    ],
)
def test_a_traced_run_gives_the_eager_numbers(overrides):
    """Every shipped law (least squares and extrapolation on VL2010's problem: on the paper's they diverge
    in the first steps), safeguard, leader observer, basis, probe and graph form traces, and the replayed
    run records what the steps from Python record (the leader's time as a tensor instead of a number moves
    the last digits only)."""
    plain, traced = _runs(*overrides)
    assert traced.stats["traced"] and not plain.stats["traced"]
    assert _gap(plain, traced) < 1e-9
    assert (
        float((plain.params[-1] - plain.params[0]).abs().max()) > 1e-3
    )  # the weights moved: it learned
    assert bool(
        plain.final.diverged_at.isnan().all()
    )  # and nothing diverged (frozen elements would compare little)


class _Switching(SingleLinkArm):
    """The arm with its damping switched by a branch on the state's value: a Python ``if`` on a tensor, which a
    trace would freeze at the first state's branch."""

    def drift_sf(self, x):
        x1, x2 = x
        damping = 5.0 if bool((x1.abs() > 0.5).any()) else 0.0
        return x2, -per_agent(self.gravity) * torch.sin(x1) - damping * x2


class _Counting(SingleLinkArm):
    """The arm with gravity scaled by the number of its evaluations so far: Python state that changes at every
    call without touching a tensor's value, which a trace would bake in as its first call's number."""

    def __init__(self) -> None:
        super().__init__()
        self.calls = 0

    def drift_sf(self, x):
        self.calls += 1
        x1, x2 = x
        return x2, -(per_agent(self.gravity) * (1.0 + 1e-3 * self.calls)) * torch.sin(
            x1
        ) - per_agent(self.damping) * x2


@pytest.mark.parametrize(
    "system, said",
    [(_Switching, "the tracer warned at"), (_Counting, "disagrees with the eager one")],
)
def test_a_trace_that_would_freeze_python_is_refused(system, said, caplog):
    """A branch on a tensor's value (the tracer warns) and Python state the trace would fix (its check against
    the eager steps disagrees) both leave the run stepping from Python, with the reason logged, so its
    numbers are the eager ones; replayed regardless, the switching arm's branch would never flip."""
    base = drcc_torch.compose(
        [*BASE, "batch.size=1", "init.state=[[[0.3,2.0],[0.2,0.0],[0.1,0.0]]]"]
    )
    exp = base.replace(system=system())
    with caplog.at_level(logging.INFO, logger="drcc_torch.sim"):
        plain, traced = _runs(experiment=exp)
    assert not traced.stats["traced"]
    assert said in caplog.text
    if (
        system is _Switching
    ):  # (the counting arm's numbers depend on how often it was called before)
        assert _gap(plain, traced) == 0.0
        assert "test_traced.py" in caplog.text  # where the branch is
        # the branch flips during the run (every |x1| starts below 0.5, the first follower's passes it), so a
        # trace frozen at the first state's branch, the arm without damping, would give other numbers
        angles = plain.x[..., 0].abs()
        assert bool((angles[0] < 0.5).all()) and bool((angles > 0.5).any())
        frozen = exp.replace(
            system=SingleLinkArm(damping=0.0),
            settings=dataclasses.replace(exp.settings, trace=False),
        ).run()
        assert _gap(plain, frozen) > 1e-3


def test_the_autograd_regressor_and_sim_trace_false_step_from_python():
    """A network critic's regressor comes from a backward pass, which a trace does not record: not traced."""
    r = drcc_torch.compose([*BASE, "critic=mlp", "sim.t_final=0.05"]).run()
    assert r.stats["traced"] is False
    r = drcc_torch.compose([*BASE, "sim.trace=false", "sim.t_final=0.05"]).run()
    assert r.stats["traced"] is False
    with pytest.raises(ConfigError, match=r"sim\.trace: must be true or false"):
        drcc_torch.compose([*BASE, "sim.trace=sometimes"])


def test_shape_reads_plain_numbers_while_tracing():
    """Inside a trace a tensor's shape entries are traced tensors (so a branch on them warns);
    ``layout.shape`` gives numbers there while the engine traces (``plain_shapes``), and is ``.shape`` outside."""
    seen = []

    def f(x):
        seen.append((type(x.shape[0]), type(shape(x)[0])))
        return x * 2

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with plain_shapes():
            torch.jit.trace(f, (torch.ones(3, 2),), check_trace=False)
        torch.jit.trace(f, (torch.ones(3, 2),), check_trace=False)  # without: the tracer's tensors
    assert seen == [(torch.Tensor, int), (torch.Tensor, torch.Tensor)]
    assert shape(torch.ones(4, 5)) == (4, 5)


@pytest.mark.parametrize("trace", [False, True])
def test_a_recorded_point_costs_no_evaluation_of_its_own(trace):
    """A point is written from the signals of its step's first evaluation (the field at the point), so a run
    evaluates the field ``stages`` times a step and once more for its last point, as ``stats["evaluations"]``
    says: RK4 over 100 steps recorded every 10, 401 evaluations, not the 411 of a point evaluated apart.
    Traced, the traces and their check add their own, once: the replayed steps call no Python."""
    base = drcc_torch.compose(
        [*BASE, "batch.size=1", "sim.t_final=0.5", f"sim.trace={str(trace).lower()}"]
    )
    arm = SingleLinkArm()
    calls = []
    original = arm.drift_sf
    arm.drift_sf = lambda x: (calls.append(1), original(x))[1]
    r = base.replace(system=arm).run()
    assert r.stats["steps"] == 100 and r.stats["evaluations"] == 401
    assert r.stats["traced"] is trace
    if not trace:
        assert len(calls) == 401
    else:  # two traces (the step and the recording step, 4 evaluations each), the eager side of their check
        # (2 steps: 8), the last point (1)
        assert len(calls) == 4 + 4 + 8 + 1
