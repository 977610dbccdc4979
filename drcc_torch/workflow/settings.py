"""The plain settings of a run, described once (DESIGN §5): one dataclass per config group.

``sim``, ``metrics``, ``batch``, ``init`` and the top-level keys (``seed``, ``device``, ``torch_threads``,
``progress``, ``resume``) hold numbers, flags and names rather than components. Each dataclass checks its
own fields on construction and raises a :class:`~drcc_torch.errors.ConfigError` naming the full key
(``sim.dt``, ``seed``); :func:`drcc_torch.workflow.config.read_settings` builds them from a config. The
defaults live in ``conf/config.yaml`` only: a key missing from the config is an error, except
``progress`` and ``resume``, which a hand-made config may leave out. A key that a group does not know (a
typo added with ``+``: ``+sim.tfinal=2``) is an error too, with the closest known key suggested
(:meth:`ConfigGroup.refuse_unknown`); known are the fields and what ``conf/config.yaml`` declares.
"""

from __future__ import annotations

import difflib
import functools
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any, ClassVar

import torch
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from drcc_torch.errors import ConfigError
from drcc_torch.checks import boolean, integer, non_negative, one_of, positive
from drcc_torch.sim.baselines import NAMES as BASELINES

__all__ = [
    "DTYPES",
    "ConfigGroup",
    "SimConfig",
    "MetricsConfig",
    "BatchConfig",
    "InitConfig",
    "AblationConfig",
    "TopLevelConfig",
    "CheckpointConfig",
    "PlotsConfig",
    "PLOT_WIDTH_RANGE",
    "plot_width",
    "Settings",
    "ABLATION_AUTO_MAX",
    "DEVICE_TYPES",
    "COMPONENT_GROUPS",
    "STEP_TOLERANCE",
    "shipped_keys",
    "OPTIMIZABLE",
    "integer_keys",
]

#: ``ablation.frozen=auto`` runs the frozen-critic ablation up to this batch size (it doubles the batch, which
#: costs little where per-operation overhead dominates: docs/performance.md)
ABLATION_AUTO_MAX = 64

DTYPES = {"float64": torch.float64, "float32": torch.float32}

#: the device types a run may use (``device``): ``meta`` and the like hold no numbers
DEVICE_TYPES = ("cpu", "cuda", "mps")
#: the largest ``seed``: torch seeds its generators with 64 bits
SEED_MAX = 2**64 - 1

#: the top-level keys that are component groups, built by :mod:`drcc_torch.workflow.config` (and Hydra's own)
COMPONENT_GROUPS = (
    "system",
    "topology",
    "leader",
    "critic",
    "cost",
    "learning",
    "uncertainty",
    "excitation",
    "integrator",
    "logger",
    "hydra",
)

#: ``figures=auto`` draws a run's figures up to this many followers: one line per follower and panel, so
#: thousands of followers take minutes and gigabytes to draw
FIGURES_AUTO_MAX_AGENTS = 64

#: what ``optimized_metric`` may name: the final scalars (HPARAMS, ``final_metrics`` in
#: :mod:`drcc_torch.workflow.train`) that every run has, whatever its components and ablations: the worst
#: tracking error after ``metrics.settle_time`` (the max over batch elements and followers), each metric's
#: mean over batch elements and followers, and the share of batch elements that diverged
OPTIMIZABLE = (
    "final/tracking_error_max_after_settle_worst",
    *(
        f"final/{name}"
        for name in (
            "tracking_error_max_after_settle",
            "tracking_error_final",
            "consensus_error_final",
            "iae",
            "control_energy",
            "running_cost",
            "hjb_residual_final",
            "bound_violation_rate",
            "bound_excess_max",
            "safeguard_rate",
            "control_peak",
            "weight_travel",
        )
    ),
    "final/diverged_fraction",
)

#: ``sim.t_final / sim.dt`` must be a whole number of steps to this relative tolerance
STEP_TOLERANCE = 1e-9

Check = Callable[[str, Any], Any]


# -- checks: (key, value) -> the value as the run uses it, or a ConfigError naming key ----------------


def _integer(minimum: int, maximum: int | None = None) -> Check:
    return lambda key, value: integer(key, value, minimum, maximum)


