"""``hydra/launcher=batched``: a multirun's compatible jobs as one batched run each
(:mod:`drcc_torch.workflow.batched` says which jobs and how).

Hydra finds this module in the ``hydra_plugins`` namespace package once drcc_torch is installed (the command
line also registers it by name, for installs whose import hook Hydra's scan cannot list). The launcher composes
every job of the sweep, groups them (:func:`~drcc_torch.workflow.batched.group_key`), and runs each group as one
batched run through the run lifecycle (:mod:`drcc_torch.workflow.lifecycle`); each job's folder is then written
through Hydra's own ``run_job`` by the same code that ends a separate run.

(No ``from __future__ import annotations`` here: Hydra's plugin scan runs this module outside ``sys.modules``,
where dataclasses cannot resolve string annotations.)
"""

import contextlib
import copy
import dataclasses
import functools
import logging
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydra.core.config_store import ConfigStore
from hydra.core.hydra_config import HydraConfig
from hydra.core.plugins import Plugins
from hydra.core.utils import (
    JobReturn,
    JobStatus,
    configure_log,
    filter_overrides,
    run_job,
    setup_globals,
)
from hydra.plugins.launcher import Launcher
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, OmegaConf, open_dict

from drcc_torch.errors import ConfigError
from drcc_torch.sim.experiment import Experiment
from drcc_torch.workflow.batched import NotMergeable, group_key, merge
from drcc_torch.workflow.config import apply_runtime, build_experiment, read_settings
from drcc_torch.workflow.console import multirun_job, quiet_console
from drcc_torch.workflow.io import write_status
from drcc_torch.workflow.lifecycle import (
    Interrupted,
    Share,
    claim_folder,
    held,
    failures_marked,
    mark_status,
    run_shares,
)
from drcc_torch.workflow.progress import ProgressBar
from drcc_torch.workflow.summary import GROUPS
from drcc_torch.workflow.sweep_names import register_resolvers
from hydra_plugins.drcc_torch_launcher.compose_once import Composer
from drcc_torch.workflow.train import (
    critic_basis,
    describe,
    finish_run,
    optimized_value,
    plot_units,
    run_logger,
)

__all__ = ["BatchedLauncher", "BatchedLauncherConf"]

log = logging.getLogger("drcc_torch.batched")

#: a group of at most this many jobs lists each job's overrides at its start; a larger one says one line
JOBS_LISTED = 8


def _quarters(n: int) -> set[int]:
    """The counts at which writing ``n`` job folders is reported: each quarter, and the last."""
    return {n} | ({round(n * q / 4) for q in (1, 2, 3)} if n >= 8 else set())


@dataclasses.dataclass
class _Job:
    index: int
    overrides: list[str]
    config: DictConfig  # with Hydra's node, as run_job takes it
    task: DictConfig  # without it, as the task function sees it
    out_dir: Path | None = None
    experiment: Experiment | None = None


def _write(payload: tuple, cfg: DictConfig) -> float | None:
    """``run_job``'s task function for a job of a batched group: the end of a separate run, from its share;
    returns what a separate run's task returns (``optimized_metric``'s value), the job's ``JobReturn``'s."""
    with (
        multirun_job(True),
        quiet_console(),
    ):  # the job's lines to its train.log, as a multirun job's
        return _write_job(payload, cfg)


def _write_job(payload: tuple, cfg: DictConfig) -> float | None:
    experiment, rollout, logger, images, chunks = payload
    hc = HydraConfig.get()
    out_dir = Path(hc.runtime.output_dir)
    log.info(describe(experiment, out_dir, None) + " (run in a batched group)")
    try:
        finish_run(
            cfg,
            out_dir,
            experiment,
            rollout,
            logger,
            list(hc.overrides.task),
            chunks,
            images=images,
        )
    except BaseException as exc:
        settings = experiment.settings
        mark_status(
            out_dir, "failed", f"{type(exc).__name__}: {exc}", settings.num_steps * settings.dt
        )
        raise
    return optimized_value(cfg, rollout)


