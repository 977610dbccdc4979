"""What ``scripts/train.py`` does with a composed config: build, run, write, report, exit cleanly on bad input."""

from __future__ import annotations

import sys
from pathlib import Path

from omegaconf import DictConfig

from drcc_torch.config import apply_runtime, build_experiment
from drcc_torch.errors import ConfigError
from drcc_torch.io import write_run
from drcc_torch.progress import ProgressBar
from drcc_torch.report import summary_table

__all__ = ["run_training", "fail"]


def fail(error: ConfigError) -> None:
    """Prints a one-line error naming the key and exits with status 2 (no traceback)."""
    print(f"error: invalid config: {error}", file=sys.stderr)
    sys.exit(2)


def run_training(cfg: DictConfig, out_dir: Path) -> dict:
    """Builds the experiment of ``cfg``, runs it, writes DESIGN §6's files to ``out_dir`` and prints the table."""
    try:
        apply_runtime(cfg)
        experiment = build_experiment(cfg)
    except ConfigError as exc:
        fail(exc)
    progress = cfg.get("progress", True)
    if not isinstance(progress, bool):
        fail(ConfigError("progress", f"must be true or false, got {progress!r}"))
    bar = ProgressBar(experiment.settings.num_steps * experiment.settings.dt, enabled=progress)
    rollout = experiment.run(on_log=bar)
    bar.close()
    paths = write_run(out_dir, experiment, rollout)
    critic = experiment.field.critic
    system = experiment.field.system
    optimum = None
    if hasattr(system, "optimal_weights") and getattr(critic, "linear_in_params", False):
        w = system.optimal_weights()
        optimum = w if len(w) == critic.num_params else None
    basis = critic.basis_names() if hasattr(critic, "basis_names") else None
    print(summary_table(rollout, basis=basis, optimum=optimum))
    if bool(rollout.diverged.any()):
        bad = rollout.diverged.nonzero().flatten().tolist()
        when = [round(float(rollout.diverged_at[b]), 4) for b in bad]
        print(f"WARNING: batch elements {bad} diverged (at t = {when}) and were frozen there", file=sys.stderr)
    s = rollout.stats
    print(f"{s['steps']} steps in {s['wall_time_s']:.2f} s; results in {paths['results'].parent}")
    return {"rollout": rollout, "paths": paths}
