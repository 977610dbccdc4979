"""The one place that reads a Hydra/OmegaConf config and turns it into plain objects (DESIGN §5).

Every component, integrator and logger included, is built from its group's ``_target_`` by
``hydra.utils.instantiate``. A key whose value is ``???`` and whose name the builder knows
(``state_dim``, ``input_dim``, ``num_agents``) is filled from the system and topology before
instantiation, so a user's own class gets the sizes it asks for. The plain settings (``sim``,
``metrics``, ``batch``, ``init``, the top-level keys) are the checked dataclasses of
:mod:`drcc_torch.workflow.settings`. Every bad value ends as a :class:`~drcc_torch.errors.ConfigError`
that names the config key: a component names its own argument (``gravity``), and the builder prefixes
its group (``system.gravity``).
"""

from __future__ import annotations

import dataclasses
import functools
import re
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

import torch
from hydra.errors import InstantiationException
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from drcc_torch.errors import ConfigError
from drcc_torch.models.cost import Cost
from drcc_torch.models.critics.base import Critic
from drcc_torch.models.leaders import Leader
from drcc_torch.models.learning import LearningLaw
from drcc_torch.models.systems import System
from drcc_torch.models.topology import Topology
from drcc_torch.sim.experiment import Experiment, initial_states
from drcc_torch.sim.field import ClosedLoop, auto_regressor, auto_sparse
from drcc_torch.sim.integrators import Integrator
from drcc_torch.sim.rollout import SimSettings
from drcc_torch.workflow.preflight import RunSize, recorded_points, require_memory
from drcc_torch.workflow.settings import (
    COMPONENT_GROUPS,
    DTYPES,
    AblationConfig,
    BatchConfig,
    CheckpointConfig,
    ConfigGroup,
    InitConfig,
    MetricsConfig,
    PlotsConfig,
    Settings,
    SimConfig,
    TopLevelConfig,
)

__all__ = [
    "build_experiment",
    "build_logger",
    "read_settings",
    "apply_runtime",
    "build_seeded",
    "unknown_key_error",
    "DTYPES",
]

G = TypeVar("G", bound=ConfigGroup)
_INTERPOLATION = re.compile(r"\$\{([\w.]+)\}")


def _get(cfg: DictConfig, key: str, default: Any = dataclasses.MISSING) -> Any:
    """The plain value of ``key``; ``default`` where it is absent (an error without one)."""
    try:
        value = OmegaConf.select(cfg, key, throw_on_missing=True)
    except OmegaConfBaseException as exc:
        raise ConfigError(
            key, f"cannot be read ({exc.msg if hasattr(exc, 'msg') else exc})"
        ) from None
    if value is None and OmegaConf.select(cfg, key, default="__absent__") == "__absent__":
        if default is not dataclasses.MISSING:
            return default
        raise ConfigError(key, "is required but missing from the config")
    return OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value


#: the settings groups, in the order they are read (the top level last)
_GROUPS: tuple[type[ConfigGroup], ...] = (
    SimConfig,
    MetricsConfig,
    BatchConfig,
    InitConfig,
    AblationConfig,
    CheckpointConfig,
    PlotsConfig,
    TopLevelConfig,
)


def _group(cfg: DictConfig, cls: type[G]) -> G:
    """The settings dataclass ``cls`` of its config group, checked by its own construction; then a key of
    the group that ``cls`` does not know (a typo added with ``+``: ``+sim.tfinal=2``) is refused. At the top
    level the other groups and the component groups are known keys too."""
    values = {f.name: _get(cfg, cls.key(f.name), f.default) for f in dataclasses.fields(cls)}
    settings = cls(**values)
    node = OmegaConf.select(cfg, cls.group) if cls.group else cfg
    if isinstance(node, DictConfig):
        _refuse_unknown(cls, [str(k) for k in node.keys()])
    return settings


def _refuse_unknown(cls: type[ConfigGroup], names: list[str]) -> None:
    """:meth:`ConfigGroup.refuse_unknown` of ``names`` in ``cls``'s group; at the top level the other groups
    and the component groups are known keys, and the closest is looked for in the groups' keys too."""
    groups = [g for g in _GROUPS if g.group]
    others = () if cls.group else (*(g.group for g in groups), *COMPONENT_GROUPS)
    nested = () if cls.group else [g.key(name) for g in groups for name in g.known_names()]
    cls.refuse_unknown(names, others, nested)


