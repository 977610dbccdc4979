"""Progress: a bar that fits the terminal, log lines where there is none (train.log, SLURM logs), and the
run's one-line description at its start."""

from __future__ import annotations

import io
import logging
import os

import torch

from conftest import train
from drcc_torch.sim.field import Signals
from drcc_torch.workflow import progress
from drcc_torch.workflow.progress import ProgressBar


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def _signals(worst: float) -> Signals:
    error = torch.tensor([[[worst, 0.0]]], dtype=torch.float64)  # (B, N, n)
    z = torch.zeros(1)
    return Signals(z, error, z, z, z, z, None)


def test_the_bar_never_wraps_an_80_column_terminal(monkeypatch):
    monkeypatch.setattr(
        progress.shutil, "get_terminal_size", lambda fallback=(80, 24): os.terminal_size((80, 24))
    )
    out = _Terminal()
    bar = ProgressBar(12345.0, stream=out, interval=0.0)
    for k in [*range(0, 12345, 1234), 12345]:
        bar(k, float(k), (), _signals(1e-3 * (k + 1)))
    bar.close()
    frames = [f for f in out.getvalue().split("\r") if f.strip()]
    assert len(frames) == 12  # t = 0, 1234, ..., 12340 and 12345
    assert all(len(f.rstrip("\n")) == 79 for f in frames), [len(f) for f in frames]
    assert "100%" in frames[-1] and "12345.00/12345s" in frames[-1] and "ETA" in frames[-1]
    assert frames[-1].endswith("\n")


def test_log_lines_every_tenth_labelled(caplog):
    bar = ProgressBar(2.0, stream=io.StringIO(), label="seed=1 learning.alpha=0.5", start=1.0)
    with caplog.at_level(logging.INFO, logger="drcc_torch.progress"):
        for k in range(101):
            bar(k, 1.0 + k / 100, (), _signals(0.5))
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 10  # 10 %, 20 %, ... 100 % of the part from t = 1 to 2
    assert lines[0].startswith("[seed=1 learning.alpha=0.5]  10%") and "100%" in lines[-1]
    assert "ETA" in lines[0] and "5.000e-01" in lines[0]


def test_a_run_without_a_terminal_logs_progress_to_train_log(tmp_path):
    proc = train(tmp_path, "logger=none", "sim.t_final=1", "progress=true")
    assert proc.returncode == 0, proc.stderr
    log = (tmp_path / "train.log").read_text()
    assert log.count("sim-s/s") == 10 and " 100%  t = 1/1 s" in log
    # and what the run is, at its start
    assert (
        "SingleLinkArm × 3 followers (n = 2, m = 1), PaperLeader, QuadraticCritic (p = 3), NormalizedGradient"
        in log
    )
    assert f"t = 0…1 s, dt = 0.005, compile auto, float64 on cpu → {tmp_path}" in log
    assert (
        "sim.compile=auto: eager, traced (" in log
    )  # and what auto chose (the steps replayed from a trace), with its predictions
    # and nothing of the libraries writing the figures (fontTools logs every font subset at INFO)
    assert "fontTools" not in log and len(log.splitlines()) < 20, log[:2000]
