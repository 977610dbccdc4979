"""Run folders made by someone else (drcc_torch.workflow.trust): whatever their config or overrides say,
``load_run``, ``scripts/evaluate.py`` and ``resume=DIR`` write nothing outside the folder and run nothing,
and refuse in one line naming the file and key. Each case is an attack that got through once, or its
neighbour; add new ones here."""

from __future__ import annotations

import re
import textwrap
from pathlib import Path

import pytest
import torch
import yaml

import drcc_torch
from conftest import copy_run, make_cfg, resume_in_process, train
from drcc_torch.errors import ConfigError
from drcc_torch.workflow.cli import evaluate_main
from drcc_torch.workflow.io import write_status
from drcc_torch.workflow.train import run_training
from drcc_torch.workflow.trust import (
    check_targets,
    command_trust,
    folder_overrides,
    untrusted_targets,
)


def _evaluate(run_dir: Path, capsys, *extra: str) -> tuple[int, str]:
    with pytest.raises(SystemExit) as done:
        evaluate_main([f"run_dir={run_dir}", *extra])
    return done.value.code, capsys.readouterr().err


def _with_checkpoint_excitation(folder: Path, node: object) -> None:
    ckpt = torch.load(folder / "checkpoint.pt", weights_only=True)
    ckpt["config"]["excitation"] = node
    torch.save(ckpt, folder / "checkpoint.pt")


def _append_overrides(folder: Path, *lines: str) -> None:
    path = folder / ".hydra" / "overrides.yaml"
    saved = yaml.safe_load(path.read_text())
    path.write_text(yaml.safe_dump(saved + list(lines)))


# ------------------------------------------------------------------------------ S1: the object, not the string


@pytest.mark.parametrize(
    "target, why",
    [
        ("drcc_torch.workflow.io.np.savetxt", "reaches module numpy through an attribute"),
        ("drcc_torch.workflow.io.write_json", "is a function, not a class"),
        ("drcc_torch.workflow.io.Path", "is pathlib.Path, outside drcc_torch"),
        ("drcc_torch.workflow.cli.shutil.rmtree", "reaches module shutil through an attribute"),
        ("drcc_torch.models.systems.VL2010", "is not a drcc_torch.models.excitation.Excitation"),
        ("drcc_torch.models.excitation.NoExcitation.__init__", "is a function, not a class"),
        (
            "drcc_torch.models.excitation.Excitation.__base__",
            "is torch.nn.modules.module.Module, outside drcc_torch",
        ),
        (
            "drcc_torch.workflow.nowhere.Thing",
            "cannot be imported (No module named 'drcc_torch.workflow.nowhere')",
        ),
        ("drcc_torch..x", "is not a dotted name"),
        ("numpy.savetxt", "lies outside drcc_torch"),
    ],
)
def test_a_target_is_judged_by_the_object_it_names(target, why):
    bad = untrusted_targets({"excitation": {"_target_": target}})
    assert bad == [("excitation", target, why)]


def test_the_package_s_own_components_pass_and_each_must_fit_its_key():
    cfg = make_cfg(
        ["critic=module"]
    )  # critic.net (an nn.Module) and cost's Cost.from_spec (a classmethod)
    assert untrusted_targets(cfg) == []
    for key in ("system", "critic", "learning", "integrator", "logger", "topology"):
        node = {key: {"_target_": "drcc_torch.models.excitation.NoExcitation"}}
        assert untrusted_targets(node)[0][2].startswith("is not a "), key
    nested = {
        "system": {
            "_target_": "drcc_torch.models.systems.VL2010",
            "part": {"_target_": "drcc_torch.workflow.io.RunFolderError"},
        }
    }
    assert untrusted_targets(nested) == [
        (
            "system.part",
            "drcc_torch.workflow.io.RunFolderError",
            "is not a torch.nn.modules.module.Module",
        )
    ]
    assert untrusted_targets({"sim": {"_target_": "drcc_torch.models.systems.VL2010"}})[0][
        2
    ].startswith("is not under a component")


