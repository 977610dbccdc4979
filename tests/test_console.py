"""What a multirun prints (#38 item 3): each job's table, notes and progress go to its train.log, and the
console holds the sweep's own lines, ending with the summary — a few dozen lines for any number of jobs."""

from __future__ import annotations

import subprocess
import sys

from conftest import ROOT

RUN = ["logger=none", "figures=false", "sim.t_final=0.5", "'init.state=[-1,1]'"]


def _sweep(tmp_path, *overrides: str) -> tuple[str, str]:
    cmd = " ".join(
        [sys.executable, str(ROOT / "scripts" / "train.py"), "-m", f"hydra.sweep.dir={tmp_path}"]
        + [*RUN, *overrides]
    )
    proc = subprocess.run(cmd, shell=True, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout + proc.stderr, proc.stdout


def test_a_batched_sweep_of_24_jobs_prints_a_screen_and_ends_with_its_summary(tmp_path):
    console, stdout = _sweep(
        tmp_path / "s", "hydra/launcher=batched", "'seed=range(0,12)'", "learning.alpha=0.3,1"
    )
    lines = console.strip().splitlines()
    assert len(lines) <= 40, "\n".join(lines)
    assert "agent  learned weights" not in console  # the jobs' tables: in their train.log
    assert "job folders written: 24/24" in console
    tail = stdout.strip().splitlines()
    start = next(i for i, line in enumerate(tail) if line.startswith("sweep "))
    assert tail[start].endswith("24 of 24 jobs complete")
    # 24 jobs over 12 seeds and 2 rates: the table groups over the seeds, one row per rate
    assert "mean ± std over the seeds" in tail[start + 1]
    rows = [line for line in tail[start + 2 :] if line[:4] in ("0.3 ", "1   ")]
    assert len(rows) == 2 and all(" 12 " in row for row in rows)
    log = (tmp_path / "s" / "0_seed=0_learning.alpha=0.3" / "train.log").read_text()
    assert "agent  learned weights" in log and "steps in" in log and "100%" not in log


def test_the_basic_launcher_s_jobs_keep_their_reports_in_their_logs(tmp_path):
    console, stdout = _sweep(tmp_path / "s", "seed=0,1")
    assert "agent  learned weights" not in console and "sim.compile=auto" not in console
    tail = stdout.strip().splitlines()
    assert tail[-5].endswith("2 of 2 jobs complete") and tail[-2].startswith(
        "seed=0 "
    )  # the swept key only
    for job in ("0_seed=0", "1_seed=1"):
        log = (tmp_path / "s" / job / "train.log").read_text()
        assert "agent  learned weights" in log and "sim.compile=auto" in log and "100%" in log
    # Hydra's "#N : overrides" line per job stays off the console (conf/config.yaml's console filter); its
    # "Launching 2 jobs locally" stays
    assert "Launching 2 jobs locally" in console
    assert not [line for line in console.splitlines() if "] - \t#" in line or " : seed=" in line], (
        console
    )


def test_the_console_filter_drops_the_launchers_job_lines_only():
    import logging

    from drcc_torch.workflow.console import NoJobLines

    def record(name: str, msg: str) -> logging.LogRecord:
        return logging.LogRecord(name, logging.INFO, __file__, 0, msg, None, None)

    keep = NoJobLines().filter
    assert not keep(record("hydra._internal.core_plugins.basic_launcher", "\t#3 : seed=3"))
    assert not keep(record("hydra_plugins.hydra_joblib_launcher._core", "\t#0 : seed=0 x=1"))
    assert keep(record("hydra._internal.core_plugins.basic_launcher", "Launching 4 jobs locally"))
    assert keep(record("drcc_torch.train", "\t#1 : not a launcher's"))
    assert keep(
        record("hydra_plugins.drcc_torch_launcher.batched_launcher", "\t#0 … #63 : 64 jobs")
    )


def test_only_a_multirun_job_keeps_its_report_off_the_console(capsys):
    """The job's context is set by the task function (``multirun_job``), not read from Hydra's global
    config, which outlives a multirun in a process that goes on: outside a job, a report is printed."""
    from drcc_torch.workflow.console import in_multirun, multirun_job, report

    assert not in_multirun()
    report("a single run's table")
    with multirun_job(True):
        assert in_multirun()
        report("a job's table")  # to the job's log files: none here
    assert not in_multirun()
    assert capsys.readouterr().out == "a single run's table\n"
