"""Which jobs of a Hydra multirun can run as one batched tensor program, and that program
(``hydra/launcher=batched``).

The launcher (``BatchedLauncher`` in the ``hydra_plugins.drcc_torch_launcher`` plugin) composes every job of the
sweep, groups the jobs whose configs differ only in values that can differ per batch element
(:data:`PER_ELEMENT`: seeds, initial conditions; and every constant a component declares per element,
:func:`per_element_keys`: the arm's constants, cost matrices, a learning law's gains, uncertainty and excitation
amplitudes), and runs each group as one batched run: the jobs' batch elements side by side, with the differing
constants held as tensors (:mod:`drcc_torch.models.per_element`). Each job's folder
is then written through Hydra's own ``run_job`` — ``.hydra/``, ``train.log``, the job's return value — by the
same code that ends a separate run (:func:`~drcc_torch.workflow.train.finish_run`): results.json,
trajectory/, checkpoint.pt, figures and TensorBoard events (logged live, per job, while the group runs).
The numbers are a separate run's: every operation of the vector field is elementwise over the batch.

A job that fails validation runs alone through the ordinary task function and fails as it would under the basic
launcher (its folder says why); a job that diverges is frozen where it diverged, as in any batch, and leaves the
others untouched. A group of one job runs as the basic launcher would run it. Every ``checkpoint.every`` simulated
seconds each job's folder is brought up to date (status ``running``); SIGINT or SIGTERM stops the group at its
next recorded step with every job's folder ``interrupted`` and checkpointed, as a separate run stops.
``resume=`` continues a job's folder as a separate run.

With ``hydra.launcher.groups_on`` set to another launcher's config (``hydra/launcher=batched_joblib``,
``batched_slurm``), the groups are that launcher's jobs, one batched group per job (in parallel on this
machine's cores, or one cluster job each): a group job composes and runs its member jobs where it runs, and
keeps its own Hydra folder and log under :data:`~drcc_torch.workflow.summary.GROUPS` in the sweep folder.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterable, Sequence

import torch
from hydra.utils import get_object
from omegaconf import DictConfig, OmegaConf

from drcc_torch.models.layout import flip
from drcc_torch.models.per_element import NotStackable, side_by_side
from drcc_torch.sim.experiment import Experiment
from drcc_torch.sim.field import TILED
from drcc_torch.sim.state import joint_public, take

__all__ = ["PER_ELEMENT", "CAPTURED", "group_key", "per_element_keys", "merge", "NotMergeable"]

log = logging.getLogger("drcc_torch.batched")

#: config keys whose values may differ between the jobs of one batched group besides the components' declared
#: per-element constants (:func:`per_element_keys`): they only change the initial conditions, held per element
PER_ELEMENT = ("seed", "init.state", "init.weights", "batch.size")


class NotMergeable(Exception):
    """The jobs of a group cannot share one batched program (they then run one by one)."""


#: keys that interpolate a per-element key and only shape the initial parameters, which each job's experiment
#: holds (``critic.seed: ${seed}``, ``critic.init_weights: ${init.weights}``)
CAPTURED = ("critic.seed", "critic.init_weights")

#: the time at which :func:`merge` compares the batched field with each job's (not 0, where sines vanish)
PROBE_TIME = 0.123


def per_element_keys(cfg: DictConfig) -> list[str]:
    """The config keys of the constants that ``cfg``'s components declare per element (each class's
    ``per_element``, :mod:`drcc_torch.models.per_element`): ``system.gravity``, ``cost.Q``, ``learning.alpha``, …"""
    keys = []
    for node in TILED:  # the config nodes of the components whose constants may differ per element
        target = OmegaConf.select(cfg, f"{node}._target_", default=None)
        if not isinstance(target, str):
            continue
        try:
            obj = get_object(target)
        except Exception:  # noqa: BLE001 - not importable: the job fails when it is built, alone
            continue
        cls = (
            obj if isinstance(obj, type) else getattr(obj, "__self__", None)
        )  # a class or its factory method
        keys += [f"{node}.{k}" for k in getattr(cls, "per_element", ())]
    return keys


def group_key(cfg: DictConfig) -> str:
    """What a job's task config says beyond :data:`PER_ELEMENT`, the declared per-element constants and
    :data:`CAPTURED`, resolved (so a component of the user's that interpolates ``${seed}`` keeps its jobs apart):
    jobs with the same key may run as one batched program. Call it with the job's Hydra config set."""
    drop = ("hydra", *PER_ELEMENT, *per_element_keys(cfg), *CAPTURED)
    return json.dumps(_config_without(cfg, drop), sort_keys=True, default=str)


def _config_without(cfg: DictConfig, keys: Iterable[str]) -> dict:
    """``cfg`` resolved to plain containers, less the dotted ``keys`` (``init.state``) it has."""
    tree = OmegaConf.to_container(cfg, resolve=True)
    for key in keys:
        *parents, leaf = key.split(".")
        node = tree
        for part in parents:
            node = node.get(part) if isinstance(node, dict) else None
        if isinstance(node, dict):
            node.pop(leaf, None)
    return tree


def merge(experiments: Sequence[Experiment]) -> Experiment:
    """The jobs' experiments as one batched experiment, their elements side by side in order (job ``j``'s
    elements at ``Σ_{k<j} B_k …``): initial states and parameters concatenated, each component's declared
    constants that differ between the jobs held per element (:func:`~drcc_torch.models.per_element.side_by_side`).
    The batched field is checked against every job's own at the initial states (:data:`PROBE_TIME`), so a
    component whose maps do not broadcast its per-element constants cannot give other numbers than separate
    runs. :class:`NotMergeable` where the runs differ otherwise or the check fails."""
    first = experiments[0]
    settings = [e.settings for e in experiments]
    if any(s != settings[0] for s in settings):
        raise NotMergeable("the runs' settings differ (sim.*, metrics, ablation)")
    f = first.field
    sizes = [e.batch_size for e in experiments]
    changes: dict[str, object] = {}
    for name in TILED:
        parts = [getattr(e.field, name) for e in experiments]
        try:
            merged = side_by_side(parts, sizes, f.dtype, f.device)
        except NotStackable as exc:
            raise NotMergeable(f"{name}: {exc}") from None
        if merged is not parts[0]:
            changes[name] = merged
    field_ = f.replace(**changes) if changes else f
    batch = Experiment(
        field_,
        torch.cat([e.x_init for e in experiments]),
        torch.cat([e.params_init for e in experiments]),
        first.integrator,
        first.settings,
        config={},
    )
    if changes:
        _check(batch, experiments)
    return batch


def _rates(experiment: Experiment) -> tuple[torch.Tensor, ...]:
    """The field's rates and recorded signals at the initial state, batch first."""
    start = experiment.start_state().internal()
    with torch.no_grad():
        rates, signals = experiment.field(PROBE_TIME, start.y)
    public = joint_public(rates)
    return (
        *public[:-1],
        *public[-1],
        *(flip(v) for v in (signals.residual, signals.uncertainty, signals.bound)),
    )


def _check(batch: Experiment, experiments: Sequence[Experiment]) -> None:
    try:
        together = _rates(batch)
    except (
        RuntimeError,
        TypeError,
        ValueError,
    ) as exc:  # constants that do not broadcast over the batch
        raise NotMergeable(
            f"the batched field does not evaluate ({type(exc).__name__}: {exc})"
        ) from None
    start = 0
    tol = 1e-10 if batch.field.dtype == torch.float64 else 1e-4
    for j, e in enumerate(experiments):
        part = slice(start, start + e.batch_size)
        for k, (a, b) in enumerate(zip(take(together, part), _rates(e))):
            if a.shape != b.shape or not torch.allclose(a, b, rtol=tol, atol=tol, equal_nan=True):
                raise NotMergeable(
                    f"the batched field differs from job {j}'s own (quantity {k}) at t = {PROBE_TIME}: "
                    "a component's per-element constants do not broadcast over the batch"
                )
        start += e.batch_size
