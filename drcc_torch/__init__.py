"""drcc_torch: distributed robust consensus control of multi-agent systems by online ADP, in PyTorch.

The public names are re-exported here; the package underneath runs ``models`` (what is simulated) →
``sim`` (the vector field, integrators, the loop) → ``workflow`` (configs, runs, files) → ``studies``.
"""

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
