"""Research workflow: multirun with TensorBoard and hparams, summarize, load_run, resume, determinism,
divergence handling and frozen evaluation."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pytest
import torch
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

import drcc_torch
from conftest import ROOT, train
from drcc_torch.workflow.io import read_trajectory

SHORT = ["sim.t_final=1", "init.state=[-1,1]"]


@pytest.fixture(scope="module")
def joblib_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    proc = train(
        out, "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", "seed=0,1", *SHORT, multirun=True
    )
    assert proc.returncode == 0, proc.stderr
    return out


def _jobs(sweep):
    return sorted(p.parent for p in sweep.rglob("results.json"))


def test_joblib_multirun_writes_runs_with_tensorboard_and_hparams(joblib_sweep):
    jobs = _jobs(joblib_sweep)
    assert [j.name for j in jobs] == ["0_seed=0", "1_seed=1"]  # the number and the swept key
    finals = []
    for job in jobs:
        res = json.loads((job / "results.json").read_text())
        finals.append(res["critic_params"])
        ea = EventAccumulator(str(job))
        ea.Reload()
        tags = ea.Tags()["scalars"]
        assert {
            "consensus/agent1",
            "consensus/agent3",
            "critic/agent1/E1^2",
            "critic/agent3/E1E2",
            "hjb/agent2",
        } <= set(tags)
        steps = [e.step for e in ea.Scalars("consensus/agent1")]
        # simulated milliseconds: every 5th recorded point (logger.every) of sim.log_every = 10 steps of 5 ms
        assert steps == [0, 250, 500, 750, 1000]
        w_last = ea.Scalars("critic/agent2/E2^2")[-1].value
        assert w_last == pytest.approx(res["critic_params"][0][1][1], rel=1e-6)
        hparams = ea.PluginTagToContent("hparams")
        assert "_hparams_/experiment" in hparams
        start = hparams["_hparams_/session_start_info"]
        assert (
            b"seed" in start and b"progress" not in start
        )  # progress=false changes no number: not a hyperparameter
        final = ea.Scalars("final/tracking_error_final")[-1]
        assert final.value == pytest.approx(
            np.mean(res["metrics"]["tracking_error_final"]), rel=1e-6
        )
        assert final.step == 1000  # at the run's last step, not at 0
        # figures=auto leaves a multirun's job figures to the sweep's summary and drcc-plot
        assert not (job / "figures").exists() and "figures/tracking" not in ea.Tags()["images"]
        assert f"drcc-plot {job} draws them" in (job / "train.log").read_text()
    assert finals[0] != finals[1]  # the seeds drew different initial states


def test_drcc_plot_draws_a_job_folder_and_its_tensorboard_images(joblib_sweep, tmp_path):
    import shutil

    job = tmp_path / "job"
    shutil.copytree(_jobs(joblib_sweep)[0], job)
    proc = subprocess.run(
        [sys.executable, "-m", "drcc_torch.workflow.plot_command", str(job), "--width", "3.5"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    assert f"{job}/figures: 5 figures" in proc.stdout
    pngs = sorted(f.stem for f in (job / "figures").glob("*.png"))
    assert pngs == sorted(f.stem for f in (job / "figures").glob("*.pdf"))
    assert pngs == [
        "consensus_errors",
        "control_inputs",
        "critic_weights",
        "tracking",
        "tracking_error_uncertainty",
    ]
    from PIL import Image

    assert Image.open(job / "figures" / "tracking.png").size[0] == 700  # 3.5 in at 200 dpi
    ea = EventAccumulator(str(job))
    ea.Reload()
    image = ea.Images("figures/tracking")[-1]  # the folder's PNG, encoded once, at the run's end
    assert image.step == 1000
    assert image.encoded_image_string == (job / "figures" / "tracking.png").read_bytes()
    assert ea.Scalars("tracking/agent1")  # the run's own events are still read beside them
    # a sweep's folder (a copy: the fixture's jobs stay without figures): every job's, in the jobs' order
    sweep = tmp_path / "sweep"
    shutil.copytree(joblib_sweep, sweep)
    proc = subprocess.run(
        [sys.executable, "-m", "drcc_torch.workflow.plot_command", str(sweep)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    assert [line.split("/figures:")[0] for line in proc.stdout.splitlines()] == [
        str(j) for j in _jobs(sweep)
    ]
    assert all(len(list((j / "figures").glob("*.png"))) == 5 for j in _jobs(sweep))
    missing = subprocess.run(
        [sys.executable, "-m", "drcc_torch.workflow.plot_command", str(tmp_path / "nothing")],
        capture_output=True,
        text=True,
    )
    assert missing.returncode == 1 and missing.stderr.count("\n") == 1, missing.stderr


def test_runs_with_different_dt_share_the_tensorboard_time_axis(tmp_path):
    from drcc_torch.workflow.train import run_training
    from conftest import make_cfg

    axes = {}
    for dt in (0.005, 0.01):
        out = tmp_path / f"dt{dt}"
        run_training(make_cfg(["sim.t_final=1", f"sim.dt={dt}", "checkpoint.every=null"]), out)
        ea = EventAccumulator(str(out))
        ea.Reload()
        axes[dt] = [e.step for e in ea.Scalars("tracking/agent1")]
    assert axes[0.005] == [0, 250, 500, 750, 1000] and axes[0.01] == [
        0,
        500,
        1000,
    ]  # one axis: milliseconds


def test_summarize_writes_one_row_per_job(joblib_sweep):
    proc = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "summarize.py"), str(joblib_sweep)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    with (joblib_sweep / "summary.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2
    assert sorted(r["overrides"] for r in rows) == [
        "seed=0 sim.t_final=1 init.state=[-1,1]",
        "seed=1 sim.t_final=1 init.state=[-1,1]",
    ]
    for row, job in zip(sorted(rows, key=lambda r: r["job"]), _jobs(joblib_sweep)):
        res = json.loads((job / "results.json").read_text())
        assert float(row["tracking_error_final"]) == pytest.approx(
            np.mean(res["metrics"]["tracking_error_final"])
        )
        assert row["diverged"] == "0"
    assert "seed=0" in proc.stdout and "seed=1" in proc.stdout
    report = (joblib_sweep / "summary.md").read_text()  # the tables and the comparison figures
    for row in rows:
        assert f"| {row['overrides']} | {float(row['tracking_error_final']):.4e} |" in report
    for name in ("summary_tracking", "summary_vs_seed"):
        assert f"]({name}.png)" in report and (joblib_sweep / f"{name}.pdf").is_file()


def test_the_sweep_reports_overlay_is_each_jobs_worst_tracking_error(joblib_sweep):
    from drcc_torch.workflow.io import read_trajectory
    from drcc_torch.workflow.sweep_report import tracking_overlay, worst_tracking_error

    curves = {job.name: worst_tracking_error(read_trajectory(job)) for job in _jobs(joblib_sweep)}
    lines = tracking_overlay(curves).axes[0].get_lines()
    assert [line.get_label() for line in lines] == list(curves)
    for job, line in zip(_jobs(joblib_sweep), lines):
        traj = read_trajectory(job)  # by hand: max over followers of ‖x_i − x0‖, B = 1
        expected = np.sqrt(((traj["x"][:, 0] - traj["x0"][:, 0, None, :]) ** 2).sum(-1)).max(-1)
        np.testing.assert_allclose(line.get_ydata(), expected, rtol=1e-12)
        np.testing.assert_array_equal(line.get_xdata(), traj["t"])


@pytest.mark.slow
def test_submitit_local_sweep_completes(tmp_path):
    proc = train(tmp_path, "hydra/launcher=submitit_local", "seed=0,1", *SHORT, multirun=True)
    assert proc.returncode == 0, proc.stderr
    assert len(_jobs(tmp_path)) == 2


def test_load_run_value_matches_results_params(paper_run):
    out, _ = paper_run
    run = drcc_torch.load_run(out)
    res = json.loads((out / "results.json").read_text())
    E = torch.randn(5, 7, 2, dtype=torch.float64)
    for agent in range(3):
        w = torch.tensor(res["critic_params"][0][agent], dtype=torch.float64)
        expected = (
            w[0] * E[..., 0] ** 2 + w[1] * E[..., 1] ** 2 + w[2] * E[..., 0] * E[..., 1]
        )  # [E1², E2², E1E2]
        torch.testing.assert_close(run.value(E, agent=agent), expected, rtol=1e-12, atol=1e-12)
    # the learned policy (21) for follower 1: u = −(d+c)/2 R⁻¹ Gᵀ ∇V, with d+c = 1.2, R = 0.01, G = [0, 0.1]
    x = torch.randn(4, 2, dtype=torch.float64)
    w = torch.tensor(res["critic_params"][0][0], dtype=torch.float64)
    dv2 = 2 * w[1] * E[0, :4, 1] + w[2] * E[0, :4, 0]
    torch.testing.assert_close(run.control(E[0, :4], x, agent=0)[..., 0], -0.6 * 100 * 0.1 * dv2)


def test_compose_run_equals_command_line(tmp_path):
    args = ["sim.t_final=3", "batch.size=2", "init.state=[-1,1]"]
    assert train(tmp_path, *args, "logger=none").returncode == 0
    res = json.loads((tmp_path / "results.json").read_text())
    r = drcc_torch.compose(args).run()  # the same run through the Python API
    np.testing.assert_allclose(r.final_params.numpy(), res["critic_params"], rtol=0, atol=1e-12)
    for key, value in res["metrics"].items():
        np.testing.assert_allclose(
            r.metrics[key].numpy(), np.asarray(value, dtype=float), rtol=0, atol=1e-12, err_msg=key
        )  # null: nan


@pytest.mark.slow  # tests/test_faults.py resumes interrupted runs to the same numbers in the default suite
def test_resume_equals_uninterrupted_run(tmp_path):
    full, first, resumed = tmp_path / "full", tmp_path / "first", tmp_path / "resumed"
    common = [
        "experiment=vl2010",
        "sim.dt=0.02",
        "logger=none",
        "metrics.settle_time=1",
    ]  # settles in the first part
    assert train(full, *common, "sim.t_final=6").returncode == 0
    assert train(first, *common, "sim.t_final=2.5").returncode == 0
    proc = train(resumed, f"resume={first}", "sim.t_final=6")
    assert proc.returncode == 0, proc.stderr
    a = json.loads((full / "results.json").read_text())
    b = json.loads((resumed / "results.json").read_text())
    np.testing.assert_allclose(b["critic_params"], a["critic_params"], rtol=0, atol=1e-9)
    for key, value in a["metrics"].items():
        np.testing.assert_allclose(b["metrics"][key], value, rtol=0, atol=1e-9, err_msg=key)
    assert set(b["metrics_frozen"]) == set(
        a["metrics_frozen"]
    )  # the frozen-critic ablation continued too
    for key, value in a["metrics_frozen"].items():
        np.testing.assert_allclose(b["metrics_frozen"][key], value, rtol=0, atol=1e-9, err_msg=key)
    ta, tb = read_trajectory(full), read_trajectory(resumed)
    np.testing.assert_allclose(tb["t"], ta["t"], atol=1e-12)
    np.testing.assert_allclose(tb["x"], ta["x"], atol=1e-9)


def test_same_seed_same_results():
    """The same seed draws the same initial states and gives the same run, bit for bit; another seed another run
    (through the Python API: test_compose_run_equals_command_line holds the command line to it)."""
    args = ["sim.t_final=1", "batch.size=4", "init.state=[-1,1]", "logger=none"]
    a, b, c = (drcc_torch.compose([*args, f"seed={seed}"]) for seed in (7, 7, 8))
    torch.testing.assert_close(a.x_init, b.x_init, rtol=0, atol=0)
    ra, rb = a.run(), b.run()
    torch.testing.assert_close(ra.final_params, rb.final_params, rtol=0, atol=0)
    for key in ra.metrics:
        torch.testing.assert_close(
            ra.metrics[key], rb.metrics[key], rtol=0, atol=0, equal_nan=True, msg=key
        )
    assert not torch.equal(c.x_init, a.x_init)
    assert not torch.equal(c.run().final_params, ra.final_params)


def test_huge_alpha_diverges_flagged_and_run_completes(tmp_path):
    proc = train(
        tmp_path, "sim.t_final=2", "learning.alpha=1e6", "batch.size=2", "init.state=[-1,1]"
    )
    assert proc.returncode == 0, proc.stderr
    res = json.loads((tmp_path / "results.json").read_text())
    assert res["diverged"] == [True, True]
    assert all(t is not None and 0 < t <= 2 for t in res["diverged_at"])
    assert "WARNING: batch elements [0, 1] diverged" in proc.stderr
    for name in ("trajectory/000000.npz", "checkpoint.pt", "figures/tracking.png"):
        assert (tmp_path / name).exists(), name
    assert list(tmp_path.glob("events.out.tfevents.*"))


def test_evaluate_paper_run_batch_256(paper_run):
    out, _ = paper_run
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "scripts" / "evaluate.py"),
            f"run_dir={out}",
            "batch.size=256",
            "init.state=[-1,1]",
            "sim.t_final=10",
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    assert "on 256 elements x 3 followers" in proc.stdout
    ev = json.loads((out / "evaluation.json").read_text())["statistics"]
    for key in ("tracking_error_final", "iae", "control_energy"):
        s = ev[key]
        assert 0 <= s["mean"] <= s["p95"] <= s["max"]
        assert f"{s['mean']:12.4e}" in proc.stdout
    assert ev["diverged"] == {"count": 0, "of": 256}
    assert ev["tracking_error_final"]["max"] < 0.5


def test_a_seed_sweep_over_fixed_initial_states_warns(tmp_path):
    """The paper experiment's initial states are fixed and B = 1: seed draws nothing (the joblib sweep above,
    over random states, does not warn)."""
    proc = train(tmp_path, "seed=0,1", "sim.t_final=0.1", "logger=none", multirun=True)
    assert proc.returncode == 0, proc.stderr
    assert "warning: seed changed nothing" in proc.stderr
    proc = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "summarize.py"), str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0 and "warning: seed changed nothing" in proc.stderr


def test_a_seed_sweep_over_random_states_does_not_warn(joblib_sweep):
    proc = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "summarize.py"), str(joblib_sweep)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0 and "changed nothing" not in proc.stderr


def test_custom_scalars_put_every_follower_of_a_quantity_in_one_chart(tmp_path):
    """The CUSTOM SCALARS layout read back from the event file: its charts' tag patterns match exactly the
    logged tags of their quantity, every follower's (B = 1 plain tags; B > 1 the batch means)."""
    import re

    from tensorboard.plugins.custom_scalar import layout_pb2
    from drcc_torch.workflow.train import run_training
    from conftest import make_cfg

    for batch in (1, 3):
        out = tmp_path / f"b{batch}"
        run_training(
            make_cfg(
                [
                    "sim.t_final=0.2",
                    f"batch.size={batch}",
                    "init.state=[-1,1]",
                    "checkpoint.every=null",
                ]
            ),
            out,
        )
        ea = EventAccumulator(str(out), size_guidance={"tensors": 0})
        ea.Reload()
        layout = layout_pb2.Layout.FromString(
            ea.Tensors("custom_scalars__config__")[0].tensor_proto.string_val[0]
        )
        charts = {c.title: list(c.multiline.tag) for cat in layout.category for c in cat.chart}
        tags = ea.Tags()["scalars"]

        def matched(title):
            return sorted(t for t in tags if any(re.search(p, t) for p in charts[title]))

        tail = "" if batch == 1 else "/mean"
        assert matched("tracking error ‖x_i − x_0‖") == [
            f"tracking/agent{i}{tail}" for i in (1, 2, 3)
        ]
        assert matched("HJB residual e_i (22)") == [f"hjb/agent{i}{tail}" for i in (1, 2, 3)]
        assert matched("critic weight E1^2") == [f"critic/agent{i}/E1^2{tail}" for i in (1, 2, 3)]
        # four quantities, the three weights of the quadratic basis, and the comparison with the frozen critic
        assert len(charts) == 4 + 3 + 1
        compare = charts["worst tracking error max_i ‖x_i − x_0‖ (batch mean)"]
        assert matched("worst tracking error max_i ‖x_i − x_0‖ (batch mean)") == [
            "compare/tracking/frozen_initial",
            "compare/tracking/learned",
        ], compare
        res = json.loads((out / "results.json").read_text())
        for name, key in (("learned", "metrics"), ("frozen_initial", "metrics_frozen")):
            final = np.array(res[key]["tracking_error_final"]).max(1).mean()
            events = ea.Scalars(f"compare/tracking/{name}")
            last = events[-1]
            assert last.step == 200 and last.value == pytest.approx(final, rel=1e-6)
            # at the points the run's own scalars are at (every logger.every-th and the last)
            assert [e.step for e in events] == [
                e.step for e in ea.Scalars("tracking/agent1" + tail)
            ]
        described = ea.SummaryMetadata("tracking/agent1" + tail).summary_description
        assert "‖x_i − x_0‖" in described and "step = simulated time in milliseconds" in described


