"""drcc_torch: distributed robust consensus control of multi-agent systems by online ADP, in PyTorch.

The public names are re-exported here; the package underneath runs ``models`` (what is simulated) →
``sim`` (the vector field, integrators, the loop) → ``workflow`` (configs, runs, files) → ``studies``.

Each name is imported from its module when first used (PEP 562), so that importing the package, or one of
its modules that needs no torch (the console scripts' argument parsing, ``drcc_torch.commands``), does not
import torch: ``drcc-reproduce --help`` answers without it.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the names as type checkers and editors see them
    from drcc_torch.errors import ConfigError
    from drcc_torch.models.cost import Cost
    from drcc_torch.models.critics import Critic, MLPCritic, PolynomialCritic, QuadraticCritic
    from drcc_torch.models.excitation import Excitation
    from drcc_torch.models.leaders import Leader
    from drcc_torch.models.learning import Frozen, LearningLaw
    from drcc_torch.models.systems import System
    from drcc_torch.models.topology import Topology
    from drcc_torch.models.uncertainty import Uncertainty
    from drcc_torch.sim.experiment import Experiment
    from drcc_torch.sim.field import ClosedLoop
    from drcc_torch.sim.rollout import Rollout, SimSettings, simulate
    from drcc_torch.sim.state import RunState
    from drcc_torch.workflow.api import LoadedRun, compose, load_run, train
    from drcc_torch.workflow.io import read_trajectory

#: each public name (``__all__``) and the module it is imported from
_HOMES = {
    "compose": "drcc_torch.workflow.api",
    "train": "drcc_torch.workflow.api",
    "load_run": "drcc_torch.workflow.api",
    "LoadedRun": "drcc_torch.workflow.api",
    "read_trajectory": "drcc_torch.workflow.io",
    "Experiment": "drcc_torch.sim.experiment",
    "Rollout": "drcc_torch.sim.rollout",
    "SimSettings": "drcc_torch.sim.rollout",
    "simulate": "drcc_torch.sim.rollout",
    "ConfigError": "drcc_torch.errors",
    "ClosedLoop": "drcc_torch.sim.field",
    "RunState": "drcc_torch.sim.state",
    "System": "drcc_torch.models.systems",
    "Leader": "drcc_torch.models.leaders",
    "Topology": "drcc_torch.models.topology",
    "Uncertainty": "drcc_torch.models.uncertainty",
    "Excitation": "drcc_torch.models.excitation",
    "Cost": "drcc_torch.models.cost",
    "Critic": "drcc_torch.models.critics",
    "QuadraticCritic": "drcc_torch.models.critics",
    "PolynomialCritic": "drcc_torch.models.critics",
    "MLPCritic": "drcc_torch.models.critics",
    "LearningLaw": "drcc_torch.models.learning",
    "Frozen": "drcc_torch.models.learning",
}

__all__ = [
    "compose",
    "train",
    "load_run",
    "read_trajectory",
    "LoadedRun",
    "Experiment",
    "Rollout",
    "ConfigError",
    "ClosedLoop",
    "RunState",
    "SimSettings",
    "simulate",
    "System",
    "Leader",
    "Topology",
    "Uncertainty",
    "Excitation",
    "Cost",
    "Critic",
    "QuadraticCritic",
    "PolynomialCritic",
    "MLPCritic",
    "LearningLaw",
    "Frozen",
]
__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'drcc_torch' has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value  # imported once
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_HOMES])
