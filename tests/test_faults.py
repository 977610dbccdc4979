"""Faults and hostile run folders: interruption and resume, failed writes, refused code, sweeps that
survive a bad job, folders that are not shared by two runs."""

from __future__ import annotations

import json
import os
import pickle
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import torch

import drcc_torch
from conftest import ROOT, copy_run, make_cfg, resume_in_process, train
from drcc_torch.errors import ConfigError
from drcc_torch.workflow import io as run_io
from drcc_torch.workflow.io import RunFolderError, read_checkpoint, read_status, read_trajectory
from drcc_torch.workflow.cli import evaluate_main
from drcc_torch.workflow.lifecycle import Interrupted
from drcc_torch.workflow.train import run_training

RUN = ["logger=none", "sim.t_final=4", "checkpoint.every=0.5"]


def _cmd(out: Path, *overrides: str) -> list[str]:
    return [
        sys.executable,
        str(ROOT / "scripts" / "train.py"),
        f"hydra.run.dir={out}",
        "progress=false",
        *overrides,
    ]


def _running_at(out: Path, after: float, alive=lambda: True) -> dict | None:
    """Waits (while ``alive()``) until ``out``'s status says ``running`` at simulated time ≥ ``after``
    (a periodic checkpoint written); the status, or ``None`` if it never came."""
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and alive():
        try:
            status = json.loads((out / "status.json").read_text())
        except (OSError, ValueError):
            status = None
        if status and status["status"] == "running" and (status["t"] or 0) >= after:
            return status
        time.sleep(0.02)
    return None


def _interrupt(out: Path, signum: int, after: float) -> subprocess.CompletedProcess:
    """Starts the run, waits until a periodic checkpoint at simulated time ``after`` is written, sends
    ``signum``; returns the finished process."""
    return _interrupt_with(out, signum, after, RUN)


