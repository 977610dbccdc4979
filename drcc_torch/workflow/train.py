"""What ``scripts/train.py`` does with a composed config: build, run, log, write, report; clean exits on bad input."""

from __future__ import annotations

import logging
import os
import sys
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf

from drcc_torch.workflow.console import in_multirun, quiet_console, report
from drcc_torch.workflow.draw import Look, draw_images, in_background, write_figures
from drcc_torch.workflow.loggers import TensorBoardLogger
from drcc_torch.workflow.config import apply_runtime, build_experiment, build_logger, read_settings
from drcc_torch.workflow.settings import PlotsConfig, Settings, integer_keys
from drcc_torch.errors import ConfigError
from drcc_torch.sim.experiment import Experiment
from drcc_torch.workflow.io import (
    RunFolderError,
    check_fits,
    read_checkpoint,
    read_status,
    TrajectoryChunks,
    read_trajectory,
    read_yaml,
    run_state_from_checkpoint,
    upgrade_config,
    write_run,
    write_status,
)
from drcc_torch.workflow.lifecycle import Share, claim_folder, failures_marked, held, run_shares
from drcc_torch.workflow.trust import check_targets, config_diff
from drcc_torch.workflow.progress import ProgressBar
from drcc_torch.workflow.report import summary_table
from drcc_torch.workflow.summary import HIDDEN
from drcc_torch.sim.rollout import Rollout
from drcc_torch.sim.state import RunState, take

__all__ = [
    "run_training",
    "finish_run",
    "critic_basis",
    "figure_look",
    "plot_units",
    "run_logger",
    "describe",
    "fail",
    "final_metrics",
    "parse_overrides",
    "RESUMABLE_KEYS",
    "divergence_warning",
    "optimized_value",
    "hparams_of",
]

log = logging.getLogger("drcc_torch.train")

#: keys a continued run (``resume=``) may set differently from the run it continues
RESUMABLE_KEYS = (
    "sim.t_final",
    "sim.compile",
    "resume",
    "progress",
    "logger",
    "torch_threads",
    "overwrite",
    "trust",
    "checkpoint",
    "optimized_metric",
    "hydra",
)


def fail(error: ConfigError) -> None:
    """Prints a one-line error naming the key (or the file) and exits with status 2 (no traceback)."""
    kind = "" if isinstance(error, RunFolderError) else "invalid config: "
    print(f"error: {kind}{error}", file=sys.stderr)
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


def hparams_of(overrides: list[str]) -> dict[str, object]:
    """A run's HPARAMS: its overrides that change the numbers (not ``progress=false``, ``logger=…``:
    :data:`~drcc_torch.workflow.summary.HIDDEN`), numbers where they parse. The settings that hold whole numbers
    (:func:`~drcc_torch.workflow.settings.integer_keys`: ``seed``, ``batch.size`` …) are text: TensorBoard's
    table shows every number to five significant digits, ``seed=0`` as ``0.0000``; other numbers stay
    numbers whatever they were typed as, so that a sweep ``learning.alpha=0.3,1`` has one column of numbers."""
    whole = integer_keys()
    return {
        k: str(v) if k in whole else v
        for k, v in parse_overrides(overrides).items()
        if k not in HIDDEN
    }


def plot_units(experiment: Experiment) -> tuple[tuple[str, ...] | None, tuple[str, ...] | None]:
    """The system's state and input units for the figures' axes (``System.state_units``, ``input_units``)."""
    system = experiment.field.system
    return getattr(system, "state_units", None), getattr(system, "input_units", None)


#: the gain diagnostics are logged per follower (``final/gain_min_eig/agent{i}``) up to this many followers
GAIN_FOLLOWERS_LOGGED = 16


