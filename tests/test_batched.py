"""``hydra/launcher=batched``: a multirun's compatible jobs as one batched run, every job folder as the basic
launcher writes it."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

import drcc_torch
from conftest import CONF, ROOT, make_cfg, train
from drcc_torch.workflow.batched import NotMergeable, group_key, merge
from drcc_torch.workflow.config import build_experiment
from drcc_torch.workflow.summary import collect
from drcc_torch.workflow.io import read_trajectory

#: 16 jobs over the four per-element kinds of key; init.weights=-100 diverges within 0.1 s
SWEEP = [
    "seed=0,1",
    "learning.alpha=1,3",
    "init.weights=1,-100",
    "uncertainty.scale=0.5,1",
    "init.state=[-1,1]",
    "sim.t_final=0.5",
    "checkpoint.every=null",
]
#: the default suite's 2 of them (seeds, rates and scales per element are checked in process, below)
SMALL = [
    "seed=1",
    "learning.alpha=3",
    "init.weights=1,-100",
    "uncertainty.scale=0.5",
    "init.state=[-1,1]",
    "sim.t_final=0.5",
    "checkpoint.every=null",
]


def _close(a, b, where: str, tol: float = 1e-12) -> None:
    """Equal structures, numbers to ``tol`` (NaN and None where the other has them)."""
    if isinstance(a, dict):
        assert set(a) == set(b), (where, set(a) ^ set(b))
        for k in a:
            _close(a[k], b[k], f"{where}.{k}", tol)
    elif isinstance(a, list):
        assert len(a) == len(b), where
        for u, v in zip(a, b):
            _close(u, v, where, tol)
    elif isinstance(a, float) and isinstance(b, float):
        assert (math.isnan(a) and math.isnan(b)) or abs(a - b) <= tol, (where, a, b)
    else:
        assert a == b, (where, a, b)


def _both(root: Path, sweep: list[str]) -> dict[str, tuple[Path, subprocess.CompletedProcess]]:
    out = {}
    for name, extra in (("basic", []), ("batched", ["hydra/launcher=batched"])):
        proc = train(root / name, *extra, *sweep, multirun=True)
        assert proc.returncode == 0, proc.stderr[-3000:]
        out[name] = (root / name, proc)
    return out


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory):
    return _both(tmp_path_factory.mktemp("sweeps"), SMALL)


def _jobs(sweep: Path) -> list[Path]:
    return sorted(
        p for p in sweep.iterdir() if p.is_dir() and not p.name.startswith(".")
    )  # (.groups: not jobs)


def test_batched_sweep_writes_what_the_basic_launcher_writes(sweeps):
    _same_folders(sweeps, 2)


@pytest.mark.slow
def test_a_16_job_sweep_over_every_per_element_key_equals_the_basic_launchers(tmp_path):
    _same_folders(_both(tmp_path, SWEEP), 16)


def _names(folder: Path) -> list[str]:
    """A job folder's entries, TensorBoard's event files (named by time and process) as one name."""
    return sorted(
        "events.out.tfevents.*" if p.name.startswith("events.out.tfevents.") else p.name
        for p in folder.iterdir()
    )


def _same_folders(sweeps: dict, count: int) -> None:
    """Every job folder of the batched sweep holds what the basic launcher's does, to 1e-12; half diverge."""
    (basic, _), (batched, proc) = sweeps["basic"], sweeps["batched"]
    assert (
        f"{count} jobs as one run of {count} elements (twice that" in proc.stdout + proc.stderr
    )  # one group
    jobs = _jobs(basic)
    assert [p.name for p in _jobs(batched)] == [p.name for p in jobs] and len(jobs) == count
    assert {p.name.split("_", 1)[0] for p in jobs} == {str(k) for k in range(count)}
    diverged = 0
    for job in jobs:
        other = batched / job.name
        assert _names(other) == _names(job)
        a, b = (json.loads((d / "results.json").read_text()) for d in (job, other))
        _close(a, b, job.name)
        diverged += any(a["diverged"])
        ta, tb = read_trajectory(job), read_trajectory(other)
        assert ta.keys() == tb.keys()
        for k in ta:
            np.testing.assert_allclose(tb[k], ta[k], rtol=0, atol=1e-12, err_msg=f"{job.name}: {k}")
        for f in ("overrides.yaml", "config.yaml"):
            assert OmegaConf.load(other / ".hydra" / f) == OmegaConf.load(job / ".hydra" / f)
        assert json.loads((other / "status.json").read_text())["status"] == "complete"
        ca, cb = (torch.load(d / "checkpoint.pt", weights_only=True) for d in (job, other))
        torch.testing.assert_close(cb["params"], ca["params"], rtol=0, atol=1e-12)
        assert cb["config"] == ca["config"]
        assert "run in a batched group" in (other / "train.log").read_text()
    assert (
        diverged == count // 2
    )  # the init.weights=-100 jobs diverge and leave the others as they are
    assert (batched / "multirun.yaml").is_file()


