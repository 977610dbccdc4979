"""The run lifecycle is written once (drcc_torch.workflow.lifecycle): the single run, a batched group and the
Python API run through :func:`~drcc_torch.workflow.lifecycle.run_shares`, and no other module of the workflow
(the layer that runs experiments into folders) handles signals or periodic checkpoints (the simulation below it
only passes its ``control`` and ``on_snapshot`` on). Its behaviour is tested where each path is:
tests/test_faults.py (SIGTERM and resume for all three), tests/test_batched.py."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import drcc_torch

PACKAGE = Path(drcc_torch.__file__).resolve().parent
LIFECYCLE = PACKAGE / "workflow" / "lifecycle.py"


def _calls(path: Path) -> list[tuple[str, set[str]]]:
    """``(called name, keyword names)`` of every call in ``path``."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Call):
            f = node.func
            name = (
                f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
            )
            out.append((name, {k.arg for k in node.keywords if k.arg}))
    return out


def test_only_the_lifecycle_handles_signals_and_periodic_checkpoints():
    handled = []
    for path in [
        *(PACKAGE / "workflow").rglob("*.py"),
        *(PACKAGE.parent / "hydra_plugins").rglob("*.py"),
    ]:
        if path == LIFECYCLE:
            continue
        for name, keywords in _calls(path):
            if name in ("StopSignals", "checkpoint_control") or "on_snapshot" in keywords:
                handled.append(f"{path.name}: {name}({', '.join(sorted(keywords))})")
    assert not handled
    assert {"StopSignals", "checkpoint_control"} <= {name for name, _ in _calls(LIFECYCLE)}


def test_the_single_run_and_the_batched_group_call_the_lifecycle():
    launcher = PACKAGE.parent / "hydra_plugins" / "drcc_torch_launcher" / "batched_launcher.py"
    for path in (PACKAGE / "workflow" / "train.py", launcher):
        assert "run_shares" in {name for name, _ in _calls(path)}, path.name
    api = {name for name, _ in _calls(PACKAGE / "workflow" / "api.py")}
    assert "run_training" in api  # drcc_torch.train: the single run's path


def test_a_stop_while_a_segment_compiles_ends_the_run_before_that_segment(monkeypatch):
    """SIGTERM during a compilation (minutes when cold) must not wait for it: a stop requested inside
    :func:`~drcc_torch.sim.engine.base.compiling` raises there, the run ends stopped at the segment's start,
    and continuing from that state gives the uninterrupted run's numbers."""
    import torch

    from drcc_torch.sim.engine.base import compiling, request_stop
    from drcc_torch.sim.stepper import Stepper

    args = ["sim.t_final=1", "sim.dt=0.01", "logger=none", "ablation.frozen=false"]
    exp = drcc_torch.compose(args)
    whole = exp.run()
    segment, calls = Stepper.segment, []

    def stopped_while_compiling(self, s, *rest):
        calls.append(s.step)
        if len(calls) == 3:  # the third segment "compiles", and a SIGTERM comes meanwhile
            with compiling():
                request_stop()
                raise AssertionError("request_stop returned inside a compiling section")
        return segment(self, s, *rest)

    monkeypatch.setattr(Stepper, "segment", stopped_while_compiling)
    try:
        part = exp.run()
    finally:
        request_stop(False)
    monkeypatch.setattr(Stepper, "segment", segment)
    assert part.stats["stopped"] and part.final.step == calls[2] > 0
    rest = exp.run(start=part.final, history=part.history)
    torch.testing.assert_close(rest.final_params, whole.final_params, rtol=0, atol=1e-12)
    for key, value in whole.metrics.items():
        torch.testing.assert_close(rest.metrics[key], value, rtol=0, atol=1e-12, equal_nan=True)


def test_a_stop_requested_outside_a_compilation_waits_for_the_next_point():
    """Outside a compiling section a stop request only says so: the run stops at its next recorded point."""
    from drcc_torch.sim.engine.base import Stopped, compiling, request_stop

    try:
        request_stop()  # no section open: returns
        with pytest.raises(Stopped):  # a section opened after the request ends at once
            with compiling():
                pass
    finally:
        request_stop(False)
    with compiling():  # the run that asked is over: sections open again
        pass