def final_metrics(rollout: Rollout) -> dict[str, float]:
    """Scalar summaries for hparams and sweeps: each metric's mean over batch and agents, plus the share diverged."""
    out = {f"final/{k}": float(v.double().mean()) for k, v in rollout.metrics.items()}
    if (
        rollout.frozen is not None
    ):  # the ablation: the same scenarios with the critic frozen at its start
        out.update(
            {
                f"final_frozen/{k}": float(v.double().mean())
                for k, v in rollout.frozen.metrics.items()
            }
        )
        out["final_frozen/tracking_error_max_after_settle_worst"] = float(
            rollout.frozen.metrics["tracking_error_max_after_settle"].max()
        )
    out["final/tracking_error_max_after_settle_worst"] = float(
        rollout.metrics["tracking_error_max_after_settle"].max()
    )
    for name, part in rollout.baselines.items():  # the same scenarios without learning
        for k in ("tracking_error_max_after_settle", "running_cost", "control_peak"):
            out[f"final_baseline/{name}/{k}_worst"] = float(part.metrics[k].double().max())
    out["final/diverged_fraction"] = float(rollout.diverged.double().mean())
    if (
        "gain_min_eig" in rollout.metrics
    ):  # a least-squares law's gain: its worst follower and element
        out["final/gain_min_eig_worst"] = float(rollout.metrics["gain_min_eig"].min())
        out["final/gain_asymmetry_worst"] = float(rollout.metrics["gain_asymmetry"].max())
        eig, asym = rollout.metrics["gain_min_eig"], rollout.metrics["gain_asymmetry"]
        if (
            eig.shape[1] <= GAIN_FOLLOWERS_LOGGED
        ):  # per follower, the worst element (results.json has every one)
            for i in range(eig.shape[1]):
                out[f"final/gain_min_eig/agent{i + 1}"] = float(eig[:, i].min())
                out[f"final/gain_asymmetry/agent{i + 1}"] = float(asym[:, i].max())
    return out


def optimized_value(cfg: DictConfig, rollout: Rollout | None) -> float | None:
    """What Hydra's task returns for ``cfg``'s run (an optimising sweeper minimises or maximises it): the final
    scalar ``optimized_metric`` names (:func:`final_metrics`; nan where it has no value), ``None`` where that is
    null or the run did not run (``resume=auto`` of a complete folder)."""
    name = read_settings(cfg).top.optimized_metric
    if name is None or rollout is None:
        return None
    value = final_metrics(rollout)[name]
    with quiet_console():  # a multirun: the job's train.log; the sweep ends with its summary
        log.info(f"optimized_metric {name} = {value:.6g}")
    return value


def critic_basis(experiment: Experiment) -> list[str] | None:
    """The names of the critic's parameters, where it has them."""
    critic = experiment.field.critic
    return critic.basis_names() if hasattr(critic, "basis_names") else None


def figure_look(experiment: Experiment, plots: PlotsConfig, tensorboard: bool) -> Look:
    """What the run's figures need besides its trajectory (:class:`~drcc_torch.workflow.draw.Look`): its basis
    and units, ``plots.width`` and ``plots.titles``, its end time; ``tensorboard``: its folder has events."""
    s = experiment.settings
    return Look(
        basis=critic_basis(experiment),
        units=plot_units(experiment),
        width=plots.width,
        titles=plots.titles,
        t_final=s.num_steps * s.dt,
        tensorboard=tensorboard,
    )


def run_logger(cfg: DictConfig, out_dir: Path, experiment: Experiment):
    """The ``logger`` group's logger (``_partial_``), given this run's folder, basis and end time."""
    s = experiment.settings
    make = build_logger(cfg)
    # the events in the run folder itself: TensorBoard names a run by the folder its events are in, so a sweep's
    # runs are its jobs' folders (``3_seed=1_learning.alpha=3``), not ``…/tensorboard``
    return make(log_dir=out_dir, basis=critic_basis(experiment), t_final=s.num_steps * s.dt)


def _resume_point(
    resume: str | None, experiment: Experiment
) -> tuple[RunState | None, dict | None, dict | None]:
    """The state to continue from, out of the run folder ``resume`` (``None``: a fresh run), its history
    (``Rollout.history``) and its trajectory so far."""
    if resume is None:
        return None, None, None
    try:
        ckpt = read_checkpoint(resume)  # its entries' types
    except FileNotFoundError as exc:
        raise ConfigError("resume", str(exc)) from None
    _same_run(resume, upgrade_config(ckpt["config"]))
    check_fits(ckpt, experiment, Path(resume) / "checkpoint.pt")  # their shapes
    f, B = experiment.field, experiment.batch_size
    if int(ckpt["params"].shape[0]) != B:  # each element's shapes: check_fits
        raise ConfigError(
            "resume",
            f"the run to continue has {int(ckpt['params'].shape[0])} batch elements, this config {B}",
        )
    start, history = run_state_from_checkpoint(ckpt, f.device, f.dtype)
    if start.batch_size == 2 * B and not (
        experiment.settings.frozen_ablation and f.learning.learns
    ):
        start, history = take((start, history), slice(0, B))  # the run without its ablation
    if start.step > experiment.settings.num_steps:
        raise ConfigError(
            "sim.t_final",
            f"the run to continue is already at t = {start.step * experiment.settings.dt:g} s, "
            f"beyond {experiment.settings.num_steps * experiment.settings.dt:g}",
        )
    if abs(float(ckpt["dt"]) - experiment.settings.dt) > 1e-15:
        raise ConfigError(
            "resume",
            f"sim.dt must stay {ckpt['dt']} to continue the run, got {experiment.settings.dt}",
        )
    return start, history, read_trajectory(resume)