def unknown_key_error(key: str) -> ConfigError | None:
    """The error the settings check gives ``key`` where it lies in a settings group (``sim.tfinal``, or a
    top-level ``tfinal``) that does not know it: the same words, and closest key, whether the key was added
    with ``+`` or mistyped without (Hydra's error then). ``None`` where no settings group holds ``key`` or
    its group knows it."""
    group, _, name = key.rpartition(".")
    for cls in _GROUPS:
        if cls.group == group:
            try:
                _refuse_unknown(cls, [name])
            except ConfigError as exc:
                return exc
    return None


def read_settings(cfg: DictConfig) -> Settings:
    """The plain settings of ``cfg`` (:mod:`drcc_torch.workflow.settings`), each key checked once."""
    return Settings(
        sim=_group(cfg, SimConfig),
        metrics=_group(cfg, MetricsConfig),
        batch=_group(cfg, BatchConfig),
        init=_group(cfg, InitConfig),
        ablation=_group(cfg, AblationConfig),
        checkpoint=_group(cfg, CheckpointConfig),
        top=_group(cfg, TopLevelConfig),
        plots=_group(cfg, PlotsConfig),
    )


# -- components -------------------------------------------------------------------------------------


def _config_key(cfg: DictConfig, group: str, key: str) -> str:
    """The config key of argument ``key`` of the component built from ``group``: ``group.key``; the
    interpolated key where the value comes from one (``critic.init_weights: ${init.weights}`` names
    ``init.weights``); ``key`` itself where it already starts with a group (``topology``, ``init.weights``)."""
    head = key.split(".")[0]
    if head == group or isinstance(OmegaConf.select(cfg, head, default=None), DictConfig):
        return key
    node = OmegaConf.select(cfg, group)
    raw = (
        OmegaConf.to_container(node, resolve=False).get(key)
        if isinstance(node, DictConfig)
        else None
    )
    source = _INTERPOLATION.fullmatch(raw) if isinstance(raw, str) else None
    return source.group(1) if source else f"{group}.{key}"


@contextmanager
def _named(cfg: DictConfig, group: str) -> Iterator[None]:
    """Re-raises a component's :class:`ConfigError`, whose key is its own argument, under the config key."""
    try:
        yield
    except ConfigError as exc:
        raise ConfigError(_config_key(cfg, group, exc.key), exc.message) from None


def _instantiate(
    cfg: DictConfig, key: str, known: dict[str, Any] | None = None, expect: type | None = None
) -> Any:
    """``instantiate(cfg[key])`` with ``???`` sizes filled from ``known``; errors name ``key``; the result
    must be an instance of ``expect`` when given."""
    with _named(cfg, key):
        obj = _build(cfg, key, known)
    if expect is not None and not isinstance(obj, expect):
        raise ConfigError(
            key,
            f"_target_ must build a {expect.__module__}.{expect.__name__}, got {type(obj).__name__}",
        )
    return obj


def _build(cfg: DictConfig, key: str, known: dict[str, Any] | None) -> Any:
    """``instantiate(cfg[key])``; a component's own :class:`ConfigError` comes out as it is, anything else
    as one naming ``key``."""
    node = OmegaConf.select(cfg, key)
    if not isinstance(node, DictConfig) or "_target_" not in node:
        raise ConfigError(key, "needs a _target_ naming the class to build")
    fill = {}
    for name, value in (known or {}).items():
        if name in node.keys() and OmegaConf.is_missing(node, name):
            fill[name] = value
    try:
        return instantiate(node, **fill)
    except InstantiationException as exc:
        cause = exc.__cause__
        while (
            cause is not None and not isinstance(cause, ConfigError) and cause.__cause__ is not None
        ):
            cause = cause.__cause__
        if isinstance(cause, ConfigError):
            raise cause from None
        text = str(exc).splitlines()
        raise ConfigError(
            key, " ".join(line.strip() for line in text if line.strip() and "full_key" not in line)
        ) from None
    except OmegaConfBaseException as exc:
        raise ConfigError(key, str(exc).splitlines()[0]) from None


def build_logger(cfg: DictConfig) -> Callable[..., Any]:
    """The ``logger`` group's factory (a ``_partial_: true`` target): call it with the run's ``log_dir``,
    ``basis`` and ``t_final``; the errors of that call name ``logger.KEY`` too."""
    factory = _instantiate(cfg, "logger")
    if not isinstance(factory, functools.partial):
        raise ConfigError(
            "logger", "needs _partial_: true (the run adds log_dir, basis and t_final)"
        )

    def make(**runtime: Any) -> Any:
        with _named(cfg, "logger"):
            return factory(**runtime)

    return make