def _interrupt_with(
    out: Path, signum: int, after: float, overrides: list[str]
) -> subprocess.CompletedProcess:
    """:func:`_interrupt` of the run with ``overrides`` (``after`` 0: as soon as its status says running)."""
    proc = subprocess.Popen(
        _cmd(out, *overrides), cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    if _running_at(out, after, lambda: proc.poll() is None):
        proc.send_signal(signum)
    stdout, stderr = proc.communicate(timeout=300)
    return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("full") / "run"
    proc = subprocess.run(_cmd(out, *RUN), cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return out


def _same_run(a: Path, b: Path, tol: float = 1e-9) -> None:
    ra, rb = (json.loads((p / "results.json").read_text()) for p in (a, b))
    assert ra["t_final"] == rb["t_final"]
    for group in ("metrics", "metrics_frozen"):
        assert ra[group].keys() == rb[group].keys()
        for key in ra[group]:
            np.testing.assert_allclose(
                np.asarray(rb[group][key], float),
                np.asarray(ra[group][key], float),
                rtol=tol,
                atol=tol,
                err_msg=f"{group}.{key}",
            )
    for name in ra.get("metrics_baseline", {}).keys() & rb.get("metrics_baseline", {}).keys():
        for key, value in ra["metrics_baseline"][name].items():  # where both ran the baselines
            np.testing.assert_allclose(
                np.asarray(rb["metrics_baseline"][name][key], float),
                np.asarray(value, float),
                rtol=tol,
                atol=tol,
                err_msg=f"metrics_baseline.{name}.{key}",
            )
    np.testing.assert_allclose(rb["critic_params"], ra["critic_params"], rtol=tol, atol=tol)
    ta, tb = read_trajectory(a), read_trajectory(b)
    assert (np.diff(tb["t"]) > 0).all()
    for key in ta:
        np.testing.assert_allclose(tb[key], ta[key], rtol=tol, atol=tol, err_msg=key)


def test_sigint_then_resume_equals_the_uninterrupted_run(tmp_path, uninterrupted):
    """The command line: Ctrl-C at t ≥ 0.5 s, exit 130, one message with the command that continues."""
    first, resumed = tmp_path / "first", tmp_path / "resumed"
    proc = _interrupt(first, signal.SIGINT, 0.5)
    assert proc.returncode == 130, proc.stderr
    assert "Traceback" not in proc.stderr and f"resume={first}" in proc.stderr
    status = read_status(first)
    assert (
        status["status"] == "interrupted"
        and "SIGINT" in status["reason"]
        and 0.5 <= status["t"] < 4.0
    )
    proc = subprocess.run(
        _cmd(resumed, f"resume={first}", *RUN),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    assert read_status(resumed)["status"] == "complete"
    _same_run(uninterrupted, resumed)


def _signal_when(out: Path, signum: int, after: float) -> threading.Thread:
    """A thread that sends ``signum`` to this process once ``out``'s periodic checkpoint reaches ``after``."""

    def watch() -> None:
        if _running_at(out, after):
            os.kill(os.getpid(), signum)

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread


@pytest.mark.parametrize("after", [1.5, 3.0])
def test_sigterm_then_resume_equals_the_uninterrupted_run(tmp_path, uninterrupted, after):
    """SIGTERM (what SLURM sends before a kill) at two more times, the runs in this process."""
    first, resumed = tmp_path / "first", tmp_path / "resumed"
    watcher = _signal_when(first, signal.SIGTERM, after)
    with pytest.raises(Interrupted) as stop:
        run_training(make_cfg(RUN), first)
    watcher.join()
    assert stop.value.exit_code == 143
    status = read_status(first)
    assert (
        status["status"] == "interrupted"
        and "SIGTERM" in status["reason"]
        and after <= status["t"] < 4.0
    )
    run_training(make_cfg([*RUN, f"resume={first}"]), resumed)
    _same_run(uninterrupted, resumed)


def test_a_continued_run_s_baselines_equal_the_uninterrupted_run_s(tmp_path):
    """``learned_mean`` averages the learned weights over the last leader period: a run continued from a
    checkpoint (``resume=auto`` after a kill, ``resume=DIR``) takes the points recorded before it in, so its
    baselines equal the uninterrupted run's, not a mean over the continued part only."""
    run = [*RUN, "ablation.baselines=[zld,care,learned_mean]"]
    full, first = tmp_path / "full", tmp_path / "first"
    run_training(make_cfg(run), full)
    watcher = _signal_when(first, signal.SIGTERM, 2.0)
    with pytest.raises(Interrupted):
        run_training(make_cfg(run), first)
    watcher.join()
    run_training(make_cfg([*run, "resume=auto"]), first)
    assert set(json.loads((first / "results.json").read_text())["metrics_baseline"]) == {
        "zld",
        "care",
        "learned_mean",
    }
    _same_run(full, first)


def test_the_python_api_runs_the_same_lifecycle(tmp_path, uninterrupted):
    """``drcc_torch.train``: periodic checkpoints, SIGTERM, and ``resume=`` (with the folder's own overrides
    first, as the command line) as a run of ``scripts/train.py``."""
    first, resumed = tmp_path / "first", tmp_path / "resumed"
    watcher = _signal_when(first, signal.SIGTERM, 2.0)
    with pytest.raises(Interrupted) as stop:
        drcc_torch.train(RUN, first)
    watcher.join()
    assert stop.value.exit_code == 143
    status = read_status(first)
    assert (
        status["status"] == "interrupted"
        and "SIGTERM" in status["reason"]
        and 2.0 <= status["t"] < 4.0
    )
    drcc_torch.train(
        ["sim.t_final=4", f"resume={first}"], resumed
    )  # logger, checkpoint.every: the folder's
    assert read_status(resumed)["status"] == "complete"
    _same_run(uninterrupted, resumed)


def test_a_batched_group_is_checkpointed_interrupted_and_each_job_resumes(tmp_path, uninterrupted):
    """``hydra/launcher=batched``: periodic checkpoints in every job's folder while the group runs, SIGTERM stops
    it with each folder interrupted (exit 143), and a job resumed as a separate run equals its own uninterrupted
    run (``uninterrupted`` is the first job of this sweep)."""
    sweep = tmp_path / "sweep"
    cmd = [
        sys.executable,
        str(ROOT / "scripts" / "train.py"),
        "-m",
        "hydra/launcher=batched",
        f"hydra.sweep.dir={sweep}",
        "progress=false",
        *RUN,
        "init.weights=100,50",
    ]
    proc = subprocess.Popen(
        cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    job = sweep / "0_init.weights=100"
    if _running_at(job, 1.0, lambda: proc.poll() is None):
        proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 143, stderr[-3000:]
    assert "Traceback" not in stderr and "every job's folder checkpointed" in stderr
    statuses = [read_status(d) for d in sorted(sweep.iterdir()) if d.is_dir() and d.name[0] != "."]
    assert (
        len(statuses) == 2 and len({s["t"] for s in statuses}) == 1
    )  # one program: stopped at one time
    for status in statuses:
        assert (
            status["status"] == "interrupted"
            and "SIGTERM" in status["reason"]
            and 1.0 <= status["t"] < 4.0
        )
    resumed = tmp_path / "resumed"
    proc = subprocess.run(
        _cmd(resumed, f"resume={job}"), cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr
    _same_run(uninterrupted, resumed)


def test_a_killed_run_continues_in_place_from_its_periodic_checkpoint(tmp_path, uninterrupted):
    """A run killed outright (SIGKILL: no chance to write) leaves its last periodic checkpoint; the same
    command with ``resume=auto`` (a requeued cluster job) continues it in its own folder."""
    first = tmp_path / "first"
    _interrupt(first, signal.SIGKILL, 1.0)
    status = read_status(first)
    assert (
        status["status"] == "running"
        and status["reason"] == "periodic checkpoint"
        and status["t"] >= 1.0
    )
    with pytest.raises(ConfigError, match="already holds a run"):  # without resume=auto: refused
        run_training(make_cfg(RUN), first)
    proc = subprocess.run(
        _cmd(first, "resume=auto", *RUN), cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr
    assert read_status(first)["status"] == "complete"
    _same_run(uninterrupted, first)
    fresh = tmp_path / "fresh"  # resume=auto on a new folder: an ordinary run
    run_training(make_cfg(["resume=auto", "logger=none", "sim.t_final=0.2"]), fresh)
    assert read_status(fresh)["status"] == "complete"


def test_resume_auto_restarts_a_run_killed_before_its_first_checkpoint(tmp_path, uninterrupted):
    """#36 D1: a requeued job whose run was killed before it wrote a checkpoint, or before it wrote its status at
    all (status.json claimed, still empty), starts afresh in its folder; and one whose run is complete ends at
    once with status 0 and leaves the folder as it was (D9)."""
    no_checkpoint = [*RUN[:-1], "checkpoint.every=null"]
    first = tmp_path / "first"
    _interrupt_with(first, signal.SIGKILL, 0.0, no_checkpoint)
    assert read_status(first)["status"] == "running" and not (first / "checkpoint.pt").exists()
    proc = subprocess.run(
        _cmd(first, "resume=auto", *no_checkpoint),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    _same_run(uninterrupted, first)
    claimed = tmp_path / "claimed"  # killed between claiming status.json and writing it
    claimed.mkdir()
    (claimed / "status.json").write_text("")
    run_training(make_cfg(["resume=auto", *RUN]), claimed)
    _same_run(uninterrupted, claimed)
    before = (first / "results.json").stat().st_mtime_ns
    proc = subprocess.run(
        _cmd(first, "resume=auto", *no_checkpoint),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0 and "already holds a complete run" in proc.stdout, proc.stderr
    assert (first / "results.json").stat().st_mtime_ns == before


def test_a_failed_write_leaves_status_failed(tmp_path, monkeypatch):
    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(run_io.np, "savez", full_disk)
    out = tmp_path / "run"
    with pytest.raises(OSError):
        run_training(make_cfg(["logger=none", "sim.t_final=0.2", "checkpoint.every=null"]), out)
    status = read_status(out)
    assert status["status"] == "failed" and "No space left" in status["reason"]
    assert not list(out.glob("trajectory/*.npz"))  # nothing half-written under a real name
    assert not list(out.glob(".*.tmp")) and not list(out.glob("trajectory/.*.tmp"))
    from drcc_torch.workflow.summary import collect

    (out / ".hydra").mkdir()
    rows = {r["job"]: r for r in collect(tmp_path)}
    assert rows["run"]["status"] == "failed" and "No space left" in rows["run"]["reason"]


def test_results_json_is_strict_json(tmp_path):
    out = tmp_path / "run"
    run_training(make_cfg(["logger=none", "sim.t_final=0.2", "learning.alpha=1e12"]), out)
    text = (out / "results.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    data = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    assert data["diverged"] == [True]


class _Payload:
    def __init__(self, path: Path) -> None:
        self.path = path

    def __reduce__(self):
        return (os.system, (f"touch {self.path}",))


def _evaluate(run_dir: Path, capsys) -> tuple[int, str]:
    with pytest.raises(SystemExit) as done:
        evaluate_main([f"run_dir={run_dir}"])
    return done.value.code, capsys.readouterr().err


def test_a_checkpoint_that_runs_code_is_refused(tmp_path, run_folder, capsys):
    bad = copy_run(run_folder, tmp_path / "bad")
    made = tmp_path / "made_by_the_pickle"
    with open(bad / "checkpoint.pt", "wb") as f:
        pickle.dump({"config": _Payload(made)}, f)
    with pytest.raises(RunFolderError, match="checkpoint.pt"):
        read_checkpoint(bad)
    with pytest.raises(RunFolderError):
        drcc_torch.load_run(bad)
    with pytest.raises(RunFolderError, match="refused"):
        resume_in_process(bad, tmp_path / "resumed", "logger=none")
    code, err = _evaluate(bad, capsys)
    assert code == 2 and "checkpoint.pt" in err and err.count("\n") == 1
    assert not made.exists()


def test_a_foreign_target_in_a_run_folder_is_refused(tmp_path, run_folder, capsys):
    bad = copy_run(run_folder, tmp_path / "bad")
    victim = tmp_path / "victim.txt"
    hostile = [
        "excitation._target_=builtins.open",
        f"+excitation.file={victim}",
        "+excitation.mode=w",
    ]
    with open(bad / ".hydra" / "overrides.yaml", "a") as f:
        f.writelines(f"- {o}\n" for o in hostile)
    with pytest.raises(ConfigError, match=r"excitation._target_=builtins.open.*trust=\[builtins\]"):
        resume_in_process(bad, tmp_path / "resumed", "logger=none")
    code, err = _evaluate(bad, capsys)
    assert code == 2 and "builtins.open" in err
    # in the checkpoint's own config, for load_run
    ckpt = torch.load(bad / "checkpoint.pt", weights_only=True)
    ckpt["config"]["excitation"] = {"_target_": "builtins.open", "file": str(victim), "mode": "w"}
    torch.save(ckpt, bad / "checkpoint.pt")
    with pytest.raises(ConfigError, match="builtins.open"):
        drcc_torch.load_run(bad)
    assert not victim.exists()
    # a folder may not reach Hydra itself either (the command line, where Hydra would run it)
    with open(bad / ".hydra" / "overrides.yaml", "a") as f:
        f.write("- +hydra.callbacks.x._target_=os.getcwd\n")
    proc = train(tmp_path / "resumed2", f"resume={bad}", "logger=none")
    assert (
        proc.returncode == 2 and "hydra.callbacks" in proc.stderr and "Traceback" not in proc.stderr
    )


def test_a_sweep_with_an_invalid_job_runs_the_valid_one(tmp_path):
    proc = train(tmp_path, "learning.alpha=-1,1", "logger=none", "sim.t_final=0.2", multirun=True)
    assert proc.returncode == 1, proc.stderr
    jobs = {p.name: p for p in tmp_path.iterdir() if p.is_dir()}
    good, bad = jobs["1_learning.alpha=1"], jobs["0_learning.alpha=-1"]
    assert read_status(good)["status"] == "complete" and (good / "results.json").is_file()
    status = read_status(bad)
    assert status["status"] == "failed" and "learning.alpha" in status["reason"]
    assert "learning.alpha=-1" in proc.stderr and "did not complete" in proc.stderr


def test_two_runs_started_at_once_get_two_folders(tmp_path):
    cmd = [
        sys.executable,
        str(ROOT / "scripts" / "train.py"),
        "progress=false",
        "logger=none",
        "sim.t_final=0.2",
    ]
    procs = [
        subprocess.Popen(
            cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        for _ in range(2)
    ]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    folders = sorted(p.parent for p in (tmp_path / "outputs").rglob("results.json"))
    assert len(folders) == 2


def test_a_folder_that_holds_a_run_is_refused(tmp_path, run_folder):
    taken = copy_run(run_folder, tmp_path / "taken")
    before = (taken / "results.json").read_text()
    with pytest.raises(ConfigError, match="already holds a run.*overwrite=true"):
        run_training(make_cfg(["logger=none", "sim.t_final=0.2", "seed=3"]), taken)
    assert (taken / "results.json").read_text() == before
    run_training(
        make_cfg(["logger=none", "sim.t_final=0.2", "overwrite=true", "learning.alpha=3"]), taken
    )
    assert (taken / "results.json").read_text() != before


def test_a_refused_run_leaves_the_folder_s_hydra_files_alone(tmp_path, run_folder):
    """#36 D2: Hydra writes ``.hydra/`` before the run claims its folder; a run refused because the folder holds
    another is refused before that, so the other run still resumes."""
    taken = copy_run(run_folder, tmp_path / "taken")
    saved = {p.name: p.read_text() for p in (taken / ".hydra").iterdir()}
    proc = train(taken, "logger=none", "sim.t_final=0.2", "seed=3", "learning.alpha=7")
    assert (
        proc.returncode == 2
        and "already holds a run" in proc.stderr
        and proc.stderr.count("\n") == 1
    )
    assert {p.name: p.read_text() for p in (taken / ".hydra").iterdir()} == saved
    proc = train(tmp_path / "longer", f"resume={taken}", "logger=none", "sim.t_final=0.4")
    assert proc.returncode == 0, proc.stderr


def test_resume_into_a_mixed_folder_is_refused_naming_the_keys(tmp_path, run_folder):
    mixed = copy_run(run_folder, tmp_path / "mixed")
    config = (mixed / ".hydra" / "config.yaml").read_text()
    assert "alpha: " in config
    import yaml

    data = yaml.safe_load(config)
    data["learning"]["alpha"] = 7.0  # the other run's settings, its checkpoint never written
    (mixed / ".hydra" / "config.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match="mixes two runs.*learning.alpha"):
        resume_in_process(mixed, tmp_path / "resumed", "logger=none", "sim.t_final=0.4")


def test_a_preempted_submitit_job_is_requeued_and_continues(tmp_path, uninterrupted):
    """submitit_local: SIGUSR2 (SLURM's preemption signal for submitit) at t ≥ 1 s; the run writes its
    checkpoint, submitit requeues the job, and ``resume=auto`` continues it to the uninterrupted numbers."""
    sweep = tmp_path / "sweep"
    cmd = [
        sys.executable,
        str(ROOT / "scripts" / "train.py"),
        "-m",
        "hydra/launcher=submitit_local",
        f"hydra.sweep.dir={sweep}",
        "progress=false",
        "resume=auto",
        *RUN,
    ]
    proc = subprocess.Popen(
        cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    job = sweep / "0"  # no key swept: the job number alone
    status = _running_at(job, 1.0, lambda: proc.poll() is None)
    sent = status is not None
    if sent:
        os.kill(status["pid"], signal.SIGUSR2)
    stdout, stderr = proc.communicate(timeout=300)
    assert sent and proc.returncode == 0, stderr
    logs = "".join(p.read_text() for p in sweep.rglob("*_log.err"))
    assert "interrupted by SIGUSR2" in logs and "preempted" in logs
    assert read_status(job)["status"] == "complete"
    _same_run(uninterrupted, job)


def test_a_second_run_into_a_held_folder_is_refused_at_once(tmp_path):
    """While a process holds a run folder (here: this test, as a first ``resume=auto`` of a requeued job
    would), a second run into it, ``resume=auto`` included, stops at once in one line with status 2 and writes
    nothing; once the holder is gone the folder is free again."""
    from drcc_torch.workflow.lifecycle import held

    run = tmp_path / "run"
    with held(run):
        began = time.perf_counter()
        proc = train(run, "sim.t_final=0.05", "resume=auto", "ablation.baselines=[]")
        assert proc.returncode == 2, proc.stderr[-2000:]
        assert "in use by another run" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
        assert sorted(p.name for p in run.iterdir()) == [".lock"]
    assert time.perf_counter() - began < 60
    proc = train(run, "sim.t_final=0.05", "resume=auto")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (run / "results.json").is_file()


def test_a_held_folder_loses_the_temporary_files_a_killed_writer_left(tmp_path):
    """A kill during an atomic write leaves ``.NAME.XXXXXXXX.tmp`` behind (hundreds of MB for a large
    trajectory); the next run that holds the folder removes them, and nothing else."""
    from drcc_torch.workflow.lifecycle import held

    run = tmp_path / "run"
    (run / "figures").mkdir(parents=True)
    (run / "trajectory").mkdir()
    left = [
        run / ".results.json.k2j4x9q1.tmp",
        run / "figures" / ".fig2.png.a8sd7f6g.tmp",
        run / "trajectory" / ".000003.npz.p0q9r8s7.tmp",
    ]
    for path in left:
        path.write_bytes(b"\0" * 1024)
    (run / "notes.tmp").write_text("mine")
    with held(run):
        assert not any(p.exists() for p in left)
    assert (run / "notes.tmp").read_text() == "mine"


def test_figures_a_full_disk_refuses_leave_the_run_complete(tmp_path, monkeypatch, capsys):
    """The figures are written last: a disk that refuses them (ENOSPC) leaves a warning and a run whose
    status is ``complete`` with the reason, resumable as complete (D13), not ``failed``."""
    import errno

    from drcc_torch.workflow import draw
    from drcc_torch.workflow import train as train_module
    from drcc_torch.workflow.io import read_status

    def full(path, write):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(draw, "write_atomic", full)
    train_module.run_training(
        make_cfg(["logger=none", "sim.t_final=0.1", "checkpoint.every=null"]), tmp_path
    )
    status = read_status(tmp_path)
    assert status["status"] == "complete" and "figures not written" in status["reason"]
    assert (tmp_path / "results.json").is_file() and (tmp_path / "checkpoint.pt").is_file()
    assert "No space left on device" in capsys.readouterr().err


@pytest.mark.slow
def test_sigterm_during_a_cold_compile_exits_within_seconds_and_resumes(tmp_path):
    """SLURM's grace between SIGTERM and SIGKILL is 30 s by default; a cold compile takes longer. A SIGTERM
    while the first segment compiles ends the run within seconds, ``interrupted`` at t = 0, and ``resume=auto``
    then finishes it as the uninterrupted run."""
    env = {**os.environ, "TORCHINDUCTOR_CACHE_DIR": str(tmp_path / "cold")}
    run = ["logger=none", "sim.t_final=1", "sim.compile=true", "batch.size=4", "init.state=[-1,1]"]
    out = tmp_path / "run"
    proc = subprocess.Popen(
        _cmd(out, *run),
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert _running_at(out, 0.0, lambda: proc.poll() is None) is not None
    time.sleep(3.0)  # well inside the compilation (tens of seconds cold)
    sent = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=300)
    took = time.monotonic() - sent
    status = read_status(out)
    assert proc.returncode == 128 + signal.SIGTERM, stderr[-2000:]
    assert took < 5.0, f"{took:.1f} s from SIGTERM to exit"
    assert status["status"] == "interrupted" and status["t"] == 0.0, status
    done = subprocess.run(
        _cmd(out, *run, "resume=auto"), cwd=ROOT, env=env, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr[-2000:]
    full = tmp_path / "full"
    ran = subprocess.run(_cmd(full, *run), cwd=ROOT, env=env, capture_output=True, text=True)
    assert ran.returncode == 0, ran.stderr[-2000:]
    _same_run(full, out)


def test_a_sweep_into_folders_that_hold_runs_is_refused_before_hydra_writes(tmp_path):
    """Under Hydra's own launchers Hydra writes each job's ``.hydra/`` before the job runs: a sweep repeated into
    the same ``hydra.sweep.dir`` would overwrite the first sweep's job configs and leave those runs unresumable.
    The sweeper refuses it first, in one line (exit 2), and leaves the folders as they were; ``overwrite=true``
    runs it."""
    sweep = [
        sys.executable,
        str(ROOT / "scripts" / "train.py"),
        "-m",
        f"hydra.sweep.dir={tmp_path}",
        "hydra/launcher=basic",
        "seed=0,1",
        "sim.t_final=0.2",
        "logger=none",
        "progress=false",
        "figures=false",
    ]
    first = subprocess.run(sweep, cwd=ROOT, capture_output=True, text=True)
    assert first.returncode == 0, first.stderr[-2000:]
    jobs = sorted(p for p in tmp_path.iterdir() if p.is_dir())
    assert len(jobs) == 2
    before = {p: p.read_bytes() for job in jobs for p in (job / ".hydra").iterdir()}
    again = subprocess.run(sweep, cwd=ROOT, capture_output=True, text=True)
    assert again.returncode == 2 and "Traceback" not in again.stderr
    assert (
        again.stderr.strip()
        .splitlines()[-1]
        .startswith("error: invalid config: hydra.sweep.dir: job 0: ")
    ), again.stderr
    assert {p: p.read_bytes() for p in before} == before
    forced = subprocess.run([*sweep, "overwrite=true"], cwd=ROOT, capture_output=True, text=True)
    assert forced.returncode == 0, forced.stderr[-2000:]
