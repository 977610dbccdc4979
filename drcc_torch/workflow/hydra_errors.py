"""Hydra's composition errors as one :class:`~drcc_torch.errors.ConfigError` each, the one place they are
translated: ``drcc_torch.compose`` raises it, the command line prints it in one line (exit status 2).

Hydra's own messages are long (the search path, a traceback) or give advice that is wrong here: a mistyped key
(``sim.tfinal=5``) is told to add itself with ``+``, which the settings check then refuses. Translated:

    critic=quadratc          critic: no option 'quadratc'; did you mean quadratic? (options: icnn, mlp, ...)
    system=double_integrator system: no option 'double_integrator' (options: ...); a config of your own, ...,
                             is found with --config-dir DIR (or hydra.searchpath)
    sim.tfinal=5             sim.tfinal: is not a sim setting (known: ...); did you mean sim.t_final?
    critic.hiden=3           critic.hiden: not in the config; did you mean critic.hidden?
"""

from __future__ import annotations

import difflib
import re

from hydra.errors import ConfigCompositionException, MissingConfigException
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import ConfigAttributeError, ConfigKeyError

from drcc_torch.errors import ConfigError
from drcc_torch.workflow.config import unknown_key_error

__all__ = ["config_error"]

_NOT_FOUND = re.compile(r"In '([^']+)': Could not find '([^']+)'")
_NOT_OVERRIDDEN = re.compile(r"Could not override '([^']+)'\.")
_APPEND = re.compile(r"To append to your config use \+(.+)$", re.MULTILINE)
#: the configs Hydra composes a run from: a missing option named there comes from the command line
_ROOTS = ("config", "hydra/config")


def config_error(exc: BaseException) -> ConfigError:
    """The :class:`ConfigError` that says what Hydra's ``exc`` (an error composing a config or parsing its
    overrides) means, in one line: a missing group option with the closest option and all of them, a key not
    in the config with the closest key, anything else as Hydra's first two lines (and its cause's first),
    under the key ``overrides``."""
    if isinstance(exc, MissingConfigException) and exc.missing_cfg_file:
        return _missing_option(exc)
    if isinstance(exc, ConfigCompositionException) and isinstance(
        exc.__cause__, (ConfigAttributeError, ConfigKeyError)
    ):
        missing = _NOT_OVERRIDDEN.match(str(exc))
        if missing is not None:
            return _missing_key(missing.group(1), exc.__cause__, _APPEND.search(str(exc)))
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()][:2]
    cause = [line.strip() for line in str(exc.__cause__ or "").splitlines() if line.strip()][:1]
    why = f" ({cause[0]})" if cause and cause[0] not in lines else ""
    return ConfigError("overrides", (" ".join(lines) or type(exc).__name__) + why)


def _missing_option(exc: MissingConfigException) -> ConfigError:
    """``critic=quadratc``: the group, the bad option, the closest option, every option on one line; where none
    is close, where a config of the user's is looked for."""
    group, _, option = str(exc.missing_cfg_file).rpartition("/")
    options = sorted(exc.options or [])
    where = _NOT_FOUND.search(str(exc))
    source = f" (named in {where.group(1)})" if where and where.group(1) not in _ROOTS else ""
    close = difflib.get_close_matches(option, options, n=1)
    listed = f"options: {', '.join(options)}" if options else f"{group} has no options"
    if close:
        return ConfigError(
            group or option, f"no option {option!r}{source}; did you mean {close[0]}? ({listed})"
        )
    return ConfigError(
        group or option,
        f"no option {option!r}{source} ({listed}); a config of your own, {exc.missing_cfg_file}.yaml, "
        "is found with --config-dir DIR (or hydra.searchpath)",
    )


def _missing_key(
    key: str, cause: ConfigAttributeError | ConfigKeyError, append: re.Match | None
) -> ConfigError:
    """``sim.tfinal=5``: a key the composed config lacks. In a settings group (``sim``, the top level ...) the
    settings check's own words, which a ``+`` would only lead to; elsewhere (a component's arguments, Hydra's
    node) the closest key of the config, else its parent's keys and how a new key is added."""
    missing = str(
        cause.full_key or key
    )  # the first part of ``key`` not there: ``simm`` of ``simm.t_final``
    checked = unknown_key_error(key) if missing == key else None
    if checked is not None:
        return checked
    root = cause.parent_node._get_root() if cause.parent_node is not None else None
    tree = OmegaConf.to_container(root, resolve=False) if isinstance(root, DictConfig) else {}
    paths = [p for p in _paths(tree) if key.startswith("hydra.") or not p.startswith("hydra")]
    parent, _, name = missing.rpartition(".")
    node = OmegaConf.select(root, parent, default=None) if parent and root is not None else root
    siblings = [str(k) for k in node.keys()] if isinstance(node, DictConfig) else []
    rest = key[len(missing) :]  # ``.t_final`` of ``simm.t_final``
    close = [
        c
        for c in (
            (f"{parent}." if parent else "") + s + rest
            for s in difflib.get_close_matches(name, siblings, n=1)
        )
        if not rest or c in paths
    ]
    if (
        not close and not rest
    ):  # a key elsewhere of that name: ``critic.t_final`` is ``sim.t_final``
        leaves = {p.rsplit(".", 1)[-1]: p for p in paths}
        close = [leaves[c] for c in difflib.get_close_matches(name, leaves, n=1)]
    if not close and (
        rest or not isinstance(node, DictConfig)
    ):  # the closest key, not a group above it
        groups = {
            p
            for p in paths
            if key.startswith(f"{p}.") and isinstance(OmegaConf.select(root, p), DictConfig)
        }
        close = difflib.get_close_matches(key, [p for p in paths if p not in groups], n=1)
    if close:
        return ConfigError(key, f"not in the config; did you mean {close[0]}?")
    if "." not in missing:  # a top-level key the settings check refuses, ``+`` or not
        return unknown_key_error(missing) or ConfigError(key, "not in the config")
    if not siblings:  # below a value, not a group of keys
        return ConfigError(key, "not in the config")
    line = append.group(1) if append else f"{key}=VALUE"
    return ConfigError(
        key,
        f"not in the config ({parent} has: {', '.join(siblings)}); a key the config lacks is added "
        f"with +{line}",
    )


def _paths(tree: object, prefix: str = "") -> list[str]:
    """Every dotted key of a config container, of nodes and of values (not inside lists)."""
    if not isinstance(tree, dict):
        return []
    out = []
    for k, v in tree.items():
        path = f"{prefix}{k}"
        out.append(path)
        out.extend(_paths(v, f"{path}."))
    return out
