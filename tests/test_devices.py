"""``device=...``: every tensor of a run lives on the configured device.

Checked on PyTorch's ``meta`` device, which follows CUDA's rules (an operation that meets a CPU tensor
other than a 0-d one fails) without a GPU: a tensor created without the configured device anywhere in the
hot path fails these tests the way it would fail ``device=cuda``. The numbers themselves are not computed
there; GPU timings come from ``scripts/benchmark.py --device cuda`` on a GPU machine.
"""

from __future__ import annotations

import pytest
import torch

from conftest import make_cfg
from drcc_torch.workflow import settings
from drcc_torch.workflow.config import build_experiment
from drcc_torch.sim.state import joint_internal


@pytest.fixture(autouse=True)
def _meta_allowed(monkeypatch):
    """``device=meta`` is refused from the command line (no run can compute there); here it stands in for CUDA."""
    monkeypatch.setattr(settings, "DEVICE_TYPES", (*settings.DEVICE_TYPES, "meta"))


CASES = {
    "paper": [],
    "sparse neighbour sums": ["sim.sparse=true"],
    "vl2010 with probing": ["experiment=vl2010", "excitation.t_end=10"],
    "mlp_pd, autograd regressor": [
        "experiment=vl2010",
        "critic=mlp_pd",
        "critic.hidden=[5]",
        "critic.output_dim=3",
    ],
    "polynomial critic": ["experiment=vl2010", "critic=polynomial", "critic.degree=4"],
    "adam": ["learning=adam"],
    "linear leader and system": ["system=linear", "leader=linear", "cost=unit"],
    "per-element uncertainty": ["uncertainty.scale=[1.0,2.0]"],
}


def _experiment(overrides):
    return build_experiment(
        make_cfg(
            [
                "device=meta",
                "batch.size=2",
                "init.state=[-1,1]",
                "sim.t_final=0.06",
                "sim.dt=0.02",
                "sim.log_every=2",
                "logger=none",
                *overrides,
            ]
        )
    )


@pytest.mark.parametrize("case", list(CASES))
def test_a_run_stays_on_the_configured_device(case):
    rollout = _experiment(CASES[case]).run()
    for name in ("x", "x0", "error", "u", "params", "residual", "uncertainty"):
        assert getattr(rollout, name).device.type == "meta", name
    assert all(v.device.type == "meta" for v in rollout.metrics.values())


def test_a_field_evaluation_at_a_tensor_time_stays_on_the_configured_device():
    exp = _experiment([])
    t = torch.tensor(
        0.1, dtype=torch.float64, device="meta"
    )  # as the compiled chunk makes it: on the device
    rates, signals = exp.field(t, joint_internal(exp.initial_state()))
    leaves = [
        v for part in (*rates, *signals) for v in (part if isinstance(part, tuple) else (part,))
    ]
    assert all(v.device.type == "meta" for v in leaves if torch.is_tensor(v))
