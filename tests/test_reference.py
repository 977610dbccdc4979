"""drcc_torch's paper run against the numpy reference model of tests/reference.py."""

from __future__ import annotations

from reference import TOLERANCE, weight_gap

import drcc_torch


def test_paper_run_equals_numpy_reference() -> None:
    """B = 4 random initial states in [-1, 1], 100 RK4 steps at dt = 0.005: the same learned weights."""
    exp = drcc_torch.compose(
        ["logger=none", "progress=false", "batch.size=4", "init.state=[-1,1]", "sim.t_final=0.5"]
    )
    assert exp.settings.dt == 0.005 and exp.settings.num_steps == 100
    assert weight_gap(exp) < TOLERANCE