def _same_run(run_dir: str, saved: dict) -> None:
    """Refuses a folder whose checkpoint was made with other settings than its ``.hydra/config.yaml``
    (two runs written into one folder), naming the differing keys; options added since are not compared."""
    path = Path(run_dir) / ".hydra" / "config.yaml"
    if not os.path.lexists(path):
        return
    written = OmegaConf.create(read_yaml(path))  # refused in one line where it does not parse
    try:
        folder = OmegaConf.to_container(written, resolve=True)
    except Exception:  # an interpolation that needs Hydra's runtime: compare what is written
        folder = OmegaConf.to_container(written, resolve=False)
    differ = [
        k for k in config_diff(saved, folder, ignore=RESUMABLE_KEYS) if _in_both(saved, folder, k)
    ]
    if differ:
        shown = ", ".join(differ[:6]) + (
            f" (and {len(differ) - 6} more)" if len(differ) > 6 else ""
        )
        raise ConfigError(
            "resume",
            f"{run_dir} mixes two runs: its checkpoint was made with other values of {shown} "
            "than its .hydra/config.yaml",
        )


def _in_both(a: dict, b: dict, key: str) -> bool:
    """Whether the dotted ``key`` exists in both configs (options added since a checkpoint are not compared)."""
    for part in key.split("."):
        if not (isinstance(a, dict) and isinstance(b, dict) and part in a and part in b):
            return False
        a, b = a[part], b[part]
    return True


def describe(experiment: Experiment, out_dir: Path, resume: str | None) -> str:
    """One line saying what this run is: components, sizes, horizon, where it writes."""
    f, st = experiment.field, experiment.settings
    B, N = experiment.x_init.shape[:2]
    law = type(f.learning).__name__
    extras = [
        name
        for name, on in (
            (f"feedforward ({f.cost.feedforward} leader)", f.cost.feedforward != "none"),
            (f"discount {f.cost.discount:g}", f.cost.discount > 0),
            (f"coupling gain {f.cost.coupling_gain:g}", f.cost.coupling_gain != 1.0),
        )
        if on
    ]
    return (
        f"{type(f.system).__name__} × {N} followers (n = {f.state_dim}, m = {f.input_dim}), {type(f.leader).__name__}, "
        f"{getattr(f.critic, 'label', type(f.critic).__name__)} (p = {experiment.params_init.shape[-1]}), {law}"
        f"{' (' + ', '.join(extras) + ')' if extras else ''}; B = {B}"
        f"{' + frozen ablation' if st.frozen_ablation and f.learning.learns else ''}, t = 0…{st.num_steps * st.dt:g} s, "
        f"dt = {st.dt:g}, {'compile auto' if st.compile == 'auto' else 'compiled' if st.compile else 'eager'}{'' if st.trace else ' (sim.trace=false)'}, {str(f.dtype).replace('torch.', '')} on {f.device}"
        f"{f'; continues {resume}' if resume else ''} → {out_dir}"
    )


def _auto_state(out_dir: Path) -> str | None:
    """What ``resume=auto`` does with ``out_dir``: ``continue`` its unfinished run from the checkpoint,
    start ``afresh`` in place (a run stopped before its first checkpoint, or before it could write its status:
    a requeued job), say it is ``complete``, or ``None``: an ordinary run into the folder (new, or refused as
    any run is where the folder holds another, failed run)."""
    if not out_dir.is_dir():
        return None
    try:
        status = read_status(out_dir)
    except (
        RunFolderError
    ):  # status.json claimed but not yet written (or damaged): killed at the start
        status = {"status": "running"}
    if status is None:
        return None
    if status["status"] == "complete" and (out_dir / "results.json").is_file():
        return "complete"
    if status["status"] in ("running", "interrupted"):
        return "continue" if (out_dir / "checkpoint.pt").is_file() else "afresh"
    return None


