"""The folder names of a multirun's jobs: ``NUM_KEY=VALUE_KEY=VALUE``, only the keys the sweep varies.

``conf/config.yaml`` names each job's folder ``${drcc.job_dir:${hydra.job.num},${hydra.overrides.task},
${hydra.job.config.override_dirname.exclude_keys}}``, which every launcher resolves the same way (the basic
one, joblib, submitit, the batched launcher, the optimising sweepers' launches):

    0_learning.alpha=0.3_seed=0     python scripts/train.py -m init.state=[-1,1] learning.alpha=0.3,1 seed=0,1
    3_critic=mlp_seed=1             ... -m critic=quadratic,mlp seed=0,1 sim.t_final=5
    41_init.weights=h12b1682c_learning.alpha=10_seed=1
                                    the paper's reproduction sweep: a weight matrix that would take the name
                                    past 80 characters, as a hash of its value

The job's number comes first, so every name is unique (``summarize`` lists the jobs by it, ``10_…`` after
``9_…``). The items are the job's own overrides (``.hydra/overrides.yaml``, which
``summarize`` reads; the name is for people and shells) less the excluded keys. Characters a shell would
expand or split on are left out: brackets, quotes and braces dropped, commas and blanks written ``+``, any
other but letters, digits and ``. _ + - =`` written ``-``; so a name needs no quotes in bash or zsh.

A job knows only its own overrides, not which of them the sweep varies: :class:`SweepNames`, a Hydra
callback, reads the multirun's command line (and ``hydra.sweeper.params``) at its start and adds every key
given one value there to ``hydra.job.config.override_dirname.exclude_keys``, as one more Hydra override of
the sweep, which each job's config then carries (so ``${hydra.job.override_dirname}`` lists the swept keys
too). Keys given a sweep (``a,b``, ``range``, ``glob``, ``choice``, an optimiser's ``interval``) stay in the
names; so does any key a sweeper adds to its jobs on its own.

Importing this module registers the resolver, so that every process that composes a job has it (a joblib
worker or a cluster node imports it with the task function); :func:`register_resolvers` does it again,
harmlessly.
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Iterable
from typing import Any

from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, ListConfig, OmegaConf, open_dict, read_write

__all__ = [
    "RESOLVER",
    "MAX_NAME",
    "job_dir_name",
    "constant_keys",
    "register_resolvers",
    "SweepNames",
]

#: the resolver's name in ``conf/config.yaml`` (``hydra.sweep.subdir``)
RESOLVER = "drcc.job_dir"
#: the longest name before the hash fallback
MAX_NAME = 80
#: characters a name keeps as they are
_SAFE = re.compile(r"[^A-Za-z0-9._+=-]")
_DROPPED = str.maketrans("", "", "[](){}'\"")
_SEPARATORS = re.compile(r"[,\s]+")
#: the hydra override :class:`SweepNames` adds
_EXCLUDE = "hydra.job.config.override_dirname.exclude_keys"


def _key(override: str) -> str:
    """The key an override sets, as Hydra's ``exclude_keys`` match it: ``+sim.x=1`` -> ``sim.x``,
    ``critic@a=mlp`` -> ``critic``."""
    return override.split("=", 1)[0].lstrip("+~").split("@", 1)[0]


def _safe(text: str) -> str:
    """``text`` with only characters a shell leaves alone (see the module docstring)."""
    return _SAFE.sub("-", _SEPARATORS.sub("+", text.translate(_DROPPED)).strip("+"))


def job_dir_name(num: int | str, overrides: Iterable[str], exclude_keys: Iterable[str] = ()) -> str:
    """A job's folder name: its number, then ``KEY=VALUE`` of each override whose key is not in
    ``exclude_keys``, in the order given, joined by ``_`` and shell-safe. Past :data:`MAX_NAME` characters
    the longest values give way to ``h`` + 8 hex digits of a hash of the value, one after another, until the
    name fits; where it still does not (many keys), it keeps the items that fit and ends in a hash of all.

    >>> job_dir_name(3, ["seed=1", "learning.alpha=0.3", "progress=false"], ["progress"])
    '3_seed=1_learning.alpha=0.3'
    >>> job_dir_name(0, ["init.state=[-1,1]"])
    '0_init.state=-1+1'
    """
    excluded = set(exclude_keys)
    kept = [str(o) for o in overrides if _key(str(o)) not in excluded]
    items: list[list] = []  # [key, value shown (None: a deletion), value as given]
    for o in kept:
        key, sep, value = o.partition("=")
        key = _safe(key.lstrip("+"))
        items.append([key, _safe(value), value] if sep else [f"no-{key.lstrip('~-')}", None, ""])

    def shown() -> list[str]:
        return [k if v is None else f"{k}={v}" for k, v, _ in items]

    def joined() -> str:
        return "_".join([str(num), *shown()])

    while len(joined()) > MAX_NAME:
        longest = max(items, key=lambda item: len(item[1] or ""), default=None)
        if longest is None or len(longest[1] or "") <= len(_hash(longest[2])):
            break
        longest[1] = _hash(longest[2])
    name = joined()
    if len(name) <= MAX_NAME:
        return name
    digest, head = _hash("\n".join(kept)), str(num)
    for part in shown():
        if len(f"{head}_{part}_{digest}") > MAX_NAME:
            break
        head = f"{head}_{part}"
    return f"{head}_{digest}"


def _hash(text: str) -> str:
    """``h`` and 8 hex digits of ``text``'s SHA-1: the same value gives the same mark in every job."""
    return "h" + hashlib.sha1(text.encode()).hexdigest()[:8]


