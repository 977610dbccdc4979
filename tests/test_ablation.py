"""Ablations in every run (LEARNING.md §4): the frozen-critic runs as extra batch elements, weight travel,
excitation and the quadratic critic's smallest eigenvalue."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from drcc_torch.errors import ConfigError
from drcc_torch.models.layout import flip, join
from drcc_torch.sim.state import joint_internal
from drcc_torch.workflow.config import build_experiment
from tests.conftest import make_cfg

PAPER = [
    "logger=none",
    "sim.t_final=0.6",
    "metrics.settle_time=0.2",
    "batch.size=3",
    "init.state=[-1,1]",
]


def _with_ablation(exp, on=True):
    return exp.replace(settings=dataclasses.replace(exp.settings, frozen_ablation=on))


@pytest.mark.parametrize(
    "extra", [[], ["uncertainty.scale=[1.0,0.5,2.0]"], ["learning=adam", "learning.lr=0.5"]]
)
def test_frozen_ablation_equals_the_two_runs_it_replaces(extra):
    exp = build_experiment(make_cfg(PAPER + ["ablation.frozen=false", *extra]))
    both = _with_ablation(exp).run()
    alone, frozen = exp.run(), exp.frozen().run()
    for name in ("x", "params", "u", "residual", "uncertainty"):
        torch.testing.assert_close(getattr(both, name), getattr(alone, name), rtol=0, atol=1e-12)
        torch.testing.assert_close(
            getattr(both.frozen, name), getattr(frozen, name), rtol=0, atol=1e-12
        )
    for key, value in frozen.metrics.items():
        if (
            key != "excitation_min"
        ):  # (Φ of a frozen law's run is computed by another path: same numbers)
            torch.testing.assert_close(
                both.metrics_frozen[key], value, rtol=0, atol=1e-12, equal_nan=True, msg=key
            )
    assert float(both.metrics_frozen["weight_travel"].abs().max()) == 0.0
    assert (
        float((both.params[-1] - both.params[0]).abs().max()) > 1e-3
    )  # the learned half did learn


def test_weight_travel_and_value_min_eig_from_the_trajectory():
    rollout = build_experiment(
        make_cfg(PAPER + ["init.weights=[[3,1,1],[2,2,-1],[1,4,0.5]]"])
    ).run()
    travel = torch.linalg.vector_norm(rollout.final_params - rollout.params[0], dim=-1)
    torch.testing.assert_close(rollout.metrics["weight_travel"], travel, rtol=0, atol=1e-12)
    w = rollout.params  # (T, B, N, 3): P = [[w1, w3/2], [w3/2, w2]]
    P = torch.stack(
        (torch.stack((w[..., 0], w[..., 2] / 2), -1), torch.stack((w[..., 2] / 2, w[..., 1]), -1)),
        -2,
    )
    expected = torch.linalg.eigvalsh(P)[..., 0].amin(0)
    torch.testing.assert_close(rollout.metrics["value_min_eig"], expected, rtol=0, atol=1e-12)
    # follower 1 starts at λmin([[3, .5], [.5, 1]]) = 2 − √1.25
    assert float(rollout.metrics["value_min_eig"][0, 0]) <= 2 - 1.25**0.5 + 1e-12


def test_excitation_min_is_the_mean_gram_of_the_regressor():
    exp = build_experiment(
        make_cfg(["experiment=vl2010", "logger=none", "ablation.frozen=false", "sim.t_final=2"])
    )
    rollout = exp.run()
    f = exp.field
    every = exp.settings.log_every
    grams = []
    for k in range(len(rollout.t) - 1):  # the recorded points before the last
        y = (
            rollout.x[k],
            rollout.params[k],
            torch.zeros(1, 0, dtype=torch.float64),
            torch.zeros(1, 1, 2, dtype=torch.float64),
            (),
        )
        phi = flip(
            join(f.regressor_at(float(rollout.t[k]), joint_internal(y), f.regressor))
        )  # (B, N, p)
        grams.append(phi[..., :, None] * phi[..., None, :])
    assert len(grams) == exp.settings.num_steps // every
    expected = torch.linalg.eigvalsh(torch.stack(grams).mean(0))[..., 0]
    torch.testing.assert_close(rollout.metrics["excitation_min"], expected, rtol=1e-9, atol=1e-12)
    assert float(expected) > 1e-4


def test_ablation_auto_follows_the_batch_size():
    def enabled(*overrides):
        return build_experiment(make_cfg(["logger=none", *overrides])).settings.frozen_ablation

    assert enabled() and enabled("batch.size=64")
    assert not enabled("batch.size=65") and not enabled("ablation.frozen=false")
    assert enabled("batch.size=65", "ablation.frozen=true")
    with pytest.raises(ConfigError) as info:
        build_experiment(make_cfg(["ablation.frozen=sometimes"]))
    assert info.value.key == "ablation.frozen"
