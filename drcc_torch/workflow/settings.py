"""The plain settings of a run, described once (DESIGN §5): one dataclass per config group.

``sim``, ``metrics``, ``batch``, ``init`` and the top-level keys (``seed``, ``device``, ``torch_threads``,
``progress``, ``resume``) hold numbers, flags and names rather than components. Each dataclass checks its
own fields on construction and raises a :class:`~drcc_torch.errors.ConfigError` naming the full key
(``sim.dt``, ``seed``); :func:`drcc_torch.workflow.config.read_settings` builds them from a config. The
defaults live in ``conf/config.yaml`` only: a key missing from the config is an error, except
``progress`` and ``resume``, which a hand-made config may leave out.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar

import torch

from drcc_torch.errors import ConfigError
from drcc_torch.models.matrices import is_number

__all__ = [
    "DTYPES", "ConfigGroup", "SimConfig", "MetricsConfig", "BatchConfig", "InitConfig", "AblationConfig",
    "TopLevelConfig", "Settings", "ABLATION_AUTO_MAX",
]

#: ``ablation.frozen=auto`` runs the frozen-critic ablation up to this batch size (it doubles the batch, which
#: costs little where per-operation overhead dominates: docs/performance.md)
ABLATION_AUTO_MAX = 64

DTYPES = {"float64": torch.float64, "float32": torch.float32}

Check = Callable[[str, Any], Any]


# -- checks: (key, value) -> the value as the run uses it, or a ConfigError naming key ----------------


def _finite(key: str, value: Any) -> float:
    if not is_number(value) or not math.isfinite(value):
        raise ConfigError(key, f"must be a finite number, got {value!r}")
    return float(value)


def _positive(key: str, value: Any) -> float:
    number = _finite(key, value)
    if number <= 0:
        raise ConfigError(key, f"must be positive, got {number!r}")
    return number


def _non_negative(key: str, value: Any) -> float:
    number = _finite(key, value)
    if number < 0:
        raise ConfigError(key, f"must be non-negative, got {number!r}")
    return number


def _integer(minimum: int) -> Check:
    def check(key: str, value: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise ConfigError(key, f"must be an integer >= {minimum}, got {value!r}")
        return value

    return check


def _flag(key: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(key, f"must be true or false, got {value!r}")
    return value


def _auto_or_flag(key: str, value: Any) -> bool | str:
    if value != "auto" and not isinstance(value, bool):
        raise ConfigError(key, f"must be auto, true or false, got {value!r}")
    return value


def _dtype(key: str, value: Any) -> str:
    if not isinstance(value, str) or value not in DTYPES:
        raise ConfigError(key, f"must be one of {sorted(DTYPES)}, got {value!r}")
    return value


def _device(key: str, value: Any) -> torch.device:
    try:
        device = torch.device(value)
        torch.empty(0, device=device)
    except (RuntimeError, TypeError, AssertionError) as exc:
        raise ConfigError(key, f"cannot use device {value!r}: {str(exc).splitlines()[0]}") from None
    return device


def _run_folder(key: str, value: Any) -> str | None:
    if value is not None and not isinstance(value, str):
        raise ConfigError(key, f"must be null or a run folder, got {value!r}")
    return value


def _checked_by_reader(key: str, value: Any) -> Any:
    """A value whose check needs the sizes of the built components; its reader checks it (see the field)."""
    return value


def _setting(check: Check, **kw: Any) -> Any:
    """A dataclass field checked by ``check`` on construction."""
    return field(metadata={"check": check}, **kw)


# -- the groups ----------------------------------------------------------------------------------------


@dataclass
class ConfigGroup:
    """Runs every field's check on construction; errors name ``{group}.{field}``."""

    group: ClassVar[str] = ""

    def __post_init__(self) -> None:
        for f in fields(self):
            setattr(self, f.name, f.metadata["check"](self.key(f.name), getattr(self, f.name)))

    @classmethod
    def key(cls, name: str) -> str:
        """The config key of field ``name``."""
        return f"{cls.group}.{name}" if cls.group else name


