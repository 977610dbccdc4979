"""``optimized_metric``: what Hydra's task returns, for optimising sweepers (``hparams_search=optuna``); checked
like every top-level key; returned by the batched launcher's jobs too."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from omegaconf import OmegaConf

from conftest import make_cfg, train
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


@pytest.fixture(scope="module")
def searches(tmp_path_factory):
    """``hparams_search=optuna``, 2 trials asked for at once, under the basic and the batched launcher."""
    pytest.importorskip(
        "hydra_plugins.hydra_optuna_sweeper",
        reason="hydra-optuna-sweeper is not installed (pip install -e '.[optuna]')",
    )
    root = tmp_path_factory.mktemp("optuna")
    out = {}
    for name, extra in (("basic", []), ("batched", ["hydra/launcher=batched"])):
        proc = train(
            root / name,
            "hparams_search=optuna",
            "hydra.sweeper.n_trials=2",
            "hydra.sweeper.n_jobs=2",
            *extra,
            *TINY,
            multirun=True,
        )
        assert proc.returncode == 0, proc.stderr[-3000:]
        out[name] = root / name
        out[f"{name} output"] = proc.stdout + proc.stderr
    return out


def _jobs(sweep):
    return sorted(p for p in sweep.iterdir() if p.is_dir() and not p.name.startswith("."))


def test_two_optuna_trials_find_the_best_jobs_metric(searches):
    sweep = searches["basic"]
    best = OmegaConf.to_container(OmegaConf.load(sweep / "optimization_results.yaml"))
    assert math.isfinite(best["best_value"])
    jobs = _jobs(sweep)
    assert [j.name.split("_", 1)[0] for j in jobs] == ["0", "1"]
    assert all(
        j.name.split("_", 1)[1].startswith("learning.alpha=") for j in jobs
    )  # the swept key only
    values = {j: _worst_settled(j) for j in jobs}
    winner = min(values, key=values.get)
    assert best["best_value"] == pytest.approx(values[winner], rel=1e-12)
    assert max(values.values()) > values[winner]  # two trials, two values: the minimum was chosen
    alpha = next(
        o.split("=", 1)[1]
        for o in OmegaConf.load(winner / ".hydra" / "overrides.yaml")
        if o.startswith("learning.alpha=")
    )
    assert float(alpha) == pytest.approx(best["best_params"]["learning.alpha"], rel=1e-12)
    assert 0.1 <= float(alpha) <= 3  # conf/hparams_search/optuna.yaml's search space


def test_the_batched_launchers_jobs_return_the_same_metric(searches):
    """One batched run of both trials: the same folders, and the same best value (the JobReturns' values)."""
    basic, batched = searches["basic"], searches["batched"]
    assert "2 jobs as one run of 2 elements" in searches["batched output"]
    assert [j.name for j in _jobs(batched)] == [j.name for j in _jobs(basic)]
    a, b = (
        OmegaConf.to_container(OmegaConf.load(s / "optimization_results.yaml"))
        for s in (basic, batched)
    )
    assert b["best_params"] == a["best_params"]
    assert b["best_value"] == pytest.approx(a["best_value"], rel=1e-12, abs=0)
