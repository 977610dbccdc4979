"""drcc_torch: distributed robust consensus control of multi-agent systems by online ADP, in PyTorch."""

from drcc_torch.workflow.api import LoadedRun, compose, load_run
from drcc_torch.errors import ConfigError
from drcc_torch.sim.experiment import Experiment
from drcc_torch.sim.rollout import Rollout

__all__ = ["compose", "load_run", "LoadedRun", "Experiment", "Rollout", "ConfigError"]
__version__ = "0.1.0"