@dataclasses.dataclass
class _Groups:
    """What a group job needs where it runs (pickled to a worker or a cluster node): the sweep's context and
    config, the task function, and each group's jobs as ``(index, overrides)``."""

    hydra_context: HydraContext
    config: DictConfig
    task_function: TaskFunction
    members: list[list[tuple[int, list[str]]]]


def _group_task(groups: _Groups, cfg: DictConfig) -> dict[int, JobReturn]:
    """The task function of a group job under ``groups_on``: group ``hydra.job.num``'s jobs, composed and run
    as one batched group here; the jobs' returns by index."""
    k = HydraConfig.get().job.num
    launcher = BatchedLauncher()
    launcher.setup(
        hydra_context=groups.hydra_context, task_function=groups.task_function, config=groups.config
    )
    jobs = [launcher._job(index, overrides) for index, overrides in groups.members[k]]
    log.info(f"group {k}: jobs {', '.join(f'#{job.index}' for job in jobs)}")
    returns = launcher._launch_group(jobs)
    here = HydraConfig.get()  # the group job's own (run_job restored it)
    configure_log(here.job_logging, here.verbose)  # back to the group's log
    log.info(f"group {k}: done")
    return returns


class BatchedLauncher(Launcher):
    """Hydra launcher: every group of compatible jobs as one batched run (:mod:`drcc_torch.workflow.batched`).

    Args:
        groups_on: another launcher's config (``_target_`` and its settings): each group is one of its jobs;
            ``None``: the groups run one after the other in this process.
    """

    def __init__(self, groups_on: DictConfig | dict | None = None) -> None:
        super().__init__()
        self.groups_on = groups_on
        self.config: DictConfig | None = None
        self.task_function: TaskFunction | None = None
        self.hydra_context: HydraContext | None = None
        self.composer: Composer | None = None

    def setup(
        self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig
    ) -> None:
        self.config, self.hydra_context, self.task_function = config, hydra_context, task_function
        # a job that differs from an earlier one in values only is its config copied, not composed again
        self.composer = Composer(hydra_context.config_loader, config)
        register_resolvers()  # the jobs' folders, ${drcc.job_dir:...}, also where a group job runs

    def _job(self, index: int, overrides: Sequence[str]) -> _Job:
        """Job ``index`` composed (``hydra.job.id`` and ``num`` its index, as the basic launcher sets them)."""
        cfg = self.composer(overrides)
        with open_dict(cfg):
            cfg.hydra.job.id = index
            cfg.hydra.job.num = index
        return _Job(index, list(overrides), cfg, _task_config(cfg))

    def _run_job(self, job: _Job, task_function: TaskFunction) -> JobReturn:
        """Hydra's ``run_job`` for ``job`` in its sweep folder (as the basic launcher calls it)."""
        return run_job(
            hydra_context=self.hydra_context,
            task_function=task_function,
            config=job.config,
            job_dir_key="hydra.sweep.dir",
            job_subdir_key="hydra.sweep.subdir",
        )

    def _run_alone(self, job: _Job) -> JobReturn:
        return self._run_job(job, self.task_function)

    def launch(
        self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int
    ) -> Sequence[JobReturn]:
        setup_globals()
        configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        Path(str(self.config.hydra.sweep.dir)).mkdir(parents=True, exist_ok=True)
        jobs = [
            self._job(initial_job_idx + k, overrides) for k, overrides in enumerate(job_overrides)
        ]
        groups: dict[str, list[_Job]] = {}
        for job in jobs:
            HydraConfig.instance().set_config(
                job.config
            )  # a job's interpolations resolve in its own context
            try:
                key = group_key(job.task)
            except Exception:  # noqa: BLE001 - an unresolvable config: the job runs (and fails) alone
                key = f"alone {job.index}"
            groups.setdefault(key, []).append(job)
        log.info(f"Launching {len(jobs)} jobs as {len(groups)} batched group(s)")
        returns: dict[int, JobReturn] = {}
        if self.groups_on is not None:
            returns = self._launch_on_inner(list(groups.values()))
        else:
            for members in groups.values():
                returns.update(self._launch_group(members))
                configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        return [returns[job.index] for job in jobs]

    def _launch_on_inner(self, groups: list[list[_Job]]) -> dict[int, JobReturn]:
        """Each group as one job of the ``groups_on`` launcher (its folder ``GROUPS/k``, its number ``k``)."""
        inner = copy.deepcopy(self.config)
        with open_dict(inner):
            inner.hydra.launcher = self.groups_on
        members = [[(job.index, job.overrides) for job in group] for group in groups]
        task = functools.partial(
            _group_task, _Groups(self.hydra_context, self.config, self.task_function, members)
        )
        launcher = Plugins.instance().instantiate_launcher(
            hydra_context=self.hydra_context, task_function=task, config=inner
        )
        log.info(f"\tthe groups as jobs of {type(launcher).__name__}")
        overrides = [
            [*group[0].overrides, f"hydra.sweep.subdir={GROUPS}/{k}"]
            for k, group in enumerate(groups)
        ]
        returns: dict[int, JobReturn] = {}
        for group, ret in zip(groups, launcher.launch(overrides, initial_job_idx=0)):
            if ret.status == JobStatus.COMPLETED:
                returns.update(ret.return_value)
                continue
            for job in group:  # the group job itself failed: each of its jobs fails with its error
                returns[job.index] = JobReturn(
                    overrides=job.overrides,
                    cfg=job.task,
                    hydra_cfg=job.config,
                    working_dir=str(_output_dir(job.config)),
                    task_name=ret.task_name,
                    status=JobStatus.FAILED,
                    _return_value=ret._return_value,
                )
        return returns

    def _launch_group(self, members: list[_Job]) -> dict[int, JobReturn]:
        out: dict[int, JobReturn] = {}
        ready: list[_Job] = []
        if len(members) > JOBS_LISTED:  # one line for the group; each job's overrides: its .hydra/
            first, last = members[0].index, members[-1].index
            log.info(
                f"\t#{first} … #{last} : {len(members)} jobs (their overrides: each job's .hydra/)"
            )
        for (
            job
        ) in members:  # each job's own experiment, in its own Hydra context (its interpolations)
            if len(members) <= JOBS_LISTED:
                log.info(f"\t#{job.index} : {' '.join(filter_overrides(job.overrides))}")
            HydraConfig.instance().set_config(job.config)
            try:
                if (
                    read_settings(job.task).top.resume is not None
                ):  # continues its own run: a separate run
                    raise NotMergeable("resume")
                apply_runtime(job.task)
                job.experiment = build_experiment(job.task)
                job.out_dir = _output_dir(job.config)
            except (
                ConfigError,
                NotMergeable,
            ):  # alone, as under the basic launcher (a failure: its folder says why)
                out[job.index] = self._run_alone(job)
                continue
            ready.append(job)
        if len(ready) == 1:
            out[ready[0].index] = self._run_alone(ready[0])
            return out
        if not ready:
            return out
        try:
            batch = merge([job.experiment for job in ready])
        except NotMergeable as exc:
            log.info(f"\tone by one: {exc}")
            out.update({job.index: self._run_alone(job) for job in ready})
            return out
        out.update(self._run_group(ready, batch))
        return out

    def _run_group(self, jobs: list[_Job], batch: Experiment) -> dict[int, JobReturn]:
        with (
            contextlib.ExitStack() as folders
        ):  # each job's folder held while the group runs and writes it
            return self._run_held(jobs, batch, folders)

    def _run_held(
        self, jobs: list[_Job], batch: Experiment, folders: contextlib.ExitStack
    ) -> dict[int, JobReturn]:
        settings = batch.settings
        t_final = settings.num_steps * settings.dt
        shares: list[Share] = []
        returns: dict[int, JobReturn] = {}
        start = 0
        for job in jobs:
            rows = slice(start, start + job.experiment.batch_size)
            start = rows.stop
            own = contextlib.ExitStack()
            try:
                own.enter_context(held(job.out_dir))
                claim_folder(job.out_dir, read_settings(job.task).top.overwrite)
            except ConfigError:
                # a folder that holds a run, or one another run holds: refused as a separate run refuses it
                # (its elements still run with the group, and are not written)
                own.close()
                returns[job.index] = self._run_alone(job)
                continue
            folders.enter_context(own)
            write_status(job.out_dir, "running", t_final=t_final)
            _save_hydra_files(job)
            HydraConfig.instance().set_config(job.config)
            shares.append(
                Share(
                    job.out_dir,
                    job.experiment,
                    rows,
                    run_logger(job.task, job.out_dir, job.experiment),
                )
            )
        first = read_settings(jobs[0].task)
        bar = ProgressBar(
            t_final,
            enabled=first.top.progress,
            lines=True,
            label=f"{len(jobs)} jobs batched (B = {batch.batch_size})",
        )
        doubled = (
            " (twice that with the frozen ablation)"
            if settings.frozen_ablation and batch.field.learning.learns
            else ""
        )
        log.info(f"\t{len(jobs)} jobs as one run of {batch.batch_size} elements{doubled}")
        try:
            with failures_marked(
                [share.out_dir for share in shares], t_final, " (in a batched group)"
            ):
                rollout = run_shares(
                    batch, shares, first.checkpoint.every, bar, where=" (in a batched group)"
                )
        except (
            Interrupted
        ) as stop:  # as a separate run stops: every folder checkpointed, then the exit code
            sys.exit(stop.exit_code)
        written = {share.out_dir: (share, rollout.select(share.rows)) for share in shares}
        N = jobs[0].experiment.x_init.shape[1]
        drawn: dict = {out: {} for out in written}
        if first.top.draws_figures(N, multirun=True):  # figures=true: every job's, in parallel
            from drcc_torch.workflow.plots import draw_runs  # matplotlib once the group has run

            trajectories = [
                {k: v.cpu().numpy() for k, v in part.trajectory().items()}
                for _, part in written.values()
            ]
            basis, units = critic_basis(jobs[0].experiment), plot_units(jobs[0].experiment)
            look = first.plots
            drawn = dict(
                zip(written, draw_runs(trajectories, basis, units, look.width, look.titles))
            )
        writing = [job for job in jobs if job.index not in returns]
        for count, job in enumerate(writing, 1):
            share, part = written[job.out_dir]
            payload = (job.experiment, part, share.logger, drawn[job.out_dir], share.chunks)
            returns[job.index] = self._run_job(job, functools.partial(_write, payload))
            if count in _quarters(len(writing)):  # a count while the folders are written
                log.info(f"\tjob folders written: {count}/{len(writing)}")
        return returns


