"""What a run folder may make the package do: the classes its config names, and whether it is the run a
command continues.

A run folder's config is instantiated by ``resume=``, ``scripts/evaluate.py`` and ``load_run``. Each
``_target_`` in it is looked up the way Hydra will look it up, and the object it names must be

- a class (or a classmethod of one, such as ``Cost.from_spec``), not a function or any other object;
- defined in the package or in a module the user names (``trust=[my_systems]`` on the command line,
  ``load_run(dir, trust=["my_systems"])``), reached without passing through another module's attribute
  (``drcc_torch.workflow.io.np.savetxt`` is numpy's function, not the package's);
- a subclass of its component's base (:func:`component_bases`: a ``system`` a
  :class:`~drcc_torch.models.systems.System`, ...), or of ``torch.nn.Module`` for the parts nested in a
  component (``critic.net``).

The config is checked with its interpolations resolved (``${oc.create:...}`` can make a ``_target_``); one
that does not resolve is refused. Only a module name that the target starts with is ever imported by the
check. So a folder made by someone else cannot call ``builtins.open``, ``numpy.savetxt`` or ``os.system``.
"""

from __future__ import annotations

import importlib
import inspect

from collections.abc import Iterable, Iterator, Mapping, Sequence
from types import ModuleType

from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from drcc_torch.errors import ConfigError

__all__ = [
    "check_targets",
    "untrusted_targets",
    "component_bases",
    "folder_overrides",
    "command_trust",
    "config_diff",
    "PACKAGE",
]

#: the package's own modules: always trusted
PACKAGE = "drcc_torch"


def component_bases() -> dict[str, type]:
    """The base class of each component the experiment builds from a top-level key (``drcc_torch.workflow.config``)."""
    from drcc_torch.models.cost import Cost
    from drcc_torch.models.critics.base import Critic
    from drcc_torch.models.excitation import Excitation
    from drcc_torch.models.leaders import Leader
    from drcc_torch.models.learning import LearningLaw
    from drcc_torch.models.systems import System
    from drcc_torch.models.topology import Topology
    from drcc_torch.models.uncertainty import Uncertainty
    from drcc_torch.sim.integrators import Integrator
    from drcc_torch.workflow.loggers import Logger

    return {
        "system": System,
        "topology": Topology,
        "leader": Leader,
        "critic": Critic,
        "cost": Cost,
        "learning": LearningLaw,
        "uncertainty": Uncertainty,
        "excitation": Excitation,
        "integrator": Integrator,
        "logger": Logger,
    }


class _Refused(Exception):
    """Why one ``_target_`` is refused (the message's tail)."""


def _resolved(config: object, source: str) -> object:
    """``config`` as plain containers with its interpolations resolved; one that does not resolve is refused."""
    if not isinstance(config, (DictConfig, ListConfig)):
        config = OmegaConf.create(config) if isinstance(config, (Mapping, list, tuple)) else config
    if not isinstance(config, (DictConfig, ListConfig)):
        return config
    try:
        return OmegaConf.to_container(config, resolve=True)
    except OmegaConfBaseException as exc:
        key = getattr(exc, "full_key", None) or "?"
        raise ConfigError(
            "trust",
            f"{source}: {key}: an interpolation that does not resolve "
            f"({str(exc).splitlines()[0]}); refused",
        ) from None


def _targets(node: object, path: str = "") -> Iterator[tuple[str, object]]:
    if isinstance(node, Mapping):
        for key, value in node.items():
            where = f"{path}.{key}" if path else str(key)
            if key == "_target_":
                yield path or "<top>", value
            else:
                yield from _targets(value, where)
    elif isinstance(node, (list, tuple)):
        for i, value in enumerate(node):
            yield from _targets(value, f"{path}[{i}]")


def _within(name: str, modules: Sequence[str]) -> bool:
    return any(name == m or name.startswith(m + ".") for m in modules)


def _locate(target: str) -> object:
    """The object ``target`` names, found as Hydra's ``_locate`` finds it (an attribute first, else the submodule),
    refusing a step that reaches a module through another module's attribute."""
    parts = target.split(".")
    if not all(part.isidentifier() for part in parts):
        raise _Refused("is not a dotted name")
    try:
        obj: object = importlib.import_module(parts[0])
        for m in range(1, len(parts)):
            dotted = ".".join(parts[: m + 1])
            try:
                obj = getattr(obj, parts[m])
            except AttributeError:
                if not isinstance(obj, ModuleType):
                    raise _Refused("names nothing") from None
                obj = importlib.import_module(dotted)
            if isinstance(obj, ModuleType) and obj.__name__ != dotted:
                raise _Refused(f"reaches module {obj.__name__} through an attribute")
    except ImportError as exc:
        raise _Refused(f"cannot be imported ({exc})") from None
    return obj