def _auto_or_flag(key: str, value: Any) -> bool | str:
    if value != "auto" and not isinstance(value, bool):
        raise ConfigError(key, f"must be auto, true or false, got {value!r}")
    return value


def _slice_bytes(key: str, value: Any) -> int | str | None:
    """``auto``, ``null`` (no slices) or a positive whole number of bytes."""
    if value is None or value == "auto":
        return value
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(key, f"must be auto, null or a positive number of bytes, got {value!r}")
    return value


def _dtype(key: str, value: Any) -> str:
    if not isinstance(value, str) or value not in DTYPES:
        raise ConfigError(key, f"must be one of {sorted(DTYPES)}, got {value!r}")
    return value


@functools.lru_cache(maxsize=1)
def shipped_keys() -> dict[str, frozenset[str]]:
    """The keys the package's ``conf/config.yaml`` declares: ``""`` the top level's, and each group's
    (``"sim"``: ``t_final``, ``dt``, …). Keys read elsewhere than here (``overwrite``, ``checkpoint``) are
    known through it; empty where the file cannot be read."""
    try:
        path = Path(str(resources.files("drcc_torch.conf"))) / "config.yaml"
    except (ModuleNotFoundError, TypeError):
        path = Path(__file__).resolve().parents[2] / "conf" / "config.yaml"
    try:
        node = OmegaConf.load(path)
    except (OSError, OmegaConfBaseException):
        return {}
    if not isinstance(node, DictConfig):
        return {}
    tree = OmegaConf.to_container(
        node, resolve=False
    )  # keys only: Hydra's ${now:...} stays unresolved
    keys = {"": frozenset(str(k) for k in tree if k != "defaults")}
    keys.update(
        {str(k): frozenset(str(c) for c in v) for k, v in tree.items() if isinstance(v, dict)}
    )
    return keys


def _device(key: str, value: Any) -> torch.device:
    """A device of :data:`DEVICE_TYPES` that this machine has (``cuda:1`` needs two GPUs)."""
    allowed = f"allowed: {', '.join(DEVICE_TYPES)} (cuda:INDEX for one of several GPUs)"
    try:
        device = torch.device(value)
    except (RuntimeError, TypeError, ValueError):
        raise ConfigError(key, f"{value!r} is not a device; {allowed}") from None
    if device.type not in DEVICE_TYPES:
        raise ConfigError(key, f"cannot run on {device.type!r}; {allowed}")
    if device.type == "cuda" and device.index is not None:
        count = torch.cuda.device_count()
        if device.index >= count:
            raise ConfigError(key, f"cannot use {value!r}: this machine has {count} CUDA device(s)")
    if device.type == "mps" and not torch.backends.mps.is_available():
        raise ConfigError(key, f"cannot use {value!r}: MPS is not available on this machine")
    try:
        torch.empty(0, device=device)
    except (RuntimeError, TypeError, AssertionError) as exc:
        raise ConfigError(key, f"cannot use device {value!r}: {str(exc).splitlines()[0]}") from None
    return device


def _non_finite(value: Any) -> Any:
    """The first number in ``value`` (a number, or lists and mappings of them) that is inf or nan, else None."""
    if isinstance(value, dict):
        value = list(value.values())
    if isinstance(value, (list, tuple)):
        for item in value:
            bad = _non_finite(item)
            if bad is not None:
                return bad
        return None
    if isinstance(value, (int, float)) and not isinstance(value, bool) and not math.isfinite(value):
        return value
    return None


def _finite_entries(key: str, value: Any) -> Any:
    """Every number in ``value`` finite; its shape is left to the reader (see :class:`InitConfig`)."""
    bad = _non_finite(value)
    if bad is not None:
        raise ConfigError(key, f"entries must be finite numbers, got {bad!r} in {value!r}")
    return value


def _run_folder(key: str, value: Any) -> str | None:
    if value is not None and not isinstance(value, str):
        raise ConfigError(key, f"must be null, auto or a run folder, got {value!r}")
    return value