def _save_hydra_files(job: _Job) -> None:
    """The job's ``.hydra/config.yaml`` and ``overrides.yaml`` as ``run_job`` writes them (it writes them again,
    with ``hydra.yaml``, when the group has run), so that an interrupted job's folder can be resumed."""
    subdir = OmegaConf.select(job.config, "hydra.output_subdir")
    if subdir is None:
        return
    folder = job.out_dir / str(subdir)
    folder.mkdir(parents=True, exist_ok=True)
    for name, cfg in (
        ("config.yaml", job.task),
        ("overrides.yaml", job.config.hydra.overrides.task),
    ):
        (folder / name).write_text(OmegaConf.to_yaml(cfg), encoding="utf-8")


def _task_config(cfg: DictConfig) -> DictConfig:
    """A job's config as its task function sees it (Hydra's node removed, as ``run_job`` does)."""
    task = copy.deepcopy(cfg)
    if "hydra" in task:
        with open_dict(task):
            del task["hydra"]
    return task


def _output_dir(cfg: DictConfig) -> Path:
    """The job's folder, as ``run_job`` will make it (``hydra.sweep.dir`` / ``hydra.sweep.subdir``)."""
    return Path(
        os.path.join(
            str(OmegaConf.select(cfg, "hydra.sweep.dir")),
            str(OmegaConf.select(cfg, "hydra.sweep.subdir")),
        )
    )


@dataclass
class BatchedLauncherConf:
    _target_: str = "hydra_plugins.drcc_torch_launcher.batched_launcher.BatchedLauncher"
    #: another launcher's config: each batched group one of its jobs (hydra/launcher=batched_joblib, batched_slurm)
    groups_on: Any = None
    _recursive_: bool = (
        False  # groups_on reaches the launcher as a config (it instantiates it when it launches)
    )


ConfigStore.instance().store(
    group="hydra/launcher", name="batched", node=BatchedLauncherConf, provider="drcc_torch"
)