def test_batched_sweep_folders_read_back_unchanged(sweeps):
    """summarize, TensorBoard's scalars and HPARAMS, and load_run see the batched folders as the basic ones."""
    (basic, _), (batched, _) = sweeps["basic"], sweeps["batched"]
    rows = {r["job"]: r for r in collect(basic)}
    for row in collect(batched):
        ref = rows[row["job"]]
        assert row["status"] == "complete" and row["overrides"] == ref["overrides"]
        for k, v in row.items():
            if isinstance(v, float):
                assert (math.isnan(v) and math.isnan(ref[k])) or abs(v - ref[k]) <= 1e-12, k
    job = "0_init.weights=1"  # the one swept key of SMALL
    events = {}
    for name, sweep in (("basic", basic), ("batched", batched)):
        acc = EventAccumulator(str(sweep / job))
        acc.Reload()
        events[name] = acc
    tags = events["basic"].Tags()["scalars"]
    assert tags == events["batched"].Tags()["scalars"] and "tracking/agent1" in tags
    for tag in tags:
        a, b = (
            np.array([(e.step, e.value) for e in events[k].Scalars(tag)])
            for k in ("basic", "batched")
        )
        np.testing.assert_array_equal(b, a, err_msg=tag)
    hparams = events["batched"].PluginTagToContent("hparams")
    assert (
        hparams.keys() == events["basic"].PluginTagToContent("hparams").keys() and len(hparams) == 3
    )
    assert b"seed" in hparams["_hparams_/session_start_info"]
    runs = [drcc_torch.load_run(sweep / job) for sweep in (basic, batched)]
    E = torch.tensor([[0.3, -0.2]], dtype=torch.float64)
    torch.testing.assert_close(
        runs[1].value(E, agent=2), runs[0].value(E, agent=2), rtol=0, atol=1e-12
    )


def test_an_invalid_job_fails_alone(tmp_path):
    proc = train(
        tmp_path,
        "hydra/launcher=batched",
        "learning.alpha=-1,1,2",
        "sim.t_final=0.2",
        "logger=none",
        "init.state=[-1,1]",
        multirun=True,
    )
    assert proc.returncode == 1  # the sweep report lists the failed job
    status = {p.name: json.loads((p / "status.json").read_text()) for p in _jobs(tmp_path)}
    bad = status.pop("0_learning.alpha=-1")
    assert bad["status"] == "failed" and "learning.alpha" in bad["reason"]
    assert status.keys() == {"1_learning.alpha=1", "2_learning.alpha=2"}
    assert [s["status"] for s in status.values()] == ["complete", "complete"]