def module_names(key: str, value: Any) -> tuple[str, ...]:
    """A module name or a list of them (``trust``)."""
    items = [] if value is None else [value] if isinstance(value, str) else value
    if not isinstance(items, (list, tuple)) or not all(
        isinstance(v, str) and v.strip() for v in items
    ):
        raise ConfigError(key, f"must be a module name or a list of them, got {value!r}")
    return tuple(v.strip() for v in items)


def _baselines(key: str, value: Any) -> tuple[str, ...] | str:
    if value == "auto":
        return value
    if isinstance(value, str) or not isinstance(value, (list, tuple)):
        raise ConfigError(key, f"must be auto or a list of {', '.join(BASELINES)}, got {value!r}")
    for name in value:
        one_of(key, name, BASELINES)
    return tuple(value)


def _seconds_or_off(key: str, value: Any) -> float | None:
    """``null`` or 0: off; else a positive finite number of (simulated) seconds."""
    if value is None:
        return None
    return non_negative(key, value) or None


def _optimized_metric(key: str, value: Any) -> str | None:
    """``null``, or one of :data:`OPTIMIZABLE` (the closest suggested)."""
    if value is None or (isinstance(value, str) and value in OPTIMIZABLE):
        return value
    close = difflib.get_close_matches(str(value), OPTIMIZABLE, n=1)
    hint = f"; did you mean {close[0]}?" if close else ""
    raise ConfigError(
        key,
        f"must be null or a final scalar every run logs ({', '.join(OPTIMIZABLE)}), got {value!r}{hint}",
    )


#: the figures' widths ``plots.width`` accepts, in inches: narrower leaves the panels no room beside their
#: labels, wider only makes large images
PLOT_WIDTH_RANGE = (2.0, 20.0)


def plot_width(key: str, value: Any) -> float:
    """A width in inches within :data:`PLOT_WIDTH_RANGE`."""
    low, high = PLOT_WIDTH_RANGE
    width = positive(key, value)
    if not low <= width <= high:
        raise ConfigError(key, f"must be between {low:g} and {high:g} inches, got {value!r}")
    return width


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

    @classmethod
    def known_names(cls) -> list[str]:
        """The names this group knows: its fields and what the package's ``conf/config.yaml`` declares in it
        (:func:`shipped_keys`; keys other modules read, such as ``overwrite``)."""
        return sorted({f.name for f in fields(cls)} | shipped_keys().get(cls.group, frozenset()))

    @classmethod
    def refuse_unknown(
        cls, present: Iterable[str], others: Iterable[str] = (), nested: Iterable[str] = ()
    ) -> None:
        """A :class:`ConfigError` naming the first key of ``present`` (the names in this group of a config)
        that is neither one of :meth:`known_names` nor of ``others`` (at the top level: the groups); it
        suggests the closest known name, else the closest of the full keys ``nested`` by their last part
        (``+tfinal=2``: ``sim.t_final``)."""
        known = sorted({*cls.known_names(), *others})
        for name in present:
            if name in known:
                continue
            close = [cls.key(k) for k in difflib.get_close_matches(name, known, n=1)]
            if not close:
                leaves = {k.rsplit(".", 1)[-1]: k for k in nested}
                close = [leaves[k] for k in difflib.get_close_matches(name, list(leaves), n=1)]
            hint = f"; did you mean {close[0]}?" if close else ""
            if cls.group:
                raise ConfigError(
                    cls.key(name), f"is not a {cls.group} setting (known: {', '.join(known)}){hint}"
                )
            raise ConfigError(
                name, f"is not a top-level setting or config group (see conf/config.yaml){hint}"
            )


