"""Bad input on the command line (DESIGN §5): ``scripts/train.py`` exits non-zero, names the key, no traceback."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from conftest import make_cfg
from drcc_torch.errors import ConfigError
from drcc_torch.workflow.config import build_experiment, build_logger
from drcc_torch.workflow.loggers import NullLogger

REPO = Path(__file__).resolve().parents[1]

# (override, key the error must name)
CASES = [
    ("sim.dt=0", "sim.dt"),
    ("sim.dt=-0.1", "sim.dt"),
    ("sim.dt=abc", "sim.dt"),
    ("learning.alpha=abc", "learning.alpha"),
    ("learning.alpha=-1", "learning.alpha"),
    ("cost.Q=[[1,0],[0,-1]]", "cost.Q"),
    ("cost.R_self=0", "cost.R_self"),
    ("cost.Q=[1,2,3]", "cost.Q"),
    ("init.weights=[1,2]", "init.weights"),
    ("topology.adjacency=[[0,0.1],[0.5,0]]", "topology.pinning"),
    ("topology.adjacency=[[0,-1,0],[1,0,1],[1,1,0]]", "topology.adjacency"),
    ("topology.pinning=[0,0,0]", "topology"),
    ("system.gravity=abc", "system.gravity"),
    ("sim.log_every=0", "sim.log_every"),
    ("batch.size=0", "batch.size"),
    ("init.state=[[1,2]]", "init.state"),
    ("learning.regressor=foo", "learning.regressor"),
    ("integrator._target_=nope", "integrator"),
    ("logger.every=0", "logger.every"),
    ("logger._target_=nope", "logger"),
    ("progress=abc", "progress"),
    ("seed=-1", "seed"),
    ("sim.dtype=float16", "sim.dtype"),
]

# (overrides, key): built in-process; a component names its argument, the builder its config key
BUILT = [
    (["system.gravity=abc"], "system.gravity"),
    (["critic=polynomial", "critic.degree=3"], "critic.degree"),
    (["critic=mlp", "critic.hidden=[16,0]"], "critic.hidden"),
    (["critic=polynomial", "init.weights=[1,2]"], "init.weights"),
    (["experiment=vl2010", "excitation.amplitude=abc"], "excitation.amplitude"),
    (["leader=linear", "leader.S=[1,2]"], "leader.S"),
    (["uncertainty.bound_scale=abc"], "uncertainty.bound_scale"),
    (["topology.pinning=[0,0,0]"], "topology"),
    (["sim.sparse=maybe"], "sim.sparse"),
    (["metrics.settle_time=-1"], "metrics.settle_time"),
    (["cost.coupling_gain=0"], "cost.coupling_gain"),
    (["cost.coupling_gain=abc"], "cost.coupling_gain"),
    (["+sim.extra=1", "sim.dt=100"], "sim.dt"),
]


@pytest.mark.parametrize(("override", "key"), CASES, ids=[c[0] for c in CASES])
def test_bad_override_fails_cleanly(override: str, key: str, tmp_path: Path) -> None:
    cmd = [
        sys.executable,
        "scripts/train.py",
        "sim.t_final=0.05",
        f"hydra.run.dir={tmp_path}",
        "progress=false",
        override,  # last, so that it wins over the defaults above
    ]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=120)
    combined = proc.stdout + proc.stderr
    assert proc.returncode != 0, f"{override!r} was accepted:\n{combined}"
    assert key in proc.stderr, f"{override!r}: stderr does not name {key!r}:\n{combined}"
    assert "Traceback" not in combined, f"{override!r} printed a traceback:\n{combined}"
    # The one-line error of drcc_torch.workflow.train.fail names the key right after the prefix.
    assert f"error: invalid config: {key}" in proc.stderr, combined


@pytest.mark.parametrize(("overrides", "key"), BUILT, ids=[" ".join(c[0]) for c in BUILT])
def test_bad_value_names_the_config_key(overrides: list[str], key: str) -> None:
    with pytest.raises(ConfigError) as err:
        build_experiment(make_cfg(overrides))
    assert err.value.key == key, err.value


def test_logger_errors_name_the_config_key(tmp_path: Path) -> None:
    make = build_logger(make_cfg(["logger.max_elements=-1"]))
    with pytest.raises(ConfigError) as err:
        make(log_dir=tmp_path, basis=None, t_final=1.0)
    assert err.value.key == "logger.max_elements"
    null = build_logger(make_cfg(["logger=none"]))(log_dir=tmp_path, basis=["w"], t_final=1.0)
    assert isinstance(null, NullLogger) and not any(tmp_path.iterdir())