def test_grouping_and_merging():
    """Jobs differing in per-element keys share a group; other keys split it. A merged experiment's run equals
    the runs of its jobs (per-element rates and uncertainty scales as tensors)."""
    common = ["logger=none", "sim.t_final=0.3", "init.state=[-1,1]", "ablation.frozen=false"]
    cfgs = [
        make_cfg(
            common
            + [f"seed={s}", f"learning.alpha={a}", f"uncertainty.scale={u}", f"batch.size={b}"]
        )
        for s, a, u, b in ((0, 1.0, 1.0, 1), (1, 2.0, 0.5, 3), (2, 0.5, 2.0, 2))
    ]
    assert len({group_key(c) for c in cfgs}) == 1
    assert group_key(make_cfg(common + ["sim.dt=0.01"])) != group_key(cfgs[0])
    assert group_key(make_cfg(common + ["critic=polynomial"])) != group_key(cfgs[0])
    # a network critic's seed shapes its initial parameters only (held per job): one group
    assert group_key(make_cfg(common + ["critic=mlp", "seed=0"])) == group_key(
        make_cfg(common + ["critic=mlp", "seed=1"])
    )
    # anything else that interpolates a per-element key keeps its jobs apart
    assert group_key(make_cfg(common + ["seed=0", "+extra=${seed}"])) != group_key(
        make_cfg(common + ["seed=1", "+extra=${seed}"])
    )
    exps = [build_experiment(c) for c in cfgs]
    together = merge(exps).run()
    start = 0
    for e in exps:
        alone = e.run()
        part = slice(start, start + e.batch_size)
        np.testing.assert_allclose(
            together.params[:, part].numpy(), alone.params.numpy(), rtol=0, atol=1e-12
        )
        np.testing.assert_allclose(together.x[:, part].numpy(), alone.x.numpy(), rtol=0, atol=1e-12)
        start += e.batch_size
    with pytest.raises(NotMergeable):
        merge([exps[0], build_experiment(make_cfg(common + ["sim.t_final=0.2"]))])


#: two groups (the critic is not per element) of two seeds each
TWO_GROUPS = [
    "critic=quadratic,polynomial",
    "seed=0,1",
    "init.state=[-1,1]",
    "sim.t_final=0.3",
    "logger=none",
    "checkpoint.every=null",
]


@pytest.mark.slow  # two sweeps through joblib's worker processes, 30-80 s
def test_groups_handed_to_joblib_write_what_the_basic_launcher_writes(tmp_path):
    """``hydra/launcher=batched_joblib``: each group one joblib job (its log under .groups/K), every job folder
    equal to the basic launcher's; summarize and the sweep report see the four jobs only."""
    basic = train(tmp_path / "basic", *TWO_GROUPS, multirun=True)
    inner = train(tmp_path / "inner", "hydra/launcher=batched_joblib", *TWO_GROUPS, multirun=True)
    assert basic.returncode == 0 and inner.returncode == 0, inner.stderr[-3000:]
    assert "the groups as jobs of JoblibLauncher" in inner.stdout + inner.stderr
    logs = sorted((tmp_path / "inner" / ".groups").glob("*/train.log"))
    assert len(logs) == 2 and all("2 jobs as one run of 2 elements" in p.read_text() for p in logs)
    jobs = _jobs(tmp_path / "basic")
    assert [p.name for p in _jobs(tmp_path / "inner")] == [p.name for p in jobs] and len(jobs) == 4
    for job in jobs:
        other = tmp_path / "inner" / job.name
        _close(*(json.loads((d / "results.json").read_text()) for d in (job, other)), job.name)
        ta, tb = read_trajectory(job), read_trajectory(other)
        assert ta.keys() == tb.keys()
        for k in ta:
            np.testing.assert_allclose(tb[k], ta[k], rtol=0, atol=1e-12, err_msg=f"{job.name}: {k}")
        assert "run in a batched group" in (other / "train.log").read_text()
    rows = collect(tmp_path / "inner")
    assert len(rows) == 4 and {r["status"] for r in rows} == {"complete"}


