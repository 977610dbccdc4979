"""A batch of B scenarios is B independent runs (DESIGN §1)."""

from __future__ import annotations

import torch

from conftest import make_cfg
from drcc_torch.workflow.config import build_experiment


def test_eight_in_a_batch_equal_eight_runs_of_one():
    base = ["sim.t_final=2", "init.state=[-1.0,1.0]"]
    batch = build_experiment(make_cfg(base + ["batch.size=8", "seed=3"]))
    assert batch.x_init.std(0).min() > 0.1  # different initial states
    together = batch.run()
    for b in range(8):
        single = batch.with_initial_states(batch.x_init[b : b + 1]).run()
        for name in ("x", "params", "error", "u", "residual"):
            torch.testing.assert_close(
                getattr(single, name)[:, 0], getattr(together, name)[:, b], rtol=0, atol=1e-12
            )
        for key, value in together.metrics.items():
            torch.testing.assert_close(
                single.metrics[key][0], value[b], rtol=0, atol=1e-12, equal_nan=True, msg=key
            )
