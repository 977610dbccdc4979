"""A sweep's job configs without a full Hydra composition per job.

Hydra composes each job of a multirun from scratch (``load_sweep_config``: the defaults list, every group's
YAML, the overrides), a fifth of a second per job on two cores, most of a 64-job batched sweep's start. The
jobs of a sweep mostly differ in values only (``seed=3``, ``learning.alpha=0.3``), and such a job's config is
its neighbour's with those values set. :class:`Composer` composes a job in full the first time its overrides
have a *shape* (which keys they assign, and every group or other override as it is), and each later job of
that shape from the composed one: a deep copy with the values assigned as Hydra assigns them
(``OmegaConf.update(..., merge=True)``), its ``hydra.overrides.task`` and ``hydra.job.override_dirname`` its
own. The second job of each shape is composed both ways and compared; where they differ, every job is
composed in full from then on (said once, in the log)."""

from __future__ import annotations

import copy
import logging
import re
from collections.abc import Sequence

from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import Override, OverrideType
from omegaconf import DictConfig, OmegaConf, open_dict

__all__ = ["Composer"]

log = logging.getLogger(__name__)

_MISSING = object()  # what OmegaConf.select gives for a key the config does not have


def _value_override(override: Override, groups: object) -> bool:
    """Whether ``override`` assigns a value (``key=value``, not to a config group of ``groups``: no ``+``,
    ``++``, ``~``, ``@package``, sweep or Hydra key), the value not a mapping (which Hydra would merge into the
    key's current one, not replace it)."""
    return (
        override.type == OverrideType.CHANGE
        and not override.is_hydra_override()
        and not override.is_sweep_override()
        and override.package is None
        and override.key_or_group not in groups
        and not isinstance(override.value(), dict)
    )


def _dirname(overrides: Sequence[Override], config: DictConfig) -> str:
    """``hydra.job.override_dirname`` of a job's task ``overrides`` (Hydra's rule: the overrides not in
    ``exclude_keys``, their lines sorted and joined by ``item_sep``, every ``=`` then ``kv_sep``)."""
    spec = config.hydra.job.config.override_dirname
    lines = sorted(o.input_line for o in overrides if o.key_or_group not in spec.exclude_keys)
    return re.sub("[=]", spec.kv_sep, spec.item_sep.join(lines))


class Composer:
    """Job configs for ``master`` (the multirun's config) through ``loader`` (Hydra's config loader): see the
    module docstring. Call it with a job's overrides."""

    def __init__(self, loader, master: DictConfig) -> None:
        self.loader, self.master = loader, master
        self.parser = OverridesParser.create()
        self.templates: dict[tuple, DictConfig] = {}
        self.checked: set[tuple] = set()
        self.enabled = True
        self.composed = 0  # full compositions, for the tests

    def _full(self, overrides: list[str]) -> DictConfig:
        self.composed += 1
        return self.loader.load_sweep_config(self.master, overrides)

    def __call__(self, overrides: Sequence[str]) -> DictConfig:
        overrides = list(overrides)
        if not self.enabled:
            return self._full(overrides)
        parsed = self.parser.parse_overrides(overrides)
        groups = self.master.hydra.runtime.choices
        values = [_value_override(o, groups) for o in parsed]
        # the shape: every override's key in order, and each one that is not a value as it is written
        shape = tuple((o.key_or_group, None if v else o.input_line) for o, v in zip(parsed, values))
        template = self.templates.get(shape)
        if template is None:
            config = self._full(overrides)
            if all(  # every value's key is in the config: a copy can take the next job's values
                OmegaConf.select(config, o.key_or_group, default=_MISSING) is not _MISSING
                for o, v in zip(parsed, values)
                if v
            ):
                self.templates[shape] = copy.deepcopy(config)  # the caller may change its own
            return config
        config = self._from(template, parsed, values)
        if shape not in self.checked:  # once per shape: the copy is what Hydra composes
            self.checked.add(shape)
            full = self._full(overrides)
            if OmegaConf.to_yaml(full) != OmegaConf.to_yaml(config):
                self.enabled = False
                log.info(
                    "\tthe jobs are composed one by one (a copied config differed from Hydra's)"
                )
                return full
        return config

    def _from(self, template: DictConfig, parsed: list[Override], values: list[bool]) -> DictConfig:
        config = copy.deepcopy(template)
        for o, v in zip(parsed, values):
            if v:  # the rest are the template's own, the same by its shape
                OmegaConf.update(config, o.key_or_group, o.value(), merge=True)
        task = [o for o in parsed if not o.is_hydra_override()]
        with open_dict(config.hydra):
            config.hydra.overrides.task = [o.input_line for o in task]
            config.hydra.job.override_dirname = _dirname(task, config)
        OmegaConf.copy_cache(from_config=self.master, to_config=config)
        return config
