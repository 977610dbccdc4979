"""What ``scripts/train.py`` does with a composed config: build, run, log, write, report; clean exits on bad input."""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib.pyplot as plt
import torch
from omegaconf import DictConfig

from drcc_torch.workflow.config import apply_runtime, build_experiment, build_logger, read_settings
from drcc_torch.errors import ConfigError
from drcc_torch.sim.experiment import Experiment
from drcc_torch.workflow.io import read_checkpoint, read_trajectory, run_state_from_checkpoint, write_run
from drcc_torch.workflow.plots import paper_figures
from drcc_torch.workflow.progress import ProgressBar
from drcc_torch.workflow.report import summary_table
from drcc_torch.sim.rollout import Rollout
from drcc_torch.sim.state import RunState, take

__all__ = ["run_training", "fail", "final_metrics", "parse_overrides"]


def fail(error: ConfigError) -> None:
    """Prints a one-line error naming the key and exits with status 2 (no traceback)."""
    print(f"error: invalid config: {error}", file=sys.stderr)
    sys.exit(2)


def parse_overrides(overrides: list[str]) -> dict[str, object]:
    """``["seed=1", "critic=mlp"] -> {"seed": 1, "critic": "mlp"}`` (numbers where they parse)."""
    out: dict[str, object] = {}
    for item in overrides:
        key, _, value = item.lstrip("+~").partition("=")
        for cast in (int, float):
            try:
                out[key] = cast(value)
                break
            except ValueError:
                continue
        else:
            out[key] = value
    return out


def final_metrics(rollout: Rollout) -> dict[str, float]:
    """Scalar summaries for hparams and sweeps: each metric's mean over batch and agents, plus the share diverged."""
    out = {f"final/{k}": float(v.double().mean()) for k, v in rollout.metrics.items()}
    if rollout.frozen is not None:  # the ablation: the same scenarios with the critic frozen at its start
        out.update({f"final_frozen/{k}": float(v.double().mean()) for k, v in rollout.frozen.metrics.items()})
        out["final_frozen/tracking_error_max_after_settle_worst"] = float(rollout.frozen.metrics["tracking_error_max_after_settle"].max())
    out["final/tracking_error_max_after_settle_worst"] = float(rollout.metrics["tracking_error_max_after_settle"].max())
    out["final/diverged_fraction"] = float(rollout.diverged.double().mean())
    return out


def _basis(experiment: Experiment) -> list[str] | None:
    """The names of the critic's parameters, where it has them."""
    critic = experiment.field.critic
    return critic.basis_names() if hasattr(critic, "basis_names") else None


def _logger(cfg: DictConfig, out_dir: Path, experiment: Experiment):
    """The ``logger`` group's logger (``_partial_``), given this run's folder, basis and end time."""
    s = experiment.settings
    make = build_logger(cfg)
    return make(log_dir=out_dir / "tensorboard", basis=_basis(experiment), t_final=s.num_steps * s.dt)


def _resume_point(resume: str | None, experiment: Experiment) -> tuple[RunState | None, dict | None, dict | None]:
    """The state to continue from, out of the run folder ``resume`` (``None``: a fresh run), its history
    (``Rollout.history``) and its trajectory so far."""
    if resume is None:
        return None, None, None
    try:
        ckpt = read_checkpoint(resume)
    except FileNotFoundError as exc:
        raise ConfigError("resume", str(exc)) from None
    f = experiment.field
    start, history = run_state_from_checkpoint(ckpt, f.device, f.dtype)
    B = experiment.batch_size
    if start.batch_size == 2 * B and not (experiment.settings.frozen_ablation and f.learning.learns):
        start, history = take((start, history), slice(0, B))  # the run without its ablation
    x, params = start.y[0][:B], start.y[1][:B]
    if x.shape != experiment.x_init.shape or params.shape != experiment.params_init.shape:
        raise ConfigError("resume", f"checkpoint shapes {tuple(x.shape)}, {tuple(params.shape)} do not match this config")
    if abs(float(ckpt["dt"]) - experiment.settings.dt) > 1e-15:
        raise ConfigError("resume", f"sim.dt must stay {ckpt['dt']} to continue the run, got {experiment.settings.dt}")
    return start, history, read_trajectory(resume)


def run_training(cfg: DictConfig, out_dir: Path, overrides: list[str] | None = None) -> dict:
    """Builds the experiment of ``cfg``, runs it (or continues ``resume``), writes DESIGN §6's files to
    ``out_dir``, logs to TensorBoard and prints the table."""
    try:
        top = read_settings(cfg).top
        apply_runtime(cfg)
        experiment = build_experiment(cfg)
        start, history, previous = _resume_point(top.resume, experiment)
        logger = _logger(cfg, out_dir, experiment)
    except ConfigError as exc:
        fail(exc)
    bar = ProgressBar(experiment.settings.num_steps * experiment.settings.dt, enabled=top.progress)

    def on_log(k: int, t: float, y: tuple, s) -> None:
        bar(k, t, y, s)
        logger(k, t, y, s)

    rollout = experiment.run(on_log=on_log, start=start, history=history)
    bar.close()
    paths = write_run(out_dir, experiment, rollout, previous=previous)

    critic = experiment.field.critic
    basis = _basis(experiment)
    traj = read_trajectory(out_dir)
    figures = paper_figures(traj, batch=0, basis=basis)
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(exist_ok=True)
    for name, fig in figures.items():
        fig.savefig(fig_dir / f"{name}.png", dpi=110)
    logger.figures(figures, experiment.settings.num_steps)
    for fig in figures.values():
        plt.close(fig)
    logger.hparams(parse_overrides(overrides or []), final_metrics(rollout))
    logger.close()

    system = experiment.field.system
    optimum = None
    if hasattr(system, "optimal_weights") and getattr(critic, "linear_in_params", False):
        w = list(system.optimal_weights())
        # a polynomial critic extends the quadratic basis: V*'s higher-degree weights are 0
        optimum = w + [0.0] * (critic.num_params - len(w)) if critic.num_params >= len(w) else None
    print(summary_table(rollout, basis=basis, optimum=optimum))
    if bool(rollout.diverged.any()):
        bad = rollout.diverged.nonzero().flatten().tolist()
        when = [round(float(rollout.diverged_at[b]), 4) for b in bad]
        print(f"WARNING: batch elements {bad} diverged (at t = {when}) and were frozen there", file=sys.stderr)
    s = rollout.stats
    print(f"{s['steps']} steps in {s['wall_time_s']:.2f} s; results in {out_dir}")
    return {"rollout": rollout, "paths": paths, "experiment": experiment}


def frozen_rollout(experiment: Experiment, params: torch.Tensor) -> Rollout:
    """Runs the learned policy with learning off: ``params`` ``(N, p)`` for every batch element."""
    return experiment.frozen(params).run()
