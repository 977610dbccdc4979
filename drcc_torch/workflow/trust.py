"""What a run folder may make the package do: the classes its config names, and whether it is the run a
command continues.

A run folder's config is instantiated by ``resume=``, ``scripts/evaluate.py`` and ``load_run``; each
``_target_`` in it must be one of the package's own classes or lie in a module the user names
(``trust=[my_systems]`` on the command line, ``load_run(dir, trust=["my_systems"])``): a folder made by
someone else cannot call ``builtins.open`` or ``os.system`` through a config.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence

from omegaconf import DictConfig, ListConfig, OmegaConf

from drcc_torch.errors import ConfigError

__all__ = ["check_targets", "untrusted_targets", "config_diff", "PACKAGE"]

#: the package's own modules: always trusted
PACKAGE = "drcc_torch"


def _plain(config: object) -> object:
    if isinstance(config, (DictConfig, ListConfig)):
        return OmegaConf.to_container(config, resolve=False)
    return config


def _targets(node: object, path: str = "") -> Iterator[tuple[str, str]]:
    if isinstance(node, Mapping):
        for key, value in node.items():
            where = f"{path}.{key}" if path else str(key)
            if key == "_target_":
                yield path or "<top>", str(value)
            else:
                yield from _targets(value, where)
    elif isinstance(node, (list, tuple)):
        for i, value in enumerate(node):
            yield from _targets(value, f"{path}[{i}]")


def _allowed(target: str, trusted: Sequence[str]) -> bool:
    return any(target == m or target.startswith(m + ".") for m in (PACKAGE, *trusted))


def untrusted_targets(config: object, trusted: Iterable[str] = ()) -> list[tuple[str, str]]:
    """``(key, _target_)`` of every class ``config`` names outside the package and ``trusted`` modules."""
    trusted = tuple(trusted)
    return [(key, t) for key, t in _targets(_plain(config)) if not _allowed(t, trusted)]


def check_targets(config: object, trusted: Iterable[str], source: str) -> None:
    """Refuses (one line, naming the key) a config from ``source`` (a run folder) that names a class
    outside the package and the ``trusted`` modules."""
    bad = untrusted_targets(config, trusted)
    if bad:
        key, target = bad[0]
        module = target.rsplit(".", 1)[0]
        raise ConfigError(
            "trust", f"{source} names {key}._target_={target}, outside drcc_torch; refused "
                     f"(pass trust=[{module}] if you trust that folder's code)"
        )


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