def _refusal(
    key: str, target: object, modules: Sequence[str], bases: dict[str, type]
) -> str | None:
    """Why the ``_target_`` at ``key`` may not be built, or ``None``."""
    if not isinstance(target, str):
        return f"is not a class name ({type(target).__name__})"
    if not _within(
        target, modules
    ):  # before importing anything: only the package's and the trusted modules
        return "lies outside drcc_torch"
    obj = _locate(target)
    if inspect.ismethod(obj) and isinstance(
        obj.__self__, type
    ):  # a classmethod: builds its class (Cost.from_spec)
        cls = obj.__self__
        if not _within(getattr(obj.__func__, "__module__", "") or "", modules):
            return f"is a method defined in {obj.__func__.__module__}"
    elif isinstance(obj, type):
        cls = obj
    else:
        return (
            "is a function, not a class"
            if callable(obj)
            else f"is a {type(obj).__name__}, not a class"
        )
    if not _within(cls.__module__, modules):
        return f"is {cls.__module__}.{cls.__qualname__}, outside drcc_torch"
    head = key.split(".")[0].split("[")[0]
    if head not in bases:
        return "is not under a component the experiment builds (" + ", ".join(bases) + ")"
    if key == head:
        base = bases[head]
    else:  # a component's own part (critic.net): a torch module
        import torch.nn

        base = torch.nn.Module
    if not issubclass(cls, base):
        return f"is not a {base.__module__}.{base.__qualname__}"
    return None


def untrusted_targets(
    config: object, trusted: Iterable[str] = (), source: str = "the config"
) -> list[tuple[str, str, str]]:
    """``(key, _target_, why)`` of every ``_target_`` of ``config`` (resolved) that may not be built: see the
    module docstring. ``trusted``: modules whose classes are allowed besides the package's."""
    modules = (PACKAGE, *trusted)
    bases = component_bases()
    bad = []
    for key, target in _targets(_resolved(config, source)):
        try:
            why = _refusal(key, target, modules, bases)
        except _Refused as exc:
            why = str(exc)
        if why is not None:
            bad.append((key, str(target), why))
    return bad


def check_targets(config: object, trusted: Iterable[str], source: str) -> None:
    """Refuses (one line, naming the key) a config from ``source`` (a run folder) with a ``_target_`` that may
    not be built (:func:`untrusted_targets`)."""
    bad = untrusted_targets(config, tuple(trusted), source)
    if bad:
        key, target, why = bad[0]
        hint = ""
        if why == "lies outside drcc_torch":
            hint = f" (pass trust=[{target.rsplit('.', 1)[0]}] if you trust that folder's code)"
        raise ConfigError(
            "trust", f"{source} names {key}._target_={target}, which {why}; refused{hint}"
        )


def folder_overrides(overrides: object, source: str) -> list[str]:
    """A run folder's saved overrides (``.hydra/overrides.yaml``) as a command may apply them. Refused, naming
    ``source`` and the override: anything but a list of override strings, a flag (``--config-dir=...``, which
    the command line would take as Hydra's own), and an override that reaches Hydra's node (``hydra.*``,
    ``group@hydra.callbacks=...``: Hydra runs callbacks and launchers before any check). ``trust=`` and
    ``resume=`` are dropped: which modules to trust is this command's own choice."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    if not isinstance(overrides, list) or not all(isinstance(o, str) for o in overrides):
        raise ConfigError(source, "not a list of overrides; refused")
    parser = OverridesParser.create()
    kept = []
    for text in overrides:
        if text.lstrip().startswith("-"):
            raise ConfigError(
                source, f"{text!r} is a command-line flag, which a run folder may not set; refused"
            )
        try:
            (override,) = parser.parse_overrides([text])
        except Exception as exc:  # Hydra's OverrideParseException and the grammar's own errors
            raise ConfigError(
                source, f"{text!r} is not an override ({str(exc).splitlines()[0]}); refused"
            ) from None
        where = [override.key_or_group, override.package or ""]
        if any(w == "hydra" or w.startswith(("hydra.", "hydra/")) or ".hydra" in w for w in where):
            raise ConfigError(
                source, f"{text!r} reaches Hydra's own config, which a run folder may not; refused"
            )
        if override.key_or_group not in ("trust", "resume"):
            kept.append(text)
    return kept


def command_trust(args: Sequence[str]) -> tuple[str, ...]:
    """The modules a command's own ``trust=`` override names (the last one given; none: ``()``)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    from drcc_torch.workflow.settings import module_names

    given = [a for a in args if a.split("=", 1)[0].lstrip("+") == "trust"]
    if not given:
        return ()
    try:
        (override,) = OverridesParser.create().parse_overrides(given[-1:])
    except Exception as exc:
        raise ConfigError("trust", str(exc).splitlines()[0]) from None
    return module_names("trust", override.value())


def _plain(config: object) -> object:
    if isinstance(config, (DictConfig, ListConfig)):
        return OmegaConf.to_container(config, resolve=False)
    return config


def _flat(node: object, path: str = "") -> dict[str, object]:
    if isinstance(node, Mapping):
        out: dict[str, object] = {}
        for key, value in node.items():
            out.update(_flat(value, f"{path}.{key}" if path else str(key)))
        return out or {path: {}}
    return {path: node}


def config_diff(a: object, b: object, ignore: Iterable[str] = ()) -> list[str]:
    """The keys (dotted, sorted) whose values differ between two configs, except those under ``ignore``."""
    fa, fb = _flat(_plain(a)), _flat(_plain(b))
    skip = tuple(ignore)
    keys = sorted(k for k in set(fa) | set(fb) if fa.get(k, "<absent>") != fb.get(k, "<absent>"))
    return [k for k in keys if not any(k == s or k.startswith(s + ".") for s in skip)]
