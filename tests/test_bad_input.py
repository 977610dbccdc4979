"""Bad input on the command line (DESIGN §5): ``scripts/train.py`` exits non-zero, names the key, no traceback."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

import drcc_torch

from conftest import copy_run, make_cfg, resume_in_process
from drcc_torch.errors import ConfigError
from drcc_torch.workflow import preflight
from drcc_torch.workflow.config import build_experiment, build_logger
from drcc_torch.workflow.loggers import NullLogger
from drcc_torch.workflow.cli import evaluate_main
from drcc_torch.workflow.io import RunFolderError
from drcc_torch.workflow.train import run_training

REPO = Path(__file__).resolve().parents[1]

# (override, key the error must name): through the command line in a subprocess, one per stage that can refuse a
# config (Hydra's parse, a builder, instantiation, the logger, the runtime settings, unknown keys, memory, device)
CASES = [
    ("sim.dt=abc", "sim.dt"),
    ("integrator._target_=nope", "integrator"),
    ("logger._target_=nope", "logger"),
    ("progress=abc", "progress"),
    ("+sim.tfinal=2", "sim.tfinal"),
    (
        "sim.tfinal=2",
        "sim.tfinal",
    ),  # a typo without +: Hydra's error in the same words (tests/test_typos.py)
    ("device=meta", "device"),
    ("batch.size=1000000000", "batch.size"),
]

# the same path in this process (run_training, whose errors the command line prints in one line)
IN_PROCESS = [
    ("sim.dt=0", "sim.dt"),
    ("learning.alpha=-1", "learning.alpha"),
    ("cost.Q=[[1,0],[0,-1]]", "cost.Q"),
    ("topology.pinning=[0,0,0]", "topology"),
    ("sim.dt=-0.1", "sim.dt"),
    ("learning.alpha=abc", "learning.alpha"),
    ("cost.R_self=0", "cost.R_self"),
    ("cost.Q=[1,2,3]", "cost.Q"),
    ("init.weights=[1,2]", "init.weights"),
    ("topology.adjacency=[[0,0.1],[0.5,0]]", "topology.pinning"),
    ("topology.adjacency=[[0,-1,0],[1,0,1],[1,1,0]]", "topology.adjacency"),
    ("system.gravity=abc", "system.gravity"),
    ("sim.log_every=0", "sim.log_every"),
    ("batch.size=0", "batch.size"),
    ("init.state=[[1,2]]", "init.state"),
    ("learning.regressor=foo", "learning.regressor"),
    ("logger.every=0", "logger.every"),
    ("seed=-1", "seed"),
    ("seed=18446744073709551616", "seed"),  # 2**64: more than torch's 64-bit seed
    ("sim.dtype=float16", "sim.dtype"),
    ("sim.dt=0.03", "sim.dt"),  # 0.05 / 0.03: not a whole number of steps
    ("overwrite=maybe", "overwrite"),
    ("trust=[1]", "trust"),
    ("checkpoint.every=-1", "checkpoint.every"),
    ("optimized_metric=final/tracking", "optimized_metric"),
]

# (overrides, key): built in-process; a component names its argument, the builder its config key
BUILT = [
    (["system.gravity=abc"], "system.gravity"),
    (["critic=polynomial", "critic.degree=3"], "critic.degree"),
    (["critic=polynomial", "critic.init_higher=inf"], "critic.init_higher"),
    (["critic=mlp", "critic.hidden=[16,0]"], "critic.hidden"),
    (["critic=polynomial", "init.weights=[1,2]"], "init.weights"),
    (["experiment=vl2010", "excitation.amplitude=abc"], "excitation.amplitude"),
    (["leader=linear", "leader.S=[1,2]"], "leader.S"),
    (["uncertainty.bound_scale=abc"], "uncertainty.bound_scale"),
    (["uncertainty.bound=foo"], "uncertainty.bound"),
    (["topology.pinning=[0,0,0]"], "topology"),
    (["sim.sparse=maybe"], "sim.sparse"),
    (["sim.compile=maybe"], "sim.compile"),
    (["sim.slice_bytes=0"], "sim.slice_bytes"),
    (["sim.slice_bytes=large"], "sim.slice_bytes"),
    (["sim.slice_bytes=1.5"], "sim.slice_bytes"),
    (["metrics.settle_time=-1"], "metrics.settle_time"),
    (["cost.coupling_gain=0"], "cost.coupling_gain"),
    (["cost.coupling_gain=abc"], "cost.coupling_gain"),
    (["+sim.extra=1", "sim.dt=100"], "sim.dt"),
    # every constant finite (inf, nan)
    (["learning.alpha=inf"], "learning.alpha"),
    (["learning.alpha=nan"], "learning.alpha"),
    (["learning.projection=inf"], "learning.projection"),
    (["learning.weight_bound=inf"], "learning.weight_bound"),
    (["learning=least_squares", "learning.eta=inf"], "learning.eta"),
    (["learning=least_squares", "learning.nu=nan"], "learning.nu"),
    (["learning=least_squares", "learning.beta=inf"], "learning.beta"),
    (["learning=least_squares", "learning.gain_init=inf"], "learning.gain_init"),
    (["learning=least_squares", "learning.gain_bound=nan"], "learning.gain_bound"),
    (["learning=extrapolation", "learning.radius=inf"], "learning.radius"),
    (["learning=extrapolation", "learning.eta_points=inf"], "learning.eta_points"),
    (["learning=adam", "learning.lr=inf"], "learning.lr"),
    (["learning=adam", "learning.eps=nan"], "learning.eps"),
    (["experiment=vl2010", "excitation.amplitude=nan"], "excitation.amplitude"),
    (["experiment=vl2010", "excitation.amplitude=inf"], "excitation.amplitude"),
    (["experiment=vl2010", "excitation.t_end=nan"], "excitation.t_end"),
    (["system.gravity=inf"], "system.gravity"),
    (["system.damping=nan"], "system.damping"),
    (["system.gain=[0.1,inf,0.1]"], "system.gain"),
    (["system=linear", "system.A=[[0,nan],[0,0]]"], "system.A"),
    (["leader=linear", "leader.S=[[0,inf],[-1,0]]"], "leader.S"),
    (["leader=linear", "leader.initial=[nan,0]"], "leader.initial"),
    (["uncertainty.scale=nan"], "uncertainty.scale"),
    (["uncertainty.scale=[1,inf]"], "uncertainty.scale"),
    (["uncertainty.bound_scale=inf"], "uncertainty.bound_scale"),
    (["uncertainty.bound_scale=-1"], "uncertainty.bound_scale"),
    (["cost.Q=[[1,0],[0,inf]]"], "cost.Q"),
    (["cost.R_self=nan"], "cost.R_self"),
    (["cost.discount=inf"], "cost.discount"),
    (["init.state=[-inf,inf]"], "init.state"),
    (["init.state=[0,nan]"], "init.state"),
    (["init.state=[[0.5,0],[inf,0.5],[1,-0.5]]"], "init.state"),
    (["init.weights=inf"], "init.weights"),
    (["init.weights=[1,nan,1]"], "init.weights"),
    (
        ["critic=mlp", "init.weights=nan"],
        "init.weights",
    ),  # checked even where the critic does not read it
    # devices that hold no numbers or that this machine lacks
    (["device=meta"], "device"),
    (["device=foo"], "device"),
    (["device=cuda:99"], "device"),
    # the horizon: a whole number of steps
    (["sim.t_final=1", "sim.dt=0.6"], "sim.dt"),
    # keys a group does not know (typos added with +)
    (["+sim.tfinal=2"], "sim.tfinal"),
    (["+metrics.settle=1"], "metrics.settle"),
    (["+batch.sise=2"], "batch.sise"),
    (["+init.stat=[-1,1]"], "init.stat"),
    (["+ablation.frozn=true"], "ablation.frozn"),
    (["+sead=1"], "sead"),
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


def test_a_rejected_config_leaves_no_folder(tmp_path: Path) -> None:
    run = tmp_path / "outputs" / "day" / "run"
    proc = subprocess.run(
        [
            sys.executable,
            "scripts/train.py",
            f"hydra.run.dir={run}",
            "progress=false",
            "learning.alpha=-1",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and "learning.alpha" in proc.stderr
    # nor the folders above it that the run made (outputs/ too), only those
    assert not run.exists() and not run.parent.exists() and not (tmp_path / "outputs").exists()
    assert tmp_path.is_dir()
    # a parent folder of the user's that was empty before the run is left as it was
    run.parent.mkdir(parents=True)
    proc = subprocess.run(
        [sys.executable, "scripts/train.py", f"hydra.run.dir={run}", "learning.alpha=-1"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and not run.exists() and run.parent.is_dir()


@pytest.mark.parametrize(("override", "key"), IN_PROCESS, ids=[c[0] for c in IN_PROCESS])
def test_bad_override_names_the_key_before_the_run(override: str, key: str, tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as err:
        run_training(make_cfg(["sim.t_final=0.05", override]), tmp_path / "run")
    assert err.value.key == key, err.value
    assert not (tmp_path / "run" / "results.json").exists()


@pytest.mark.parametrize(("overrides", "key"), BUILT, ids=[" ".join(c[0]) for c in BUILT])
def test_bad_value_names_the_config_key(overrides: list[str], key: str) -> None:
    with pytest.raises(ConfigError) as err:
        build_experiment(make_cfg(overrides))
    assert err.value.key == key, err.value


def _error(overrides: list[str]) -> ConfigError:
    with pytest.raises(ConfigError) as err:
        build_experiment(make_cfg(overrides))
    return err.value


def test_a_dt_that_does_not_divide_t_final_names_the_nearest_that_do() -> None:
    err = _error(["sim.t_final=1", "sim.dt=0.6"])  # ran to 1.2 before (the steps rounded up)
    assert err.key == "sim.dt"
    assert "0.5 (2 steps)" in err.message and "1 (1 step)" in err.message, err


@pytest.mark.parametrize(
    "overrides",
    [
        ["sim.t_final=0.3", "sim.dt=0.1"],  # 2.9999999999999996 steps: within the tolerance
        ["sim.t_final=0.6", "sim.dt=0.005"],
        ["experiment=vl2010"],  # 150 / 0.01
        ["experiment=paper"],  # 30 / 0.005
        [
            "sim.t_final=0.5",
            "metrics.settle_time=10",
        ],  # a settle_time beyond the horizon is allowed (documented)
    ],
)
def test_valid_horizons_still_build(overrides: list[str]) -> None:
    exp = build_experiment(make_cfg(["batch.size=1", *overrides]))
    s = exp.settings
    assert abs(s.num_steps * s.dt - s.t_final) <= 1e-9 * s.t_final


@pytest.mark.parametrize(
    ("override", "suggestion"),
    [
        ("+sim.tfinal=2", "sim.t_final"),
        ("+metrics.settle=1", "metrics.settle_time"),
        ("+sead=1", "seed"),
        ("+tfinal=2", "sim.t_final"),
    ],
)
def test_an_unknown_key_suggests_the_close_one(override: str, suggestion: str) -> None:
    err = _error([override])
    assert err.key == override[1:].split("=")[0]
    assert f"did you mean {suggestion}?" in err.message, err


def test_the_groups_and_shipped_keys_are_known() -> None:
    """Component groups, the settings groups and what conf/config.yaml declares are no unknown keys."""
    exp = build_experiment(
        make_cfg(["experiment=vl2010", "critic=polynomial", "learning=extrapolation"])
    )
    assert exp.batch_size == 1


def test_a_batch_too_large_for_memory_fails_fast_naming_batch_size() -> None:
    start = time.perf_counter()
    err = _error(["batch.size=1000000000"])
    assert time.perf_counter() - start < 5.0
    assert err.key == "batch.size" and "GB" in err.message and "available" in err.message, err


def test_the_memory_check_compares_with_the_available_memory(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    build_experiment(make_cfg(["batch.size=2"]))  # fits
    monkeypatch.setattr(preflight, "available_bytes", lambda device: 1000)
    err = _error(["batch.size=2"])  # not even one scenario fits: the recorded points are too many
    assert err.key == "sim.log_every" and "1e-06 GB available" in err.message, err
    assert "601 recorded points" in err.message and "even one scenario" in err.message, err
    one = []
    real = preflight.run_bytes
    monkeypatch.setattr(preflight, "run_bytes", lambda size: one.append(real(size)) or one[-1])
    monkeypatch.setattr(preflight, "available_bytes", lambda device: None)
    build_experiment(make_cfg(["batch.size=1", "ablation.frozen=false"]))
    monkeypatch.setattr(preflight, "available_bytes", lambda device: int(1.5 * one[0].total))
    err = _error(["batch.size=2", "ablation.frozen=false"])  # one fits, two do not
    assert err.key == "batch.size" and "now 2, at most 1 fit" in err.message, err
    monkeypatch.setattr(preflight, "available_bytes", lambda device: None)  # unknown: no check
    build_experiment(make_cfg(["batch.size=2"]))


def test_run_bytes_by_hand() -> None:
    """B = 2, N = 3, n = 2, m = 1, p = 3, 11 recorded points, float64."""
    size = preflight.RunSize(batch=2, agents=3, state_dim=2, input_dim=1, num_params=3, recorded=11)
    got = preflight.run_bytes(size)
    assert got.states == 2 * (2 * 3 * (2 + 3)) * 8 == 480  # STATE_COPIES · B·N·(n + p)
    assert (
        got.trajectory == 2 * 11 * (2 * 3 * (4 + 1 + 3 + 2) + 2 * 2) * 8 == 11264
    )  # per point 60 + 4 values
    assert got.gain == got.points == 0
    assert got.total == 11744
    both = preflight.run_bytes(dataclasses.replace(size, gain=True, points=4))
    assert both.gain == 2 * (2 * 3 * 9) * 8 == 864  # STATE_COPIES · B·N·p²
    assert both.points == 3 * 5 * (2 * 3 * 5) * 8 == 3600  # POINT_COPIES · (M + 1)·B·N·(n + p)
    doubled = preflight.run_bytes(dataclasses.replace(size, ablation=True))
    assert doubled.total == 2 * got.total  # the ablation doubles the batch
    assert (
        preflight.run_bytes(dataclasses.replace(size, itemsize=4)).total == got.total // 2
    )  # float32
    assert preflight.recorded_points(100, 10) == 11 and preflight.recorded_points(101, 10) == 12
    assert preflight.recorded_points(5, 10) == 2
    with pytest.raises(ConfigError) as err:  # one scenario (5872 bytes) fits, two do not
        preflight.require_memory(size, torch.device("cpu"), available=11743)
    assert err.value.key == "batch.size" and "now 2, at most 1 fit" in str(err.value)
    assert preflight.require_memory(size, torch.device("cpu"), available=11744).total == 11744
    with pytest.raises(ConfigError) as err:  # not even one: the recorded points are too many
        preflight.require_memory(size, torch.device("cpu"), available=5871)
    assert err.value.key == "sim.log_every" and "11 recorded points" in str(err.value)


def test_available_bytes_reads_meminfo(tmp_path: Path) -> None:
    info = tmp_path / "meminfo"
    info.write_text("MemTotal:       1000 kB\nMemFree:         100 kB\nMemAvailable:    300 kB\n")
    assert preflight._meminfo_available(info) == 300 * 1024
    assert preflight._meminfo_available(tmp_path / "absent") is None
    assert preflight.available_bytes(torch.device("meta")) is None  # unknown: the check is skipped


def test_logger_errors_name_the_config_key(tmp_path: Path) -> None:
    make = build_logger(make_cfg(["logger.max_elements=-1"]))
    with pytest.raises(ConfigError) as err:
        make(log_dir=tmp_path, basis=None, t_final=1.0)
    assert err.value.key == "logger.max_elements"
    null = build_logger(make_cfg(["logger=none"]))(log_dir=tmp_path, basis=["w"], t_final=1.0)
    assert isinstance(null, NullLogger) and not any(tmp_path.iterdir())


@pytest.mark.parametrize(
    "damage, file",
    [
        (lambda d: (d / "checkpoint.pt").write_bytes(b"\x00garbage" * 10), "checkpoint.pt"),
        (
            lambda d: (d / "trajectory" / "000000.npz").write_bytes(
                (d / "trajectory" / "000000.npz").read_bytes()[:300]
            ),
            "000000.npz",
        ),
    ],
)
def test_a_damaged_run_folder_is_refused_before_the_run(tmp_path, run_folder, damage, file):
    bad = copy_run(run_folder, tmp_path / "bad")
    damage(bad)
    t0 = time.perf_counter()
    with pytest.raises(RunFolderError, match=file):
        resume_in_process(bad, tmp_path / "resumed", "logger=none", "sim.t_final=100")
    assert time.perf_counter() - t0 < 5.0  # refused before simulating 100 s
    assert not (tmp_path / "resumed").exists()


def test_damaged_results_and_bad_evaluate_arguments_end_in_one_line(tmp_path, run_folder, capsys):
    bad = copy_run(run_folder, tmp_path / "bad")
    (bad / "results.json").write_text('{"batch_size": 1, "metrics": {"iae": [[0.1, ')
    with pytest.raises(RunFolderError, match="results.json"):
        drcc_torch.load_run(bad)
    with pytest.raises(ConfigError, match="sim.t_final.*already at t = 0.2"):
        resume_in_process(run_folder, tmp_path / "short", "logger=none", "sim.t_final=0.1")
    for argv, key in (
        ([f"run_dir={run_folder}", "element=abc"], "element"),
        ([f"run_dir={run_folder}", f"out={tmp_path}/missing/evaluation.json"], "out"),
        ([f"run_dir={run_folder}", f"out={tmp_path}"], "out"),  # a folder, not a file
        (
            [f"run_dir={run_folder}", "out=/proc/evaluation.json"],
            "out",
        ),  # a folder that takes no file
    ):
        with pytest.raises(SystemExit) as done:
            evaluate_main(argv)
        err = capsys.readouterr().err
        assert done.value.code == 2 and f"{key}:" in err and err.count("\n") == 1, err
    assert not (run_folder / "evaluation.json").exists()  # refused before evaluating


def test_a_run_that_ends_before_settle_time_has_no_max_after_settle(tmp_path, capsys) -> None:
    """Not a silent 0: nan in the metrics, null in results.json, and a note at the end of the run."""
    import json

    result = run_training(
        make_cfg(["logger=none", "sim.t_final=0.2", "metrics.settle_time=1"]), tmp_path / "run"
    )
    assert torch.isnan(result["rollout"].metrics["tracking_error_max_after_settle"]).all()
    data = json.loads((tmp_path / "run" / "results.json").read_text())
    assert data["metrics"]["tracking_error_max_after_settle"] == [[None, None, None]]
    assert "before metrics.settle_time = 1 s" in capsys.readouterr().err
    later = run_training(
        make_cfg(["logger=none", "sim.t_final=0.2", "metrics.settle_time=0.1"]), tmp_path / "later"
    )
    assert (later["rollout"].metrics["tracking_error_max_after_settle"] > 0).all()


def test_a_typo_in_a_multirun_exits_2_before_any_job(tmp_path: Path) -> None:
    cmd = [
        sys.executable,
        "scripts/train.py",
        "-m",
        f"hydra.sweep.dir={tmp_path / 'sweep'}",
        "sim.tfinal=1,2",
    ]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "error: invalid config: sim.tfinal: " in proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "sweep").exists()


def test_a_single_run_is_checked_before_hydra_composes_it(tmp_path, monkeypatch, capsys) -> None:
    """drcc-train composes a single run's config once before Hydra's two compositions (the mode a config sets,
    then the run), through Hydra's public API and without patching Hydra; a typo is found in that first
    composition: one line, status 2, no run folder."""
    from hydra._internal.config_loader_impl import ConfigLoaderImpl

    from drcc_torch.workflow import cli

    compositions, runs = [], []
    load = ConfigLoaderImpl.load_configuration

    def counted(self, *args, **kwargs):
        compositions.append(kwargs.get("run_mode"))
        return load(self, *args, **kwargs)

    monkeypatch.setattr(ConfigLoaderImpl, "load_configuration", counted)
    monkeypatch.setattr(
        cli, "_train", lambda cfg: runs.append(cfg.sim.t_final)
    )  # the run itself left out
    monkeypatch.setattr(sys, "path", list(sys.path))
    logs = ["hydra/job_logging=none", "hydra/hydra_logging=none"]
    monkeypatch.setattr(
        sys, "argv", ["drcc-train", f"hydra.run.dir={tmp_path / 'run'}", *logs, "sim.t_final=2"]
    )
    cli.train_main()
    assert runs == [2.0] and len(compositions) == 3
    compositions.clear()
    monkeypatch.setattr(
        sys, "argv", ["drcc-train", f"hydra.run.dir={tmp_path / 'typo'}", *logs, "sim.tfinal=2"]
    )
    with pytest.raises(SystemExit) as exit_:
        cli.train_main()
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and len(compositions) == 1 and runs == [2.0]
    assert (
        err.startswith("error: invalid config: sim.tfinal: ")
        and err.rstrip().endswith("did you mean sim.t_final?")
        and len(err.splitlines()) == 1
    )
    assert not (tmp_path / "typo").exists()


def test_an_integrator_without_a_scheme_is_refused_naming_the_key():
    with pytest.raises(ConfigError) as err:
        build_experiment(make_cfg(["integrator._target_=drcc_torch.sim.integrators.Integrator"]))
    assert err.value.key == "integrator" and "implements no step" in err.value.message


def test_a_state_that_overflows_diverges_instead_of_raising(tmp_path):
    """A follower started at 1e300 overflows in its first step: the element is frozen as diverged and the
    excitation diagnostic, whose Gram matrix is then not finite, has no value (NaN) instead of a LinAlgError."""
    import math

    out = run_training(
        make_cfg(
            [
                "logger=none",
                "sim.t_final=0.05",
                "checkpoint.every=null",
                "init.state=[[1e300,0],[0,0],[0,0]]",
            ]
        ),
        tmp_path,
    )["rollout"]
    assert bool(out.diverged.all())
    assert math.isnan(float(out.metrics["excitation_min"][0, 0]))
