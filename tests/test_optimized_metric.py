"""``optimized_metric``: what Hydra's task returns, for optimising sweepers (``hydra/sweeper=optuna``); checked
like every top-level key."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import make_cfg
from drcc_torch.errors import ConfigError
from drcc_torch.workflow.config import read_settings
from drcc_torch.workflow.settings import OPTIMIZABLE
from drcc_torch.workflow.train import final_metrics, optimized_value, run_training

#: a run that reaches metrics.settle_time, so that the default metric has a value
TINY = [
    "sim.t_final=0.5",
    "metrics.settle_time=0.25",
    "logger=none",
    "figures=false",
    "ablation.baselines=[]",
]


def _worst_settled(job) -> float:
    """The default metric from a job's results.json: the largest tracking error after settling, over every
    batch element and follower."""
    res = json.loads((job / "results.json").read_text())
    return float(np.max(np.asarray(res["metrics"]["tracking_error_max_after_settle"], dtype=float)))


def test_a_bad_name_is_one_line_with_the_closest():
    with pytest.raises(ConfigError) as err:
        read_settings(make_cfg(["optimized_metric=final/tracking_eror_max_after_settle_worst"]))
    message = str(err.value)
    assert err.value.key == "optimized_metric" and "\n" not in message
    assert message.endswith("did you mean final/tracking_error_max_after_settle_worst?")
    with pytest.raises(ConfigError, match="optimized_metric"):
        read_settings(make_cfg(["optimized_metric=3"]))


def test_the_run_returns_its_metric_and_null_returns_nothing(tmp_path):
    cfg = make_cfg([*TINY, "init.state=[-1,1]", "batch.size=3"])
    rollout = run_training(cfg, tmp_path / "run")["rollout"]
    finals = final_metrics(rollout)
    assert set(OPTIMIZABLE) <= finals.keys()  # every name allowed is one every run has
    value = optimized_value(cfg, rollout)
    assert value == _worst_settled(tmp_path / "run") and math.isfinite(value) and value > 0
    named = make_cfg([*TINY, "optimized_metric=final/iae"])
    assert optimized_value(named, rollout) == pytest.approx(
        float(
            np.mean(json.loads((tmp_path / "run" / "results.json").read_text())["metrics"]["iae"])
        ),
        rel=1e-12,
    )
    assert optimized_value(make_cfg([*TINY, "optimized_metric=null"]), rollout) is None