@pytest.mark.slow
def test_groups_handed_to_submitit_run_in_its_processes(tmp_path):
    """The SLURM path without a cluster: submitit's local executor pickles each group job to its own process."""
    proc = train(
        tmp_path,
        "hydra/launcher=batched",
        "+hydra/launcher@hydra.launcher.groups_on=submitit_local",
        *TWO_GROUPS,
        multirun=True,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "the groups as jobs of LocalLauncher" in proc.stdout + proc.stderr
    assert len(list((tmp_path / ".groups").glob("*/train.log"))) == 2
    rows = collect(tmp_path)
    assert len(rows) == 4 and {r["status"] for r in rows} == {"complete"}


def test_the_slurm_preset_hands_groups_to_submitit():
    """``hydra/launcher=batched_slurm``: the batched launcher with hydra/launcher=slurm's settings as its inner
    launcher (not run here: no cluster)."""
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(
            "config", overrides=["hydra/launcher=batched_slurm"], return_hydra_config=True
        )
    launcher = cfg.hydra.launcher
    assert launcher._target_.endswith("BatchedLauncher") and launcher._recursive_ is False
    assert (
        launcher.groups_on._target_.endswith("SlurmLauncher")
        and launcher.groups_on.cpus_per_task == 1
    )


@pytest.mark.parametrize(
    "kind, module", [("launcher", "batched_launcher"), ("sweeper", "batched_sweeper")]
)
def test_the_plugin_is_found_by_hydra_on_its_own(kind, module):
    """Hydra's own plugin scan (not the command line's registration) lists the launcher and the sweeper from the
    hydra_plugins package (the source tree's here; tests/test_wheel.py checks an installed wheel's)."""
    base = kind.capitalize()
    code = (
        f"from hydra.core.plugins import Plugins; from hydra.plugins.{kind} import {base}; "
        f"print([p.__module__ for p in Plugins.instance().discover({base})])"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert f"hydra_plugins.drcc_torch_launcher.{module}" in out.stdout, out.stderr


@pytest.mark.parametrize("launcher, compositions", [("batched", 2), ("basic", 6)])
def test_a_batched_sweep_composes_each_job_once(launcher, compositions, tmp_path, monkeypatch):
    """Under the batched launcher the default sweeper leaves the check that every job composes to the launcher,
    which composes the jobs before any runs, and a job that differs from an earlier one in values only is that
    one's config with its values (checked against Hydra's once): two compositions for three seeds, where
    Hydra's basic sweeper and launcher make two per job (without patching Hydra's loader)."""
    from hydra._internal.config_loader_impl import ConfigLoaderImpl

    from drcc_torch.workflow import cli

    composed = []
    load = ConfigLoaderImpl.load_sweep_config

    def counted(self, master_config, sweep_overrides):
        composed.append(tuple(sweep_overrides))
        return load(self, master_config, sweep_overrides)

    monkeypatch.setattr(ConfigLoaderImpl, "load_sweep_config", counted)
    monkeypatch.setattr(sys, "path", list(sys.path))
    if launcher == "basic":  # the basic launcher's jobs themselves are not what is counted
        monkeypatch.setattr(cli, "_train", lambda cfg: None)
    monkeypatch.setattr(
        sys,
        "argv",
        [
            "drcc-train",
            "-m",
            f"hydra/launcher={launcher}",
            f"hydra.sweep.dir={tmp_path}",
            "hydra/job_logging=none",
            "hydra/hydra_logging=none",
            "logger=none",
            "progress=false",
            "sim.t_final=0.1",
            "seed=0,1,2",
        ],
    )
    try:
        cli.train_main()
    except (
        SystemExit
    ):  # the basic launcher's jobs left out: the sweep's report lists them as incomplete
        assert launcher == "basic"
    assert len(composed) == compositions and len(set(composed)) == compositions // 2 + (
        launcher == "batched"
    )


@pytest.mark.parametrize(
    "jobs, full",
    [
        ([["seed=0"], ["seed=1"], ["seed=2"], ["seed=3"]], 2),
        (  # values of several types, a group chosen by every job, a list
            [
                ["critic=polynomial", "learning.alpha=1", "init.state=[-1,1]", "seed=0"],
                ["critic=polynomial", "learning.alpha=0.3", "init.state=[-2,2]", "seed=1"],
                ["critic=polynomial", "learning.alpha=3", "init.state=[[0.1,0.2]]", "seed=7"],
            ],
            2,
        ),
        (  # jobs that differ in a group: each group's first two composed in full
            [
                ["learning=least_squares", "learning.eta=1"],
                ["learning=extrapolation", "learning.eta=1"],
                ["learning=least_squares", "learning.eta=2"],
                ["learning=extrapolation", "learning.eta=2"],
            ],
            4,
        ),
        ([["+extra=1", "seed=0"], ["+extra=1", "seed=1"], ["seed=2", "+extra=1"]], 3),  # added keys
        ([["experiment=vl2010", "seed=0"], ["experiment=vl2010", "seed=null"]], 2),
    ],
)
def test_a_sweep_s_copied_job_configs_are_what_hydra_composes(jobs, full):
    """The batched launcher copies a job's config from an earlier job of the same shape
    (``hydra_plugins/drcc_torch_launcher/compose_once.py``): each is Hydra's own composition of it, every key
    and ``hydra.*`` field (the overrides, ``override_dirname``) alike."""
    from hydra._internal.config_loader_impl import ConfigLoaderImpl
    from hydra._internal.utils import create_config_search_path
    from hydra.types import RunMode
    from omegaconf import OmegaConf, open_dict

    from hydra_plugins.drcc_torch_launcher.compose_once import Composer

    loader = ConfigLoaderImpl(config_search_path=create_config_search_path(str(CONF)))
    master = loader.load_configuration(
        "config",
        overrides=["hydra/launcher=batched", "hydra.sweep.dir=/x"],
        run_mode=RunMode.MULTIRUN,
    )
    composer = Composer(loader, master)
    for k, overrides in enumerate(jobs):
        config = composer(overrides)
        assert OmegaConf.to_yaml(config) == OmegaConf.to_yaml(
            loader.load_sweep_config(master, overrides)
        ), overrides
        with open_dict(config):  # as the launcher numbers its jobs: no later job sees it
            config.hydra.job.num = k
    assert composer.enabled and composer.composed == full  # the rest copied


def test_figures_drawn_in_worker_processes_equal_those_drawn_here():
    """A group's figures are drawn in spawned workers (plots.draw_runs from PARALLEL_FROM jobs on): the same PNG
    and PDF bytes as drawing each run in this process, in the jobs' order."""
    from drcc_torch.workflow import plots

    rollout = build_experiment(
        make_cfg(
            [
                "logger=none",
                "sim.t_final=0.5",
                "batch.size=4",
                "init.state=[-1,1]",
                "ablation.frozen=false",
            ]
        )
    ).run()
    trajectories = [
        {k: v.numpy() for k, v in rollout.select(slice(b, b + 1)).trajectory().items()}
        for b in range(4)
    ]
    assert len(trajectories) >= plots.PARALLEL_FROM
    here = [plots.draw_run(t, ["a", "b", "c"]) for t in trajectories]
    there = list(plots.draw_runs(trajectories, ["a", "b", "c"]))
    assert [sorted(d) for d in there] == [sorted(d) for d in here]
    for a, b in zip(here, there):
        for name in a:
            assert a[name].png == b[name].png and a[name].png.startswith(b"\x89PNG")
            assert a[name].pdf == b[name].pdf and a[name].pdf.startswith(b"%PDF")
    assert here[0]["tracking"].png != here[1]["tracking"].png  # the runs differ, so does the order
