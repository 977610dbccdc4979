"""A non-editable install from the wheel trains: the configs ship inside the package (``drcc_torch.conf``),
the console scripts and ``python -m drcc_torch`` work from an empty folder.

The wheel is built from a copy of the sources (a stale ``build/`` in the work tree cannot leak into it) with
this environment's setuptools, and installed with ``--no-deps`` by this environment's pip into a fresh venv
without pip; the dependencies come from this test environment through a ``.pth`` file, so nothing is downloaded.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ("drcc-train", "drcc-evaluate", "drcc-summarize", "drcc-plot", "drcc-reproduce")


def _run(cmd: list, cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("DRCC_CONF", "PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")
    }
    env["PIP_NO_INDEX"] = "1"
    proc = subprocess.run(
        [str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )
    assert proc.returncode == 0, (
        f"{cmd} exited {proc.returncode}:\n{proc.stdout[-3000:]}\n{proc.stderr[-5000:]}"
    )
    return proc


def _sources(dst: Path) -> None:
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", "build")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, dst / name)
    for name in ("drcc_torch", "conf", "hydra_plugins"):
        shutil.copytree(ROOT / name, dst / name, ignore=ignore)


def _expected_files(src: Path) -> set[str]:
    """Every module under drcc_torch/ and hydra_plugins/ and every YAML under conf/ (as drcc_torch/conf/...),
    as wheel paths."""
    py = {
        p.relative_to(src).as_posix()
        for top in ("drcc_torch", "hydra_plugins")
        for p in (src / top).rglob("*.py")
    }
    conf = {
        "drcc_torch/conf/" + p.relative_to(src / "conf").as_posix()
        for p in (src / "conf").rglob("*.yaml")
    }
    return py | conf | {"drcc_torch/conf/__init__.py"}


def test_wheel_installs_and_trains(tmp_path: Path) -> None:
    src = tmp_path / "src"
    src.mkdir()
    _sources(src)
    dist = tmp_path / "dist"
    _run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "--no-index",
            ".",
            "-w",
            dist,
        ],
        cwd=src,
    )
    (wheel,) = dist.glob("drcc_torch-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    missing = _expected_files(src) - names
    assert not missing, (
        f"the wheel lacks {sorted(missing)} (pyproject's [tool.setuptools] packages / package-data)"
    )
    assert not any(n.startswith("conf/") for n in names), (
        "conf/ must ship as drcc_torch/conf/, not top-level"
    )

    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=False, symlinks=os.name != "nt").create(
        env_dir
    )  # this pip installs into it (8 s less)
    bindir = env_dir / ("Scripts" if os.name == "nt" else "bin")
    python = bindir / "python"
    _run(
        [
            sys.executable,
            "-m",
            "pip",
            "--python",
            python,
            "install",
            "--no-deps",
            "--no-index",
            wheel,
        ],
        cwd=tmp_path,
    )
    purelib = Path(
        _run(
            [python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            cwd=tmp_path,
        ).stdout.strip()
    )
    # the dependencies (torch, hydra, ...) from this environment; drcc_torch must still come from the wheel
    outer = dict.fromkeys(sysconfig.get_paths()[k] for k in ("purelib", "platlib"))
    (purelib / "_outer_env.pth").write_text("".join(f"{p}\n" for p in outer))
    for script in SCRIPTS:
        assert (bindir / script).is_file(), f"console script {script} not installed"

    empty = tmp_path / "cwd"
    empty.mkdir()
    # the launcher plugin too, found by Hydra's own scan of the installed hydra_plugins namespace
    proc = _run(
        [
            python,
            "-c",
            "import drcc_torch, drcc_torch.workflow.api as api; drcc_torch.compose([]); "
            "from hydra.core.plugins import Plugins; from hydra.plugins.launcher import Launcher; "
            "print([p.__module__ for p in Plugins.instance().discover(Launcher)]); "
            "print(drcc_torch.__file__); print(api.config_dir())",
        ],
        cwd=empty,
    )
    assert "hydra_plugins.drcc_torch_launcher.batched_launcher" in proc.stdout
    package_file, conf = (Path(line) for line in proc.stdout.strip().splitlines()[-2:])
    assert package_file.resolve().is_relative_to(purelib.resolve()), (
        f"drcc_torch imported from {package_file}, not the wheel"
    )
    assert conf.resolve() == (purelib / "drcc_torch" / "conf").resolve()

    runs = tmp_path / "runs"
    run = runs / "train"
    _run(
        [bindir / "drcc-train", "sim.t_final=0.5", f"hydra.run.dir={run}", "progress=false"],
        cwd=empty,
    )
    assert (run / "results.json").is_file() and (run / "train.log").is_file()

    run_m = runs / "module"
    _run(
        [python, "-m", "drcc_torch", "sim.t_final=0.2", f"hydra.run.dir={run_m}", "progress=false"],
        cwd=empty,
    )
    assert (run_m / "results.json").is_file()

    _run(
        [
            bindir / "drcc-evaluate",
            f"run_dir={run}",
            "sim.t_final=0.2",
            f"out={tmp_path / 'evaluation.json'}",
        ],
        cwd=empty,
    )
    assert (tmp_path / "evaluation.json").is_file()
    sweep = runs / "sweep"
    _run(
        [
            bindir / "drcc-train",
            "-m",
            "hydra/launcher=batched",
            "seed=0,1",
            "init.state=[-1,1]",
            "sim.t_final=0.2",
            f"hydra.sweep.dir={sweep}",
            "progress=false",
            "logger=none",
        ],
        cwd=empty,
    )
    assert len(list(sweep.glob("*/results.json"))) == 2
    _run([bindir / "drcc-summarize", runs], cwd=empty)
    assert (runs / "summary.csv").is_file()
    assert list(empty.iterdir()) == [], "a command wrote into the working directory"