# -- the experiment ---------------------------------------------------------------------------------


def apply_runtime(cfg: DictConfig) -> None:
    """Sets torch's thread count (``torch_threads``) and the global seed (``seed``)."""
    top = _group(cfg, TopLevelConfig)
    if torch.get_num_threads() != top.torch_threads:
        torch.set_num_threads(top.torch_threads)
    torch.manual_seed(top.seed)


def build_seeded(cfg: DictConfig) -> Experiment:
    """:func:`build_experiment` with torch's global generator seeded by ``seed`` while it builds (the networks'
    initial weights draw from it) and restored afterwards: the experiment a run builds after
    :func:`apply_runtime`, leaving the caller's generator and thread count as they were."""
    top = _group(cfg, TopLevelConfig)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(top.seed)
        return build_experiment(cfg)


def _sim_settings(s: Settings) -> SimSettings:
    """The run's plain settings object, from the checked ``sim`` and ``metrics`` groups."""
    sim = s.sim
    return SimSettings(
        t_final=sim.t_final,
        dt=sim.dt,
        log_every=sim.log_every,
        divergence_bound=sim.divergence_bound,
        settle_time=s.metrics.settle_time,
        compile=sim.compile,
        frozen_ablation=s.ablation.enabled(s.batch.size),
        baselines=s.ablation.baselines_for(s.batch.size),
        slice_bytes=sim.slice_bytes,
        trace=sim.trace,
    )


def _preflight(s: Settings, n: int, m: int, N: int, critic: Critic, learning: LearningLaw) -> None:
    """Refuses (naming ``batch.size``, or ``sim.log_every`` where not even one scenario fits) a run whose
    states and trajectory cannot fit in the memory of its device (:mod:`drcc_torch.workflow.preflight`),
    before anything of the batch's size is allocated."""
    settings = _sim_settings(s)
    size = RunSize(
        batch=s.batch.size,
        agents=N,
        state_dim=n,
        input_dim=m,
        num_params=int(critic.num_params),
        recorded=recorded_points(settings.num_steps, settings.log_every),
        points=int(learning.points),
        gain=learning.has_gain and learning.learns,
        ablation=settings.frozen_ablation and learning.learns,
        itemsize=torch.empty((), dtype=s.sim.torch_dtype).element_size(),
    )
    require_memory(size, s.top.device)


def build_experiment(cfg: DictConfig) -> Experiment:
    """Builds the components named by ``cfg`` and the initial conditions of every batch element (after a
    preflight check that the run fits in memory)."""
    s = read_settings(cfg)
    system = _instantiate(cfg, "system", expect=System)
    n, m = system.state_dim, system.input_dim
    topology = _instantiate(cfg, "topology", expect=Topology)
    N = topology.num_agents
    known = {"state_dim": n, "input_dim": m, "num_agents": N}
    leader = _instantiate(cfg, "leader", known, Leader)
    critic = _instantiate(cfg, "critic", known, Critic)
    cost = _instantiate(cfg, "cost", known, Cost)
    learning = _instantiate(cfg, "learning", known, LearningLaw)
    uncertainty = _instantiate(cfg, "uncertainty", known)
    excitation = _instantiate(cfg, "excitation", known)
    integrator = _instantiate(cfg, "integrator", expect=Integrator)
    if (
        type(integrator).step is Integrator.step
    ):  # the base class itself, or a subclass without a scheme
        raise ConfigError(
            "integrator",
            f"{type(integrator).__name__} implements no step: use integrator=rk4 or euler, or a subclass "
            "of Integrator that defines step",
        )
    _preflight(s, n, m, N, critic, learning)

    field = ClosedLoop(
        system,
        topology,
        leader,
        critic,
        cost,
        learning,
        uncertainty,
        excitation,
        regressor=auto_regressor(critic) if learning.regressor == "auto" else learning.regressor,
        sparse=auto_sparse(topology) if s.sim.sparse == "auto" else s.sim.sparse,
        dtype=s.sim.torch_dtype,
        device=s.top.device,
    )
    generator = torch.Generator().manual_seed(s.top.seed)
    x_init = initial_states(s.init.state, s.batch.size, N, n, generator)
    with _named(cfg, "critic"):  # init.weights, read through the critic's init_weights
        params_init = critic.initial_params(s.batch.size, N)
    config = OmegaConf.to_container(cfg, resolve=True)
    settings = _sim_settings(s)
    return Experiment(field, x_init, params_init, integrator, settings, config)