@dataclass
class SimConfig(ConfigGroup):
    """``sim``: the horizon ``t_final`` and step ``dt`` (both positive, ``dt ≤ t_final``, ``t_final / dt``
    a whole number of steps to :data:`STEP_TOLERANCE`), a recorded point
    every ``log_every`` steps, the ∞-norm ``divergence_bound`` that freezes a batch element,
    ``compile`` (``torch.compile`` the hot path: ``auto`` | true | false), ``dtype`` (``float64`` | ``float32``), ``sparse``
    (``auto`` | true | false: edge-list neighbour sums) and ``slice_bytes`` (``auto`` | null | bytes: the largest
    share of the loop state of one compiled call on the CPU, :mod:`drcc_torch.sim.engine.slices`) and ``trace`` (true |
    false: an eager run replays its step from a trace, :mod:`drcc_torch.sim.engine.traced`); the last two are missing
    from configs saved before they existed, hence defaults."""

    group: ClassVar[str] = "sim"
    t_final: float = _setting(positive)
    dt: float = _setting(positive)
    log_every: int = _setting(_integer(1))
    divergence_bound: float = _setting(positive)
    compile: bool | str = _setting(_auto_or_flag)
    dtype: str = _setting(_dtype)
    sparse: bool | str = _setting(_auto_or_flag)
    slice_bytes: int | str | None = _setting(_slice_bytes, default="auto")
    trace: bool = _setting(boolean, default=True)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.dt > self.t_final:
            raise ConfigError(
                self.key("dt"), f"must not exceed sim.t_final ({self.t_final}), got {self.dt}"
            )
        steps = (
            self.t_final / self.dt
        )  # the run takes round(steps) steps: refuse one that would miss t_final
        if abs(steps - round(steps)) > STEP_TOLERANCE * steps:
            fewer, more = math.floor(steps), math.ceil(steps)
            raise ConfigError(
                self.key("dt"),
                f"must divide sim.t_final ({self.t_final:g}) into a whole number of steps, got {self.dt:g} "
                f"({steps:.6g} steps); the nearest that do: {self.t_final / more:.6g} ({more} steps) or "
                f"{self.t_final / fewer:.6g} ({fewer} step{'s' if fewer > 1 else ''})",
            )

    @property
    def torch_dtype(self) -> torch.dtype:
        return DTYPES[self.dtype]


@dataclass
class MetricsConfig(ConfigGroup):
    """``metrics``: ``settle_time``, the start of the window of ``tracking_error_max_after_settle`` and of
    ``running_cost``.

    A ``settle_time`` beyond ``sim.t_final`` is allowed (short test and smoke runs keep the default 10 s):
    the window is then empty, ``tracking_error_max_after_settle`` has no value (nan; ``null`` in
    results.json), ``running_cost`` is 0, and the run says so at its end.
    """

    group: ClassVar[str] = "metrics"
    settle_time: float = _setting(non_negative)


@dataclass
class BatchConfig(ConfigGroup):
    """``batch``: ``size``, the number of scenarios run at once."""

    group: ClassVar[str] = "batch"
    size: int = _setting(_integer(1))


@dataclass
class InitConfig(ConfigGroup):
    """``init``: the critic's initial ``weights`` (a scalar, a list of length ``p`` or an ``(N, p)`` nested
    list) and the followers' initial ``state`` (an ``(N, n)`` or ``(B, N, n)`` list, or a range
    ``[low, high]``). Every number in them must be finite (checked here: an infinite range would draw nan).
    Their shapes depend on the built components, so each is checked once by its reader: ``weights`` by the
    critic it is interpolated into (``init_weights: ${init.weights}``), ``state`` by
    :func:`~drcc_torch.sim.experiment.initial_states`."""

    group: ClassVar[str] = "init"
    weights: Any = _setting(_finite_entries)
    state: Any = _setting(_finite_entries)


@dataclass
class AblationConfig(ConfigGroup):
    """``ablation``: ``frozen`` (``auto`` | true | false) runs every scenario a second time, in the same
    batch, with the critic frozen at its initial parameters, and reports its metrics as ``metrics_frozen``;
    ``baselines`` (``auto`` | a list of :data:`~drcc_torch.sim.baselines.NAMES`, ``[]`` for none) runs the
    same scenarios after the run under controllers that need no learning, reported as
    ``metrics_baseline.<name>``. ``auto``: every ablation and baseline for batches of at most
    :data:`ABLATION_AUTO_MAX`. Missing from configs saved before they existed, hence defaults."""

    group: ClassVar[str] = "ablation"
    frozen: bool | str = _setting(_auto_or_flag, default="auto")
    baselines: tuple[str, ...] | str = _setting(_baselines, default="auto")

    def enabled(self, batch_size: int) -> bool:
        return batch_size <= ABLATION_AUTO_MAX if self.frozen == "auto" else bool(self.frozen)

    def baselines_for(self, batch_size: int) -> tuple[str, ...]:
        """The baselines a run of ``batch_size`` elements runs after it (:mod:`drcc_torch.sim.baselines`)."""
        if self.baselines == "auto":
            return BASELINES if batch_size <= ABLATION_AUTO_MAX else ()
        return self.baselines


