"""Typos on the command line and in ``drcc_torch.compose`` (issue #38): one short line naming the key or group,
the closest option or key, every option; exit status 2, no traceback, and no folder left behind."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import drcc_torch
from drcc_torch.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]


def train(cwd: Path, *args: str) -> subprocess.CompletedProcess:
    """``scripts/train.py ARGS`` of this tree, run in ``cwd`` (its default ``outputs/`` goes there)."""
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
        "DRCC_CONF": str(ROOT / "conf"),
    }
    cmd = [sys.executable, str(ROOT / "scripts" / "train.py"), "progress=false", *args]
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def refused(proc: subprocess.CompletedProcess, cwd: Path) -> str:
    """The one line of a refused command, after checking that it is one: status 2, no traceback, nothing
    written where it ran."""
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: invalid config: "), proc.stderr
    assert not any(cwd.iterdir()), sorted(p.name for p in cwd.iterdir())  # no outputs/ left behind
    return lines[0]


# (override, the line's start, the suggestion, every option on the line)
OPTIONS = [
    (
        "critic=quadratc",
        "critic: no option 'quadratc'",
        "did you mean quadratic?",
        "icnn, mlp, mlp_pd, module, polynomial, quadratic)",
    ),
    (
        "hydra/launcher=batchd",
        "hydra/launcher: no option 'batchd'",
        "did you mean batched?",
        "basic, batched, batched_joblib, batched_slurm, joblib, slurm, submitit_local, submitit_slurm)",
    ),
    (
        "experiment=papr",
        "experiment: no option 'papr'",
        "did you mean paper?",
        "paper, paper_cooperative, paper_feedforward, vl2010)",
    ),
]


@pytest.mark.parametrize(
    ("override", "start", "hint", "options"), OPTIONS, ids=[o[0] for o in OPTIONS]
)
def test_a_mistyped_option_names_the_closest_and_all(
    override: str, start: str, hint: str, options: str, tmp_path: Path
) -> None:
    line = refused(train(tmp_path, override), tmp_path)
    assert line.startswith(f"error: invalid config: {start}"), line
    assert hint in line and f"options: {options}" in line, line
    assert "--config-dir" not in line, line  # a near miss: no hint about configs of one's own


def test_an_option_that_exists_nowhere_says_how_to_bring_ones_own(tmp_path: Path) -> None:
    """A user who forgot ``--config-dir``: every option listed, and where a config of one's own is found."""
    line = refused(train(tmp_path, "system=double_integrator"), tmp_path)
    assert line.startswith("error: invalid config: system: no option 'double_integrator'"), line
    assert "(options: linear, single_link_arm, vl2010)" in line and "did you mean" not in line, line
    assert "system/double_integrator.yaml" in line and "--config-dir DIR" in line, line
    assert "hydra.searchpath" in line, line


def test_an_option_of_a_config_dir_of_ones_own_is_suggested(tmp_path: Path) -> None:
    """With ``--config-dir``, the typo check composes with the user's folder too: its options are listed, and a
    folder that is not there is named."""
    own = tmp_path / "myconf" / "system"
    own.mkdir(parents=True)
    (own / "double_integrator.yaml").write_text((ROOT / "conf/system/linear.yaml").read_text())
    run = tmp_path / "run"
    run.mkdir()
    line = refused(train(run, "--config-dir", str(own.parent), "system=double_integratr"), run)
    assert "did you mean double_integrator?" in line, line
    assert "options: double_integrator, linear, single_link_arm, vl2010" in line, line
    line = refused(train(run, f"--config-dir={tmp_path / 'absent'}", "seed=1"), run)
    assert line == f"error: invalid config: --config-dir: {tmp_path / 'absent'}: no such folder", (
        line
    )


@pytest.mark.parametrize("plus", ["", "+"])
def test_a_mistyped_key_gets_the_did_you_mean_at_once(plus: str, tmp_path: Path) -> None:
    """``sim.tfinal=5``: the settings check's words and suggestion at once, as for ``+sim.tfinal=5``, and no
    advice to add the key with ``+``."""
    line = refused(train(tmp_path, f"{plus}sim.tfinal=5"), tmp_path)
    assert line.startswith("error: invalid config: sim.tfinal: is not a sim setting"), line
    assert line.endswith("did you mean sim.t_final?"), line
    assert "dt, dtype, log_every" in line and "+sim" not in line and "append" not in line, line