def run_training(
    cfg: DictConfig,
    out_dir: Path,
    overrides: list[str] | None = None,
    background_figures: bool = False,
) -> dict:
    """Builds the experiment of ``cfg``, runs it (or continues ``resume``) through the run's lifecycle
    (:mod:`~drcc_torch.workflow.lifecycle`), writes DESIGN §6's files to ``out_dir``, logs to TensorBoard and
    prints the table; ``background_figures``: the figures may be drawn in a process of their own, as
    ``plots.background`` says (the command line's single runs). The folder is held (:func:`~drcc_torch.workflow.lifecycle.held`) for all of it: a
    second run into it, a second ``resume=auto`` of a requeued job included, is refused at once."""
    settings_ = read_settings(cfg)  # a bad value is reported before anything touches the folder
    with held(Path(out_dir)), quiet_console():  # a multirun's job: its lines to its train.log
        return _run_training(cfg, settings_, Path(out_dir), overrides, background_figures)


def _run_training(
    cfg: DictConfig,
    settings_: Settings,
    out_dir: Path,
    overrides: list[str] | None,
    background_figures: bool,
) -> dict:
    top, every, overwrite = settings_.top, settings_.checkpoint.every, settings_.top.overwrite
    apply_runtime(cfg)
    out_dir = Path(out_dir)
    resume, in_place, continued = top.resume, False, False
    if (
        resume == "auto"
    ):  # continue this folder's own unfinished run (a requeued job), else start afresh
        state = _auto_state(out_dir)
        if state == "complete":  # a requeue after the run finished: nothing to do
            print(f"{out_dir} already holds a complete run; nothing to do (resume=auto)")
            return {"rollout": None, "paths": {}, "experiment": None}
        in_place, continued = state in ("continue", "afresh"), state == "continue"
        resume = str(out_dir) if state == "continue" else None
    elif (
        resume is not None
    ):  # the config holds the resumed folder's overrides: its classes must be trusted
        check_targets(cfg, top.trust, f"run folder {resume}")
    experiment = build_experiment(cfg)
    start, history, previous = _resume_point(resume, experiment)
    claim_folder(out_dir, overwrite or in_place)
    log.info(describe(experiment, out_dir, resume))  # the console and train.log
    settings = experiment.settings
    t_final = settings.num_steps * settings.dt
    t_start = 0.0 if start is None else start.step * settings.dt
    write_status(out_dir, "running", t=None if start is None else t_start, t_final=t_final)
    with failures_marked([out_dir], t_final):
        share = Share(
            out_dir,
            experiment,
            slice(0, experiment.batch_size),
            run_logger(cfg, out_dir, experiment),
            previous,
            in_place=continued,
        )
        lines, label = (
            None,
            "",
        )  # a multirun's jobs log lines, labelled (joblib runs them side by side)
        if (
            in_multirun()
        ):  # labelled lines, to its train.log (quiet_console): the console holds the sweep's
            lines, label = True, " ".join(overrides or [])
        bar = ProgressBar(t_final, enabled=top.progress, lines=lines, label=label, start=t_start)
        rollout = run_shares(experiment, [share], every, bar, start=start, history=history)
        paths = finish_run(
            cfg,
            out_dir,
            experiment,
            rollout,
            share.logger,
            overrides,
            share.chunks,
            background=background_figures,
        )
    return {"rollout": rollout, "paths": paths, "experiment": experiment}


def finish_run(
    cfg: DictConfig,
    out_dir: Path,
    experiment: Experiment,
    rollout: Rollout,
    logger,
    overrides: list[str] | None,
    chunks: TrajectoryChunks | None = None,
    images: dict | None = None,
    background: bool = False,
) -> dict[str, Path]:
    """The end of a run that reached its end: DESIGN §6's files, figures, hparams and the table, then
    ``status.json`` ``complete`` (also for each job of a batched sweep, :mod:`drcc_torch.workflow.batched`,
    which hands in the figures it drew in parallel as ``images``); ``chunks``: the folder's trajectory writer
    during the run (:class:`~drcc_torch.workflow.lifecycle.Share`), ``None``: a new one; ``background``: the
    figures may be drawn in a process of their own (:func:`in_background`, as ``plots.background`` says)."""
    paths = write_run(
        out_dir, experiment, rollout, chunks, status="running", reason="writing figures"
    )
    unwritten = _report(cfg, out_dir, experiment, rollout, logger, overrides, images, background)
    settings = experiment.settings
    write_status(
        out_dir,
        "complete",
        unwritten,  # complete all the same: results, trajectory and checkpoint are written
        t=float(rollout.t[-1]),
        t_final=settings.num_steps * settings.dt,
    )
    s = rollout.stats
    report(f"{s['steps']} steps in {s['wall_time_s']:.2f} s; results in {out_dir}")
    return paths


