"""The engine chain (:mod:`drcc_torch.sim.engine.chain`): which engines a run gets, in which order, and that an
engine that cannot run hands the run to the next one, said once, with the eager numbers."""

from __future__ import annotations

import dataclasses
import logging

import pytest
import torch

import drcc_torch
from drcc_torch.sim.engine import chain
from drcc_torch.sim.engine.base import Unavailable
from drcc_torch.sim.engine.traced import Traced
from drcc_torch.sim.stepper import Stepper

BASE = [
    "logger=none",
    "progress=false",
    "ablation.frozen=false",
    "init.state=[-1,1]",
    "batch.size=2",
    "sim.t_final=0.5",
]


def _stepper(*overrides: str, compile: bool, trace: bool) -> Stepper:
    exp = drcc_torch.compose([*BASE, *overrides])
    return Stepper(
        exp.field, exp.integrator, exp.settings.dt, 1e6, 0.0, compile=compile, trace=trace
    )


@pytest.mark.parametrize(
    "overrides, compile, trace, names",
    [
        ([], True, True, ["compiled", "traced", "eager"]),
        ([], False, True, ["traced", "eager"]),
        ([], True, False, ["compiled", "eager"]),
        ([], False, False, ["eager"]),
        # the autograd regressor's backward pass is not the tracer's to record
        (
            ["critic=mlp_pd", "critic.hidden=[4]", "critic.output_dim=3"],
            True,
            True,
            ["compiled", "eager"],
        ),
    ],
)
def test_a_run_gets_its_engines_best_first_and_eager_last(overrides, compile, trace, names):
    stepper = _stepper(*overrides, compile=compile, trace=trace)
    assert [e.name for e in stepper.engines.engines] == names
    assert stepper.compile is (names[0] == "compiled")
    assert not stepper.traced  # a trace is made at the first segment


def test_a_chain_without_the_eager_engine_is_refused():
    with pytest.raises(ValueError, match="ends with the eager engine"):
        chain.Chain([])


def _runs(**settings):
    exp = drcc_torch.compose([*BASE, "sim.compile=false"])
    return exp.replace(settings=dataclasses.replace(exp.settings, **settings)).run()


def test_an_unavailable_engine_hands_the_run_to_the_next_one_said_once(monkeypatch, caplog):
    """A traced engine that cannot run (here: one that refuses at every call) leaves the run to the eager one from
    its first segment: the run's numbers are the eager run's exactly, ``stats["traced"]`` is false, and the chain
    says why once, not at every segment."""
    calls = []

    class Refusing(Traced):
        def segment(self, *args):
            calls.append(1)
            raise Unavailable("refused here")

    monkeypatch.setattr(chain, "Traced", Refusing)
    plain = _runs(trace=False)
    with caplog.at_level(logging.INFO, logger="drcc_torch.sim"):
        refused = _runs(trace=True)
    assert calls == [1]
    said = [m for m in caplog.messages if "refused here" in m]
    assert said == ["sim.trace: refused here; this run goes on eagerly"]
    assert not refused.stats["traced"] and not refused.stats["compiled"]
    for name in ("x", "params", "u", "residual"):
        torch.testing.assert_close(
            refused.trajectory()[name], plain.trajectory()[name], rtol=0, atol=0
        )


def test_a_new_engine_is_one_class(monkeypatch):
    """An engine is ``name``, ``level`` and ``segment``: one that runs the eager reference under another name
    (standing in for a new engine) runs every segment of the run and gives the eager numbers."""
    seen = []

    class Counting:
        name, level = "counting", logging.INFO

        def __init__(self, stepper):
            self.stepper = stepper

        def segment(self, s, points, every, last, recorded, rows, sums):
            seen.append(points)
            return self.stepper.segment_eager(s, points, every, last, recorded, rows, sums)

    monkeypatch.setattr(chain, "Traced", Counting)
    plain = _runs(trace=False)
    counted = _runs(trace=True)
    assert sum(seen) == plain.x.shape[0] - 1  # every recorded point but the last (the run's end)
    torch.testing.assert_close(counted.params, plain.params, rtol=0, atol=0)