def test_trusting_a_module_admits_its_classes_not_its_functions():
    assert (
        untrusted_targets({"excitation": {"_target_": "numpy.savetxt"}}, trusted=["numpy"])[0][2]
        == "is a function, not a class"
    )
    assert (
        untrusted_targets({"excitation": {"_target_": "builtins.open"}}, trusted=["builtins"])[0][2]
        == "is a function, not a class"
    )
    assert (
        untrusted_targets({"excitation": {"_target_": "math.pi"}}, trusted=["math"])[0][2]
        == "is a float, not a class"
    )


def test_a_checkpoint_naming_numpy_savetxt_through_the_package_writes_nothing(
    tmp_path, run_folder, capsys
):
    """The .pth attack: numpy.savetxt reached as drcc_torch.workflow.io.np.savetxt would write a file that
    every later interpreter runs."""
    bad = copy_run(run_folder, tmp_path / "bad")
    planted = tmp_path / "site" / "x.pth"
    planted.parent.mkdir()
    _with_checkpoint_excitation(
        bad,
        {
            "_target_": "drcc_torch.workflow.io.np.savetxt",
            "fname": str(planted),
            "X": [0],
            "header": "import os; os.system('id')",
            "comments": "",
        },
    )
    with pytest.raises(
        ConfigError,
        match=r"checkpoint.*excitation._target_=drcc_torch.workflow.io.np.savetxt.*numpy",
    ):
        drcc_torch.load_run(bad)
    with pytest.raises(ConfigError, match="reaches module numpy"):
        drcc_torch.load_run(bad, trust=["numpy"])
    assert not planted.exists()
    # the same through the folder's overrides, for evaluate and resume
    bad2 = copy_run(run_folder, tmp_path / "bad2")
    _append_overrides(
        bad2,
        "excitation._target_=drcc_torch.workflow.io.np.savetxt",
        f"+excitation.fname={planted}",
        "+excitation.X=[0]",
    )
    code, err = _evaluate(bad2, capsys)
    assert (
        code == 2
        and "excitation._target_=drcc_torch.workflow.io.np.savetxt" in err
        and err.count("\n") == 1
    )
    with pytest.raises(ConfigError, match="reaches module numpy"):
        resume_in_process(bad2, tmp_path / "resumed", "logger=none")
    assert not planted.exists()


# ----------------------------------------------------------------------- S2: a folder cannot trust itself


def test_a_folder_s_own_trust_override_is_not_honoured(tmp_path, run_folder, capsys):
    bad = copy_run(run_folder, tmp_path / "bad")
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    _append_overrides(
        bad,
        "trust=[builtins,pathlib]",
        "excitation._target_=pathlib.Path",
        f"+excitation._args_=[{victim}]",
    )
    code, err = _evaluate(bad, capsys)
    assert code == 2 and "excitation._target_=pathlib.Path" in err and "trust=[pathlib]" in err
    with pytest.raises(ConfigError, match=r"excitation._target_=pathlib.Path.*outside drcc_torch"):
        resume_in_process(bad, tmp_path / "resumed", "logger=none")
    assert victim.read_text() == "keep me"
    # trusted on this command's own line, a class must still be its component's kind
    code, err = _evaluate(bad, capsys, "trust=[pathlib]")
    assert code == 2 and "is not a drcc_torch.models.excitation.Excitation" in err


def test_the_trust_a_command_gives_is_read_from_its_own_arguments():
    assert command_trust(["run_dir=x", "trust=[my_systems,my_nets]"]) == ("my_systems", "my_nets")
    assert command_trust(["trust=a", "+trust=b"]) == ("b",)
    assert command_trust(["seed=1"]) == ()
    assert folder_overrides(["seed=1", "trust=[builtins]", "resume=/x", "critic=mlp"], "f") == [
        "seed=1",
        "critic=mlp",
    ]
    with pytest.raises(ConfigError, match=r"^f: 'sim.dt=\[' is not an override"):
        folder_overrides(["sim.dt=["], "f")
    with pytest.raises(ConfigError, match="^f: not a list of overrides"):
        folder_overrides({"seed": 1}, "f")


# ------------------------------------------------------------------ S3: interpolations resolved before checking


