"""The run lifecycle is written once (drcc_torch.workflow.lifecycle): the single run, a batched group and the
Python API run through :func:`~drcc_torch.workflow.lifecycle.run_shares`, and no other module of the workflow
(the layer that runs experiments into folders) handles signals or periodic checkpoints (the simulation below it
only passes its ``control`` and ``on_snapshot`` on). Its behaviour is tested where each path is:
tests/test_faults.py (SIGTERM and resume for all three), tests/test_batched.py."""

from __future__ import annotations

import ast
from pathlib import Path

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