def test_a_mistyped_key_in_a_multirun_exits_before_any_job(tmp_path: Path) -> None:
    line = refused(train(tmp_path, "-m", "sim.tfinal=1,2"), tmp_path)
    assert "sim.tfinal" in line and line.endswith("did you mean sim.t_final?"), line


def test_a_resume_folder_that_is_not_there(tmp_path: Path) -> None:
    line = refused(train(tmp_path, "resume=/no/such/folder"), tmp_path)
    assert line == "error: invalid config: resume=/no/such/folder: does not exist", line


def test_a_config_refused_after_hydra_started_leaves_no_outputs(tmp_path: Path) -> None:
    """Refused inside the run (Hydra made ``outputs/DATE/TIME`` first): all three go, as none was there; an
    ``outputs/`` that was there stays, with what it held."""
    refused(train(tmp_path, "sim.dt=-1"), tmp_path)
    (tmp_path / "outputs" / "earlier").mkdir(parents=True)
    proc = train(tmp_path, "sim.dt=-1")
    assert proc.returncode == 2 and "sim.dt" in proc.stderr, proc.stderr
    assert [p.name for p in (tmp_path / "outputs").iterdir()] == ["earlier"]


def test_a_run_folder_of_the_users_that_was_empty_stays(tmp_path: Path) -> None:
    """``hydra.run.dir=DIR``: a DIR that existed (empty) before is left, less Hydra's files; one made by the
    run goes with the folders above it that the run made."""
    (tmp_path / "mine").mkdir()
    proc = train(tmp_path, "hydra.run.dir=mine", "sim.dt=-1")
    assert proc.returncode == 2 and "sim.dt" in proc.stderr, proc.stderr
    assert (tmp_path / "mine").is_dir() and not any((tmp_path / "mine").iterdir())
    proc = train(tmp_path, "hydra.run.dir=new/day/run", "sim.dt=-1")
    assert proc.returncode == 2 and sorted(p.name for p in tmp_path.iterdir()) == ["mine"]


# (overrides, the error's key, its message in part)
COMPOSED = [
    (["sim.tfinal=3"], "sim.tfinal", "did you mean sim.t_final?"),
    (["tfinal=3"], "tfinal", "did you mean sim.t_final?"),
    (["critc=mlp"], "critc", "did you mean critic?"),
    (["simm.t_final=3"], "simm.t_final", "did you mean sim.t_final?"),
    (["critic=mlp", "critic.hiden=[8]"], "critic.hiden", "did you mean critic.hidden?"),
    (["system.gravty=9.8"], "system.gravty", "did you mean system.gravity?"),
    (["hydra.run.dirr=x"], "hydra.run.dirr", "did you mean hydra.run.dir?"),
    (["critic=quadratc"], "critic", "did you mean quadratic?"),
    # a component's argument that its config does not list: adding it with + is right there
    (
        ["critic.zzz=1"],
        "critic.zzz",
        "(critic has: _target_, state_dim, init_weights); a key the config lacks is added with +critic.zzz=1",
    ),
    (["sim.t_final"], "overrides", "Error parsing override 'sim.t_final'"),
]


@pytest.mark.parametrize(
    ("overrides", "key", "text"), COMPOSED, ids=[" ".join(c[0]) for c in COMPOSED]
)
def test_compose_raises_the_command_lines_config_error(
    overrides: list[str], key: str, text: str
) -> None:
    """``drcc_torch.compose``: a :class:`ConfigError` with the command line's words, Hydra's error not chained."""
    with pytest.raises(ConfigError) as err:
        drcc_torch.compose(overrides)
    assert err.value.key == key and text in err.value.message, err.value
    assert err.value.__cause__ is None and err.value.__suppress_context__, (
        "Hydra's error is chained"
    )
    assert "\n" not in str(err.value)


def test_compose_and_the_command_line_say_the_same(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as err:
        drcc_torch.compose(["sim.tfinal=3"])
    line = refused(train(tmp_path, "sim.tfinal=3"), tmp_path)
    assert line == f"error: invalid config: {err.value}"