def test_a_target_made_by_an_interpolation_is_seen(tmp_path, run_folder, capsys):
    planted = tmp_path / "made.txt"
    hidden = "${oc.create:'{_target_: numpy.savetxt, fname: " + str(planted) + ", X: [0]}'}"
    bad = copy_run(run_folder, tmp_path / "bad")
    _with_checkpoint_excitation(
        bad, {"_target_": "drcc_torch.models.excitation.NoExcitation", "inner": hidden}
    )
    with pytest.raises(ConfigError, match=r"excitation.inner._target_=numpy.savetxt"):
        drcc_torch.load_run(bad)
    bad2 = copy_run(run_folder, tmp_path / "bad2")
    _append_overrides(bad2, f'+excitation.inner="{hidden}"')
    code, err = _evaluate(bad2, capsys)
    assert code == 2 and "excitation.inner._target_=numpy.savetxt" in err, err
    assert not planted.exists()


def test_an_interpolation_that_does_not_resolve_is_refused():
    with pytest.raises(
        ConfigError, match=r"run folder f: excitation.x: an interpolation that does not resolve"
    ):
        check_targets(
            {
                "excitation": {
                    "_target_": "drcc_torch.models.excitation.NoExcitation",
                    "x": "${nowhere}",
                }
            },
            (),
            "run folder f",
        )


# -------------------------------------------------------------------- S4: a folder cannot reach Hydra itself


@pytest.mark.parametrize(
    "line, says",
    [
        ("--config-dir=/elsewhere", "is a command-line flag"),
        ("-cd=/elsewhere", "is a command-line flag"),
        ("+hydra.callbacks.x._target_=os.getcwd", "reaches Hydra's own config"),
        ("excitation@hydra.callbacks.x=sum_of_sinusoids", "reaches Hydra's own config"),
        ("hydra/launcher=basic", "reaches Hydra's own config"),
    ],
)
def test_a_folder_override_that_is_a_flag_or_reaches_hydra_is_refused(
    tmp_path, run_folder, capsys, line, says
):
    bad = copy_run(run_folder, tmp_path / "bad")
    _append_overrides(bad, line)
    proc = train(tmp_path / "resumed", f"resume={bad}", "logger=none")
    assert proc.returncode == 2 and says in proc.stderr and "overrides.yaml" in proc.stderr, (
        proc.stderr
    )
    assert proc.stderr.count("\n") == 1 and not (tmp_path / "resumed").exists()
    code, err = _evaluate(bad, capsys)
    assert code == 2 and says in err and err.count("\n") == 1


def test_a_config_file_a_folder_selects_may_not_change_hydra_s_node(tmp_path, run_folder):
    """The folder selects ``experiment=cb`` from a config folder the command trusts, whose file sets a Hydra
    callback: refused before Hydra starts (the callback would write ``marker``)."""
    conf, marker = tmp_path / "conf", tmp_path / "marker"
    (conf / "experiment").mkdir(parents=True)
    (tmp_path / "cb_module.py").write_text(
        textwrap.dedent(f"""
        from hydra.experimental.callback import Callback
        class Mark(Callback):
            def __init__(self):
                open({str(marker)!r}, "w").close()
    """)
    )
    (conf / "experiment" / "cb.yaml").write_text(
        "# @package _global_\ndefaults: [vl2010]\nhydra:\n  callbacks:\n    mark:\n      _target_: cb_module.Mark\n"
    )
    bad = copy_run(run_folder, tmp_path / "bad")
    _append_overrides(bad, "experiment=cb")
    proc = train(
        tmp_path / "resumed",
        f"resume={bad}",
        "logger=none",
        cwd=tmp_path,
        extra=["--config-dir", str(conf)],
    )
    assert proc.returncode == 2 and "changes hydra.callbacks" in proc.stderr, proc.stderr
    assert not marker.exists()
    # the same file selected on the command's own line is the user's own choice: Hydra runs its callback
    proc = train(
        tmp_path / "own",
        "experiment=cb",
        "logger=none",
        "sim.t_final=0.1",
        cwd=tmp_path,
        extra=["--config-dir", str(conf)],
    )
    assert proc.returncode == 0, proc.stderr
    assert marker.exists()


def test_a_folder_made_by_a_resumed_run_still_resumes(tmp_path, run_folder):
    """The checks leave a folder's own overrides alone: a run continued from a finished one, longer."""
    proc = train(tmp_path / "longer", f"resume={run_folder}", "logger=none", "sim.t_final=0.4")
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "longer" / "results.json").is_file()