def _report(
    cfg: DictConfig,
    out_dir: Path,
    experiment: Experiment,
    rollout: Rollout,
    logger,
    overrides: list[str] | None,
    images: dict | None = None,
    background: bool = False,
) -> str | None:
    """Figures (files and TensorBoard; ``images``: already drawn by :func:`~drcc_torch.workflow.plots.draw_run`
    from this run's trajectory; with ``background``, drawn by a process of their own where
    ``plots.background`` says so), hparams, and the end-of-run table; what was not written (figure files a
    full disk refused), else ``None``."""
    critic = experiment.field.critic
    basis = critic_basis(experiment)
    settings = read_settings(cfg)
    N, top, plots = experiment.x_init.shape[1], settings.top, settings.plots
    draw = top.draws_figures(N, in_multirun())
    look = figure_look(experiment, plots, isinstance(logger, TensorBoardLogger))
    later = (
        draw
        and images is None
        and background
        and not in_multirun()
        and (plots.background is True or (plots.background == "auto" and sys.stdout.isatty()))
    )
    unwritten = None
    if later:  # drawn while this process writes TensorBoard's last events and prints the table
        in_background(out_dir, look)
    elif draw:
        if images is None:  # matplotlib once results.json is written
            images = draw_images(out_dir, look)
        unwritten = write_figures(out_dir, images)
        if unwritten:
            report(f"warning: {unwritten}; the run's results are complete", err=True)
        logger.figures(images, look["t_final"])
    elif top.figures == "auto" and in_multirun():  # to the job's train.log
        report(
            f"note: figures not drawn (a multirun's job, figures=auto); drcc-plot {out_dir} draws them"
        )
    elif top.figures == "auto":
        report(
            f"note: figures not drawn ({N} followers, figures=auto); figures=true draws them",
            err=True,
        )
    logger.hparams(hparams_of(overrides or []), final_metrics(rollout))
    logger.compared(rollout)  # learned vs frozen vs baselines over time
    logger.close()

    system = experiment.field.system
    optimum = None
    if hasattr(system, "optimal_weights") and getattr(critic, "linear_in_params", False):
        w = list(system.optimal_weights())
        # a polynomial critic extends the quadratic basis: V*'s higher-degree weights are 0
        optimum = w + [0.0] * (critic.num_params - len(w)) if critic.num_params >= len(w) else None
    report(summary_table(rollout, basis=basis, optimum=optimum))
    settle = experiment.settings.settle_time
    if float(rollout.t[-1]) < settle - 1e-12:
        report(
            f"note: the run ends at t = {float(rollout.t[-1]):g} s, before metrics.settle_time = {settle:g} s: "
            "tracking_error_max_after_settle has no value (null) and running_cost is 0",
            err=True,
        )
    said = divergence_warning(experiment, rollout)
    if said is not None:
        report(said, err=True)
    return unwritten


def divergence_warning(experiment: Experiment, rollout: Rollout) -> str | None:
    """What the run says where batch elements diverged (``None``: none did), with what to try where the learning
    law runs without a safeguard (the stronger laws diverge on the paper's arms without one, docs/learning.md)."""
    if not bool(rollout.diverged.any()):
        return None
    bad = rollout.diverged.nonzero().flatten().tolist()
    when = [round(float(rollout.diverged_at[b]), 4) for b in bad]
    said = f"WARNING: batch elements {bad} diverged (at t = {when}) and were frozen there"
    law = experiment.field.learning
    if law.learns and not law.safeguarded:
        said += (
            f"; {type(law).__name__} ran without a safeguard: learning.projection and learning.weight_bound "
            "keep the weights bounded (docs/learning.md: experiment=paper_feedforward is the paper's arms with "
            "both, experiment=paper_cooperative a formulation that converges without them)"
        )
    return said


def frozen_rollout(experiment: Experiment, params: torch.Tensor) -> Rollout:
    """Runs the learned policy with learning off: ``params`` ``(N, p)`` for every batch element."""
    return experiment.frozen(params).run()
