"""Bad input on the command line (DESIGN §5): ``scripts/train.py`` exits non-zero, names the key, no traceback."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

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
    ("integrator.name=[1,2]", "integrator.name"),
    ("progress=abc", "progress"),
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