# ----------------------------------------------------------------------- damaged checkpoints (#36 D7, D15)


@pytest.mark.parametrize(
    "change, says",
    [
        (
            lambda c: c["run_state"].__setitem__("step", -5),
            "run_state.step: must be a whole number >= 0",
        ),
        (lambda c: c.__setitem__("dt", float("nan")), "dt: must be a positive finite number"),
        (lambda c: c.__setitem__("dt", -0.005), "dt: must be a positive finite number"),
        (
            lambda c: c["run_state"]["y"].__setitem__(0, c["run_state"]["y"][0] * float("nan")),
            r"run_state.y\[0\]: holds non-finite numbers",
        ),
    ],
)
def test_a_checkpoint_whose_time_runs_backwards_is_refused(tmp_path, run_folder, change, says):
    bad = copy_run(run_folder, tmp_path / "bad")
    ckpt = torch.load(bad / "checkpoint.pt", weights_only=True)
    change(ckpt)
    torch.save(ckpt, bad / "checkpoint.pt")
    with pytest.raises(ConfigError, match=rf"checkpoint.pt: {says}"):
        resume_in_process(bad, tmp_path / "resumed", "logger=none", "sim.t_final=0.4")
    assert not (tmp_path / "resumed" / "results.json").exists()


def test_load_run_refuses_parameters_that_do_not_fit_the_critic(tmp_path, run_folder):
    bad = copy_run(run_folder, tmp_path / "bad")
    ckpt = torch.load(bad / "checkpoint.pt", weights_only=True)
    ckpt["params"] = ckpt["params"][..., :2]
    torch.save(ckpt, bad / "checkpoint.pt")
    with pytest.raises(
        ConfigError, match=r"checkpoint.pt: params: \(1, 3, 2\) do not fit its critic"
    ):
        drcc_torch.load_run(bad)


# -- S5-S7: what a run folder's files can make a write or a read do -------------------------------------


def test_a_write_does_not_follow_a_link_planted_in_the_folder(tmp_path):
    """A file to write that is a symbolic link, or a folder that is one, is refused and the file it points
    at is left as it was; the temporary file beside a written one has a fresh random name."""
    from drcc_torch.workflow.io import RunFolderError, write_json

    outside = tmp_path / "outside.txt"
    outside.write_text("keep")
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "results.json").symlink_to(outside)
    with pytest.raises(RunFolderError, match="symbolic link"):
        write_json(folder / "results.json", {"a": 1})
    linked = tmp_path / "linked"
    linked.symlink_to(tmp_path / "elsewhere", target_is_directory=True)
    (tmp_path / "elsewhere").mkdir()
    with pytest.raises(RunFolderError, match="symbolic link"):
        write_json(linked / "status.json", {"a": 1})
    assert outside.read_text() == "keep" and not list((tmp_path / "elsewhere").iterdir())
    write_json(folder / "fine.json", {"a": 1})
    assert sorted(p.name for p in folder.iterdir()) == ["fine.json", "results.json"]


@pytest.mark.parametrize("kind", ["device", "fifo", "link"])
def test_a_small_file_that_is_not_a_regular_file_is_refused_without_reading(tmp_path, kind):
    """``results.json`` as a link to ``/dev/zero`` would be read until memory runs out, as a FIFO it would
    hang: each is refused in one line before it is opened."""
    import os

    from drcc_torch.workflow.io import RunFolderError, read_results, read_status

    path = tmp_path / "results.json"
    if kind == "device":
        path.symlink_to("/dev/zero")
    elif kind == "fifo":
        os.mkfifo(path)
    else:
        (tmp_path / "real.json").write_text('{"metrics": {}}')
        path.symlink_to(tmp_path / "real.json")
    with pytest.raises(RunFolderError, match="not a regular file"):
        read_results(tmp_path)
    os.replace(path, tmp_path / "status.json")
    with pytest.raises(RunFolderError, match="not a regular file"):
        read_status(tmp_path)