@dataclass
class TopLevelConfig(ConfigGroup):
    """The top-level keys: ``seed`` (0 to :data:`SEED_MAX`), ``device`` (one of :data:`DEVICE_TYPES` that this machine has),
    ``torch_threads`` (≥ 1), ``progress`` (the progress bar), ``figures`` (``auto``: for a single run of at most
    :data:`FIGURES_AUTO_MAX_AGENTS` followers, not for a multirun's jobs; true; false), ``resume`` (null, or a run folder to
    continue) and ``optimized_metric`` (one of :data:`OPTIMIZABLE`, the value Hydra's task returns to an
    optimising sweeper, or null: nothing; missing from configs saved before it existed, hence null)."""

    def draws_figures(self, num_agents: int, multirun: bool = False) -> bool:
        """Whether a run of ``num_agents`` followers draws its figures; ``multirun``: the run is a job of a
        multirun, which ``figures=auto`` leaves to the sweep's summary and ``drcc-plot``."""
        if self.figures == "auto":
            return not multirun and num_agents <= FIGURES_AUTO_MAX_AGENTS
        return bool(self.figures)

    seed: int = _setting(_integer(0, SEED_MAX))
    device: torch.device = _setting(_device)
    torch_threads: int = _setting(_integer(1))
    progress: bool = _setting(boolean, default=True)
    figures: bool | str = _setting(_auto_or_flag, default="auto")
    resume: str | None = _setting(_run_folder, default=None)
    overwrite: bool = _setting(boolean, default=False)
    trust: tuple[str, ...] = _setting(module_names, default=())
    optimized_metric: str | None = _setting(_optimized_metric, default=None)


@dataclass
class CheckpointConfig(ConfigGroup):
    """``checkpoint``: ``every``, the simulated seconds between checkpoints written during a run (``null``
    or 0: only at the end). Missing from configs saved before it existed, hence a default."""

    group: ClassVar[str] = "checkpoint"
    every: float | None = _setting(_seconds_or_off, default=10.0)


def integer_keys() -> tuple[str, ...]:
    """The settings that hold whole numbers: ``seed``, ``torch_threads``, ``batch.size``, ``sim.log_every``."""
    groups = (SimConfig, MetricsConfig, BatchConfig, InitConfig, AblationConfig, CheckpointConfig)
    return tuple(
        cls.key(f.name) for cls in (*groups, TopLevelConfig) for f in fields(cls) if f.type == "int"
    )


@dataclass
class PlotsConfig(ConfigGroup):
    """``plots``: how a run's figures are drawn (:mod:`drcc_torch.workflow.plots`): ``width``, the printed width
    in inches (within :data:`PLOT_WIDTH_RANGE`; fonts scale with it, :func:`~drcc_torch.workflow.style.font_sizes`),
    ``titles`` (true: each figure names what it shows above it; false: none, for a paper's captions), and
    ``background`` (whether a single run of ``drcc-train`` draws its figures in a process of its own after its
    results are written, so that the command returns at once: true; false; ``auto``: when it prints to a
    terminal; :mod:`~drcc_torch.workflow.draw`). Missing from configs saved before they existed, hence
    defaults."""

    group: ClassVar[str] = "plots"
    width: float = _setting(plot_width, default=7.0)
    titles: bool = _setting(boolean, default=True)
    background: bool | str = _setting(_auto_or_flag, default="auto")


@dataclass(frozen=True)
class Settings:
    """Every plain setting of a config, checked."""

    sim: SimConfig
    metrics: MetricsConfig
    batch: BatchConfig
    init: InitConfig
    ablation: AblationConfig
    checkpoint: CheckpointConfig
    top: TopLevelConfig
    plots: PlotsConfig = field(default_factory=lambda: PlotsConfig())