@pytest.mark.parametrize(
    "figures, agents, drawn",
    [("auto", 3, True), ("false", 3, False), ("auto", 65, False), ("true", 65, True)],
)
def test_figures_are_drawn_as_the_figures_setting_says(tmp_path, figures, agents, drawn, capsys):
    """``figures=auto`` draws a run's figures up to 64 followers (thousands take minutes and gigabytes), and
    says so where it does not; ``true`` and ``false`` as they say. The results are written either way."""
    from conftest import make_cfg
    from drcc_torch.workflow.train import run_training

    topology = (
        []
        if agents == 3
        else ["topology=ring", f"topology.num_agents={agents}", "init.state=[-1,1]"]
    )
    run_training(
        make_cfg(["logger=none", "sim.t_final=0.05", f"figures={figures}", *topology]), tmp_path
    )
    assert (tmp_path / "results.json").is_file()
    assert (tmp_path / "figures").is_dir() is drawn
    assert ("figures not drawn" in capsys.readouterr().err) is (figures == "auto" and not drawn)


def test_a_single_run_can_draw_its_figures_after_it_returned(tmp_path):
    """plots.background=true: the command returns once results.json is written; the figures follow, drawn by a
    process of their own, the same files and TensorBoard images the run would have drawn itself."""
    from drcc_torch.workflow.draw import DRAWING, wait_for_figures

    later, now = tmp_path / "later", tmp_path / "now"
    short = [
        "sim.t_final=1",
        "checkpoint.every=null",
        "init.state=[[1.0,0.5],[0.2,-0.3],[-0.4,0.1]]",
    ]
    proc = train(later, "plots.background=true", *short)
    assert proc.returncode == 0, proc.stderr
    assert (later / "results.json").is_file()
    assert wait_for_figures(later, timeout=120)
    assert not (later / "figures" / DRAWING).exists()
    assert not (later / "figures" / "drawing.log").exists()  # it had nothing to say
    proc = train(now, "plots.background=false", *short)
    assert proc.returncode == 0, proc.stderr
    names = sorted(f.name for f in (now / "figures").iterdir())
    assert sorted(f.name for f in (later / "figures").iterdir()) == names and len(names) == 10
    for name in names:  # the same figures, byte for byte (PDFs carry no creation date)
        assert (later / "figures" / name).read_bytes() == (now / "figures" / name).read_bytes(), (
            name
        )
    ea = EventAccumulator(str(later))
    ea.Reload()
    image = ea.Images("figures/tracking")[-1]
    assert image.step == 1000
    assert image.encoded_image_string == (later / "figures" / "tracking.png").read_bytes()
    assert ea.Scalars("final/tracking_error_final")  # the run's own last events beside them


def test_waiting_for_figures_ends_where_their_process_died(tmp_path):
    import os

    from drcc_torch.workflow.draw import DRAWING, wait_for_figures

    (tmp_path / "figures").mkdir()
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    (tmp_path / "figures" / DRAWING).write_text(str(child.pid))  # a pid that ended
    assert wait_for_figures(tmp_path, timeout=30) is False
    (tmp_path / "figures" / DRAWING).write_text(str(os.getpid()))  # alive: waits for the timeout
    assert wait_for_figures(tmp_path, timeout=0.2) is False
    (tmp_path / "figures" / DRAWING).unlink()
    assert wait_for_figures(tmp_path, timeout=0.2) is True