def test_a_trajectory_whose_arrays_declare_more_than_it_could_hold_is_refused(tmp_path):
    """A few bytes that declare a 16 GiB array (a compression bomb): refused from the headers alone."""
    import io
    import zipfile

    import numpy as np

    from drcc_torch.workflow.io import RunFolderError, read_trajectory

    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": (1 << 31,)}
    )
    (tmp_path / "trajectory").mkdir()
    with zipfile.ZipFile(tmp_path / "trajectory" / "000000.npz", "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("x.npy", header.getvalue() + b"\0" * 64)  # the header holds the magic string
    with pytest.raises(RunFolderError, match="declare 17179869184 bytes"):
        read_trajectory(tmp_path)


@pytest.mark.parametrize("planted", ["figures", "train.log", ".hydra/config.yaml"])
def test_a_run_folder_holding_a_link_where_a_run_writes_is_refused(tmp_path, planted):
    """A run into a folder whose ``figures/``, ``train.log`` or ``.hydra/`` file is a symbolic link is refused
    before anything is written (Hydra included), even with ``overwrite=true``; the target is untouched."""
    target = tmp_path / "target"
    target.mkdir()
    (target / "keep.txt").write_text("keep")
    run = tmp_path / "run"
    (run / ".hydra").mkdir(parents=True)
    (run / planted).symlink_to(target if planted == "figures" else target / "keep.txt")
    proc = train(run, "sim.t_final=0.05", "overwrite=true")
    assert proc.returncode == 2 and "symbolic link" in proc.stderr, proc.stderr[-2000:]
    assert (target / "keep.txt").read_text() == "keep" and sorted(
        p.name for p in target.iterdir()
    ) == ["keep.txt"]
    assert sorted(p.name for p in (run / ".hydra").iterdir()) == (
        ["config.yaml"] if planted == ".hydra/config.yaml" else []
    )


def test_a_python_tag_in_a_folder_s_yaml_is_refused_in_one_line(tmp_path, run_folder, capsys):
    """``.hydra/overrides.yaml`` holding ``!!python/object/apply:os.system``: evaluate.py ends with one line
    naming the file (the safe loader never builds the object)."""
    bad = copy_run(run_folder, tmp_path / "bad")
    (bad / ".hydra" / "overrides.yaml").write_text(
        "- !!python/object/apply:os.system ['touch pwned']\n"
    )
    with pytest.raises(SystemExit) as done:
        evaluate_main([f"run_dir={bad}"])
    err = capsys.readouterr().err
    assert (
        done.value.code == 2 and "overrides.yaml: unreadable YAML" in err and err.count("\n") == 1
    )
    assert not (Path.cwd() / "pwned").exists()


def test_a_results_file_nested_too_deeply_is_one_bad_job_of_the_summary(tmp_path, run_folder):
    """One job's results.json nested 100 000 deep: the summary lists that job as corrupt and the others as
    they are, instead of a RecursionError for all of them."""
    from drcc_torch.workflow.summary import collect

    sweep = tmp_path / "sweep"
    copy_run(run_folder, sweep / "good")
    bad = copy_run(run_folder, sweep / "bad")
    (bad / "results.json").write_text("[" * 100_000 + "]" * 100_000)
    rows = {r["job"]: r for r in collect(sweep)}
    assert rows["bad"]["status"] == "corrupt" and "nested too deeply" in rows["bad"]["reason"]
    assert rows["good"]["status"] == "complete"


# -------------------------------------------- a checkpoint whose structure is damaged (#36 D6): one line each


def _y(c: dict, i: int, value: object) -> None:
    c["run_state"]["y"][i] = value


def _frozen_batch_of_two(c: dict) -> None:
    frozen = c["frozen_run_state"]
    frozen["y"] = [
        [torch.cat((h, h)) for h in v] if isinstance(v, list) else torch.cat((v, v))
        for v in frozen["y"]
    ]
    for k, v in frozen.items():
        if torch.is_tensor(v) and v.ndim:
            frozen[k] = torch.cat((v, v))


#: (what is changed, the entry the refusal names, what it says)
DAMAGED = [
    (lambda c: c.pop("run_state"), "no run_state"),
    (lambda c: c.__setitem__("run_state", [1, 2]), "run_state: must be a dict, got list"),
    (lambda c: c["run_state"].pop("track_max"), "run_state: no track_max"),
    (lambda c: c["run_state"].pop("diverged_at"), "run_state: no diverged_at"),
    (lambda c: c["run_state"].pop("clipped"), "run_state: no clipped"),
    (
        lambda c: c["run_state"].__setitem__("y", c["run_state"]["y"][:3]),
        r"run_state.y: must hold 5",
    ),
    (lambda c: c["run_state"].__setitem__("y", "y"), r"run_state.y: must be a list, got str"),
    (lambda c: _y(c, 1, [1.0, 2.0]), r"run_state.y\[1\]: must be a tensor, got list"),
    (
        lambda c: _y(c, 0, c["run_state"]["y"][0].long()),
        r"run_state.y\[0\]: must be a float tensor",
    ),
    (lambda c: _y(c, 0, c["run_state"]["y"][0][..., :1]), r"run_state.y\[0\]: shape \(1, 3, 1\)"),
    (lambda c: _y(c, 3, c["run_state"]["y"][3][0]), r"run_state.y\[3\]: must have 3 axes"),
    (
        lambda c: _y(c, 4, [torch.zeros(1, 3, 3)]),
        r"run_state.y\[4\]: holds 1 tensors, the state of",
    ),
    (lambda c: _y(c, 4, "h"), r"run_state.y\[4\]: must be a list, got str"),
    (
        lambda c: c["run_state"].__setitem__("active", c["run_state"]["active"].double()),
        "run_state.active: must be a bool tensor",
    ),
    (
        lambda c: c["run_state"].__setitem__("track_max", torch.zeros(1, 4)),
        r"run_state.track_max: shape \(1, 4\) does not fit",
    ),
    (
        lambda c: c["run_state"].__setitem__("active", torch.ones(2, dtype=torch.bool)),
        r"run_state.active: shape \(2,\) does not fit",
    ),
    (lambda c: c["run_state"].__setitem__("step", "40"), "run_state.step: must be a whole number"),
    (lambda c: c["run_state"].__setitem__("step", 40.0), "run_state.step: must be a whole number"),
    (lambda c: c["run_state"].__setitem__("step", -5), "run_state.step: must be a whole number"),
    (lambda c: c.__setitem__("dt", float("inf")), "dt: must be a positive finite number"),
    (lambda c: c.__setitem__("dt", "0.005"), "dt: must be a positive finite number"),
    (lambda c: c.__setitem__("params", c["params"][0]), "params: must have 3 axes"),
    (lambda c: c.__setitem__("params", c["params"][..., :2]), r"params: \(1, 3, 2\) do not fit"),
    (lambda c: c.__setitem__("history", [1]), "history: must be a dict, got list"),
    (lambda c: c["history"].__setitem__("gram", 1.0), r"history\['gram'\]: must be a tensor"),
    (
        lambda c: c["history"].__setitem__("gram", c["history"]["gram"][..., 0]),
        r"history\['gram'\]: shape \(1, 3, 3\) does not fit",
    ),
    (lambda c: c["history"].pop("gram_count"), "history: holds gram but no gram_count"),
    (
        lambda c: c["frozen_history"].pop("origin"),
        "frozen_history: must hold the entries of history",
    ),
    (lambda c: c.__setitem__("version", "3"), "version: must be a whole number"),
    (lambda c: c.__setitem__("version", 99), "version: 99 is newer than this drcc_torch reads"),
    (lambda c: c.__setitem__("config", ["seed=0"]), "config: must be a dict, got list"),
    (
        lambda c: c.__setitem__("critic_state", {"bogus": torch.zeros(2)}),
        "critic_state: holds 'bogus', which QuadraticCritic has not",
    ),
    (lambda c: c.__setitem__("critic_state", [1]), "critic_state: must be a dict, got list"),
    (_frozen_batch_of_two, "frozen_run_state: holds 2 batch elements, params 1"),
]


def _damaged(run_folder: Path, at: Path, change) -> Path:
    bad = copy_run(run_folder, at)
    ckpt = torch.load(bad / "checkpoint.pt", weights_only=True)
    change(ckpt)
    torch.save(ckpt, bad / "checkpoint.pt")
    return bad


#: one damage of each kind (a missing entry, a list for a tensor, a wrong shape, a wrong dtype, a foreign
#: critic entry), for every reader; every damage of :data:`DAMAGED` goes through ``load_run``
EACH_KIND = [DAMAGED[i] for i in (2, 7, 9, 13, 31)]


def _each_reader() -> list:
    every = [pytest.param(c, s, "load_run", id=f"load_run-{i}") for i, (c, s) in enumerate(DAMAGED)]
    return every + [
        pytest.param(c, s, reader, id=f"{reader}-{i}")
        for reader in ("resume", "auto", "evaluate")
        for i, (c, s) in enumerate(EACH_KIND)
    ]


@pytest.mark.parametrize("change, says, reader", _each_reader())
def test_a_checkpoint_of_damaged_structure_is_refused_in_one_line(
    tmp_path, run_folder, capsys, change, says, reader
):
    """Each reader of a checkpoint (``resume=DIR``, ``resume=auto`` in place, ``evaluate.py``, ``load_run``)
    refuses it naming the file and the entry, instead of a traceback from deep inside torch (the readers
    share :func:`~drcc_torch.workflow.io.read_checkpoint` and :func:`~drcc_torch.workflow.io.check_fits`)."""
    bad = _damaged(run_folder, tmp_path / "bad", change)
    said = rf"checkpoint.pt: (not a drcc_torch checkpoint \()?{says}"
    if reader == "evaluate":
        code, err = _evaluate(bad, capsys)
        assert code == 2 and err.count("\n") == 1 and re.search(said, err), err
        return
    with pytest.raises(ConfigError, match=said):
        if reader == "resume":
            resume_in_process(bad, tmp_path / "resumed", "logger=none", "sim.t_final=0.4")
        elif reader == "auto":
            write_status(bad, "interrupted", t=0.2, t_final=0.2)
            run_training(make_cfg(["logger=none", "sim.t_final=0.4", "resume=auto"]), bad)
        else:
            drcc_torch.load_run(bad)
    assert not (tmp_path / "resumed" / "results.json").exists()


def test_a_damaged_checkpoint_ends_the_command_line_in_one_line(tmp_path, run_folder):
    """The same through ``scripts/train.py`` itself: status 2, one line, no traceback."""
    bad = _damaged(run_folder, tmp_path / "bad", lambda c: _y(c, 1, "weights"))
    proc = train(tmp_path / "resumed", f"resume={bad}", "logger=none", "sim.t_final=0.4")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr[-2000:]
    assert "checkpoint.pt: run_state.y[1]: must be a tensor, got str" in proc.stderr


def test_a_checkpoint_that_inflates_to_more_than_its_cap_is_refused(
    tmp_path, run_folder, monkeypatch
):
    """A tensor that is a stride-0 view of one number (4 TiB for one number's bytes), and a zip member
    deflated to a few hundred kilobytes that torch.load would inflate to 256 MiB (here: above a cap of 1 MiB):
    refused before anything touches the view, and before torch.load."""
    import zipfile

    from drcc_torch.workflow import io as run_io

    views = _damaged(
        run_folder,
        tmp_path / "views",
        lambda c: c.__setitem__("wide", torch.zeros(1).expand(1 << 40)),
    )
    with pytest.raises(
        ConfigError, match=r"checkpoint.pt: its tensors hold \d{13} bytes, more than"
    ):
        drcc_torch.load_run(views)
    monkeypatch.setattr(run_io, "CHECKPOINT_FLOOR_BYTES", 1 << 20)
    bad = copy_run(run_folder, tmp_path / "bad")
    path = bad / "checkpoint.pt"
    with zipfile.ZipFile(path, "a", zipfile.ZIP_DEFLATED) as z:
        z.writestr("extra/0", b"\0" * (256 << 20))
    assert path.stat().st_size < 2 << 20
    with pytest.raises(
        ConfigError, match=r"checkpoint.pt: its members declare \d+ bytes, more than"
    ):
        drcc_torch.load_run(bad)
    with pytest.raises(ConfigError, match=r"checkpoint.pt: its members declare"):
        resume_in_process(bad, tmp_path / "resumed", "logger=none", "sim.t_final=0.4")
