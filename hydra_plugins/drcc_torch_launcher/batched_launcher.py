"""Registers ``hydra/launcher=batched``: a multirun's compatible jobs as one batched run each.

Hydra finds this module in the ``hydra_plugins`` namespace package once drcc_torch is installed (drcc_torch's
entry points also register it, for installs whose import hook Hydra's scan cannot list); the launcher's work
is done by :class:`drcc_torch.workflow.batched.BatchedLauncher`.
"""

from dataclasses import dataclass
from typing import Any

from hydra.core.config_store import ConfigStore

from drcc_torch.workflow import batched


class BatchedLauncher(batched.BatchedLauncher):
    """Hydra accepts launchers from the ``hydra_plugins`` package only: this is drcc_torch's, under that name."""


@dataclass
class BatchedLauncherConf:
    _target_: str = "hydra_plugins.drcc_torch_launcher.batched_launcher.BatchedLauncher"
    #: another launcher's config: each batched group one of its jobs (hydra/launcher=batched_joblib, batched_slurm)
    groups_on: Any = None
    _recursive_: bool = (
        False  # groups_on reaches the launcher as a config (it instantiates it when it launches)
    )


ConfigStore.instance().store(
    group="hydra/launcher", name="batched", node=BatchedLauncherConf, provider="drcc_torch"
)