@dataclass
class SimConfig(ConfigGroup):
    """``sim``: the horizon ``t_final`` and step ``dt`` (both positive, ``dt ≤ t_final``), a recorded point
    every ``log_every`` steps, the ∞-norm ``divergence_bound`` that freezes a batch element,
    ``compile`` (``torch.compile`` the hot path), ``dtype`` (``float64`` | ``float32``) and ``sparse``
    (``auto`` | true | false: edge-list neighbour sums)."""

    group: ClassVar[str] = "sim"
    t_final: float = _setting(_positive)
    dt: float = _setting(_positive)
    log_every: int = _setting(_integer(1))
    divergence_bound: float = _setting(_positive)
    compile: bool = _setting(_flag)
    dtype: str = _setting(_dtype)
    sparse: bool | str = _setting(_auto_or_flag)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.dt > self.t_final:
            raise ConfigError(self.key("dt"), f"must not exceed sim.t_final ({self.t_final}), got {self.dt}")

    @property
    def torch_dtype(self) -> torch.dtype:
        return DTYPES[self.dtype]


@dataclass
class MetricsConfig(ConfigGroup):
    """``metrics``: ``settle_time``, the start of the window of ``tracking_error_max_after_settle``."""

    group: ClassVar[str] = "metrics"
    settle_time: float = _setting(_non_negative)


@dataclass
class BatchConfig(ConfigGroup):
    """``batch``: ``size``, the number of scenarios run at once."""

    group: ClassVar[str] = "batch"
    size: int = _setting(_integer(1))


@dataclass
class InitConfig(ConfigGroup):
    """``init``: the critic's initial ``weights`` (a scalar, a list of length ``p`` or an ``(N, p)`` nested
    list) and the followers' initial ``state`` (an ``(N, n)`` or ``(B, N, n)`` list, or a range
    ``[low, high]``). Their shapes depend on the built components, so each is checked once by its reader:
    ``weights`` by the critic it is interpolated into (``init_weights: ${init.weights}``), ``state`` by
    :func:`~drcc_torch.sim.experiment.initial_states`."""

    group: ClassVar[str] = "init"
    weights: Any = _setting(_checked_by_reader)
    state: Any = _setting(_checked_by_reader)


@dataclass
class AblationConfig(ConfigGroup):
    """``ablation``: ``frozen`` (``auto`` | true | false) runs every scenario a second time, in the same
    batch, with the critic frozen at its initial parameters, and reports its metrics as ``metrics_frozen``;
    ``auto``: for batches of at most :data:`ABLATION_AUTO_MAX`. Missing from configs saved before it
    existed, hence a default."""

    group: ClassVar[str] = "ablation"
    frozen: bool | str = _setting(_auto_or_flag, default="auto")

    def enabled(self, batch_size: int) -> bool:
        return batch_size <= ABLATION_AUTO_MAX if self.frozen == "auto" else bool(self.frozen)


@dataclass
class TopLevelConfig(ConfigGroup):
    """The top-level keys: ``seed`` (≥ 0), ``device`` (any device torch can create tensors on),
    ``torch_threads`` (≥ 1), ``progress`` (the progress bar) and ``resume`` (null, or a run folder to
    continue)."""

    seed: int = _setting(_integer(0))
    device: torch.device = _setting(_device)
    torch_threads: int = _setting(_integer(1))
    progress: bool = _setting(_flag, default=True)
    resume: str | None = _setting(_run_folder, default=None)


@dataclass(frozen=True)
class Settings:
    """Every plain setting of a config, checked."""

    sim: SimConfig
    metrics: MetricsConfig
    batch: BatchConfig
    init: InitConfig
    ablation: AblationConfig
    top: TopLevelConfig