def _job_dir(num: Any, overrides: Any, exclude_keys: Any = None) -> str:
    """The resolver: :func:`job_dir_name` of Hydra's nodes (``ListConfig`` of strings)."""
    as_list = lambda node: list(node) if isinstance(node, (ListConfig, list, tuple)) else []  # noqa: E731
    return job_dir_name(num, as_list(overrides), as_list(exclude_keys))


def register_resolvers() -> None:
    """Registers the ``drcc.job_dir`` resolver of ``hydra.sweep.subdir`` (once per process)."""
    if not OmegaConf.has_resolver(RESOLVER):
        OmegaConf.register_new_resolver(RESOLVER, _job_dir)


def constant_keys(arguments: Iterable[str], params: dict | None = None) -> list[str]:
    """The keys that a multirun's ``arguments`` (its command-line overrides) and its sweeper's ``params``
    (``hydra.sweeper.params``: ``{key: value or sweep}``) give a single value: those not swept by any of
    them (a choice or range of one value counts as one value). In the order given; Hydra's own keys left out."""
    lines = [f"{k}={v}" for k, v in (params or {}).items()] + list(arguments)
    parsed = OverridesParser.create().parse_overrides(lines)
    constant, swept = [], set()
    for o in parsed:
        if o.is_hydra_override():
            continue
        key = o.key_or_group
        if o.is_sweep_override() and not _single(o):
            swept.add(key)
        elif key not in constant:
            constant.append(key)
    return [k for k in constant if k not in swept]


def _single(override: Any) -> bool:
    """Whether a discrete sweep has at most one value (``seed=choice(0)``); a glob or interval: no."""
    if not override.is_discrete_sweep():
        return False
    try:
        return len(list(override.sweep_string_iterator())) <= 1
    except Exception:  # noqa: BLE001 - cannot be listed here: counted as swept
        return False


class SweepNames(Callback):
    """At a multirun's start, the keys its command line and ``hydra.sweeper.params`` hold constant join
    ``hydra.job.config.override_dirname.exclude_keys`` of every job (one more Hydra override of the sweep,
    which each job's composition applies): the jobs' folders are named by the swept keys only."""

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        arguments = OmegaConf.to_container(config.hydra.overrides.task, resolve=False)
        params = OmegaConf.select(config, "hydra.sweeper.params", default=None)
        params = OmegaConf.to_container(params, resolve=False) if params else None
        try:
            constant = constant_keys(arguments, params)
        except Exception:  # noqa: BLE001 - Hydra's sweeper reports overrides it cannot parse
            return
        excluded = list(OmegaConf.select(config, _EXCLUDE, default=None) or [])
        added = [k for k in constant if k not in excluded]
        if not added:
            return
        keys = ",".join(_quoted(k) for k in [*excluded, *added])
        with read_write(config.hydra), open_dict(config.hydra):
            config.hydra.overrides.hydra.append(f"{_EXCLUDE}=[{keys}]")
            OmegaConf.update(config, _EXCLUDE, [*excluded, *added], merge=False)


def _quoted(key: str) -> str:
    """``key`` as a quoted element of an override's list."""
    return "'" + key.replace("\\", "\\\\").replace("'", "\\'") + "'"


register_resolvers()
