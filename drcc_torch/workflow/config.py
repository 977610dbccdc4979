"""The one place that reads a Hydra/OmegaConf config and turns it into plain objects (DESIGN §5).

Components with ``_target_`` are built by ``hydra.utils.instantiate``. A key whose value is ``???`` and
whose name the builder knows (``state_dim``, ``input_dim``, ``num_agents``) is filled from the system and
topology before instantiation, so a user's own class gets the sizes it asks for. Every bad value ends as
a :class:`~drcc_torch.errors.ConfigError` that names the key.
"""

from __future__ import annotations

import math
from typing import Any

import torch
from hydra.errors import InstantiationException
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from drcc_torch.models.cost import Cost
from drcc_torch.models.critics.base import Critic
from drcc_torch.sim.field import ClosedLoop, auto_regressor, auto_sparse
from drcc_torch.errors import ConfigError
from drcc_torch.sim.experiment import Experiment, initial_states
from drcc_torch.models.topology import Topology
from drcc_torch.sim.integrators import make_integrator
from drcc_torch.models.leaders import Leader
from drcc_torch.models.learning import LearningLaw
from drcc_torch.models.matrices import is_number
from drcc_torch.models.systems import System
from drcc_torch.sim.rollout import SimSettings

__all__ = ["build_experiment", "apply_runtime", "DTYPES"]

DTYPES = {"float64": torch.float64, "float32": torch.float32}


def _get(cfg: DictConfig, key: str) -> Any:
    try:
        value = OmegaConf.select(cfg, key, throw_on_missing=True)
    except OmegaConfBaseException as exc:
        raise ConfigError(key, f"cannot be read ({exc.msg if hasattr(exc, 'msg') else exc})") from None
    if value is None and OmegaConf.select(cfg, key, default="__absent__") == "__absent__":
        raise ConfigError(key, "is required but missing from the config")
    return OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value


def _number(cfg: DictConfig, key: str) -> float:
    value = _get(cfg, key)
    if not is_number(value) or not math.isfinite(value):
        raise ConfigError(key, f"must be a finite number, got {value!r}")
    return float(value)


def _integer(cfg: DictConfig, key: str, minimum: int = 1) -> int:
    value = _get(cfg, key)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ConfigError(key, f"must be an integer >= {minimum}, got {value!r}")
    return value


def _instantiate(cfg: DictConfig, key: str, known: dict[str, Any] | None = None, expect: type | None = None) -> Any:
    """``instantiate(cfg[key])`` with ``???`` sizes filled from ``known``; errors name ``key``; the result
    must be an instance of ``expect`` when given."""
    obj = _build(cfg, key, known)
    if expect is not None and not isinstance(obj, expect):
        raise ConfigError(key, f"_target_ must build a {expect.__module__}.{expect.__name__}, got {type(obj).__name__}")
    return obj


def _build(cfg: DictConfig, key: str, known: dict[str, Any] | None) -> Any:
    node = OmegaConf.select(cfg, key)
    if node is None or "_target_" not in node:
        raise ConfigError(key, "needs a _target_ naming the class to build")
    fill = {}
    for name, value in (known or {}).items():
        if name in node.keys() and OmegaConf.is_missing(node, name):
            fill[name] = value
    try:
        return instantiate(node, **fill)
    except ConfigError:
        raise
    except InstantiationException as exc:
        cause = exc.__cause__
        while cause is not None and not isinstance(cause, ConfigError) and cause.__cause__ is not None:
            cause = cause.__cause__
        if isinstance(cause, ConfigError):
            raise cause from None
        text = str(exc).splitlines()
        raise ConfigError(key, " ".join(line.strip() for line in text if line.strip() and "full_key" not in line)) from None
    except OmegaConfBaseException as exc:
        raise ConfigError(key, str(exc).splitlines()[0]) from None


def _sparse(value: Any, topology: Topology) -> bool:
    """``sim.sparse``: ``auto`` (:func:`~drcc_torch.sim.field.auto_sparse`), true or false."""
    if value == "auto":
        return auto_sparse(topology)
    if not isinstance(value, bool):
        raise ConfigError("sim.sparse", f"must be auto, true or false, got {value!r}")
    return value


def apply_runtime(cfg: DictConfig) -> None:
    """Sets torch's thread count (``torch_threads``) and the global seed (``seed``)."""
    threads = _integer(cfg, "torch_threads")
    if torch.get_num_threads() != threads:
        torch.set_num_threads(threads)
    torch.manual_seed(_integer(cfg, "seed", minimum=0))


def build_experiment(cfg: DictConfig) -> Experiment:
    """Builds the components named by ``cfg`` and the initial conditions of every batch element."""
    dtype_name = _get(cfg, "sim.dtype")
    if dtype_name not in DTYPES:
        raise ConfigError("sim.dtype", f"must be one of {sorted(DTYPES)}, got {dtype_name!r}")
    device = _get(cfg, "device")
    try:
        device = torch.device(device)
        torch.empty(0, device=device)
    except (RuntimeError, TypeError, AssertionError) as exc:
        raise ConfigError("device", f"cannot use device {device!r}: {str(exc).splitlines()[0]}") from None

    settings = SimSettings(
        t_final=_number(cfg, "sim.t_final"),
        dt=_number(cfg, "sim.dt"),
        log_every=_integer(cfg, "sim.log_every"),
        divergence_bound=_number(cfg, "sim.divergence_bound"),
        settle_time=_number(cfg, "metrics.settle_time"),
        compile=_get(cfg, "sim.compile"),
    )
    batch_size = _integer(cfg, "batch.size")
    seed = _integer(cfg, "seed", minimum=0)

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
    integrator = make_integrator(_get(cfg, "integrator.name"))

    field = ClosedLoop(
        system, topology, leader, critic, cost, learning, uncertainty, excitation,
        regressor=auto_regressor(critic) if learning.regressor == "auto" else learning.regressor,
        sparse=_sparse(_get(cfg, "sim.sparse"), topology), dtype=DTYPES[dtype_name], device=device,
    )
    generator = torch.Generator().manual_seed(seed)
    x_init = initial_states(_get(cfg, "init.state"), batch_size, N, n, generator)
    params_init = critic.initial_params(batch_size, N)
    return Experiment(field, x_init, params_init, integrator, settings, OmegaConf.to_container(cfg, resolve=True))
