"""Every command the README shows, in its fenced ``bash`` blocks and its "From Python" block, is one of:

- ``install``: the two set-up commands of "Install, run, test" (CI runs the second exactly, ``.ci/run``;
  tests/test_docs.py checks that); not rerun here;
- ``cluster``: a command naming SLURM, which cannot run without a cluster: only its composition is checked
  (every job of its sweep composes and builds with the SLURM launcher selected, and the jobs form the groups
  the README says);
- ``server``: TensorBoard, which serves until stopped: only that it reads the folder it is pointed at
  (``tensorboard --inspect``, after the runs have written their events);
- ``run``: a command of the project's scripts (``scripts/train.py``, ``reproduce_paper.py``, ``summarize.py``)
  or a line of the Python block, run by the ``slow`` test below as a user would, made short and contained.

A command that falls into no class (or into two), or a ``run`` command that :func:`plan` does not know how to
shorten, fails :func:`test_every_readme_command_has_a_class` with its line: a new README command needs a class
and a way to be checked here.
"""

from __future__ import annotations

import dataclasses
import json
import re
import shlex
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from conftest import ROOT
from test_critic_runs import doc_block

README = ROOT / "README.md"
#: what the slow test appends to every run of ``scripts/train.py`` (after the command's own overrides, so that
#: these win: a command's ``sim.t_final=60`` runs as 0.1 s)
SHORT = ("sim.t_final=0.1", "figures=false", "logger=none", "progress=false")
T_SHORT = 0.1
#: the scripts a ``run`` command may start, as the README writes them
SCRIPTS = ("scripts/train.py", "scripts/reproduce_paper.py", "scripts/summarize.py")
#: modules of the user's own that README commands name (``_target_=my_nets.Net``, a YAML's ``_target_``): the
#: docs page and the text of the block that holds each one's code, as the README's links point to them
USER_MODULES = {
    "my_nets": ("custom_critic.md", "class Net(nn.Module)"),
    "my_systems": ("guide/extending.md", "class DoubleIntegrator"),
}
#: the folders and files of the checkout that the README's commands write to when run as they are
WRITTEN = ("outputs", "multirun", "runs", "reports/paper", "myconf", "my_nets.py", "my_systems.py")


@dataclasses.dataclass
class Command:
    line: str  #: as the README shows it, less a trailing ``# comment``
    raw: str  #: the line with its comment
    section: str  #: the ``## `` heading it is under
    lang: str  #: ``bash`` or ``python``
    block: int  #: which fenced block of the README (0-based, over all languages)

    @property
    def argv(self) -> list[str]:
        return shlex.split(self.line, comments=True) if self.lang == "bash" else []


def _without_comment(raw: str) -> str:
    """A shell line less its trailing ``# comment`` (a ``#`` inside quotes is no comment: shlex decides)."""
    argv = shlex.split(raw, comments=True)
    for m in re.finditer(r"\s#", raw):
        try:
            if shlex.split(raw[: m.start()]) == argv:
                return raw[: m.start()].strip()
        except ValueError:  # the '#' is inside quotes
            continue
    return raw.strip()


def readme_commands() -> list[Command]:
    """Each non-empty line of the README's ``bash`` blocks and of the ``python`` block of "From Python"."""
    out, section, block = [], "", -1
    lines = README.read_text().splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("## "):
            section = line[3:].strip()
        fence = re.match(r"^```(\w*)\s*$", line)
        if fence:
            block += 1
            lang, body = fence.group(1), []
            i += 1
            while not lines[i].startswith("```"):
                body.append(lines[i])
                i += 1
            if lang == "bash" or (lang == "python" and section == "From Python"):
                joined = "\n".join(body).replace("\\\n", " ")  # a command continued over lines
                for raw in joined.splitlines():
                    if not raw.strip():
                        continue
                    if lang == "bash":
                        text = _without_comment(raw)
                    else:
                        text = re.sub(r"\s+#.*$", "", raw).strip()
                    out.append(Command(text, raw.strip(), section, lang, block))
        i += 1
    return out


def readme_files() -> dict[str, str]:
    """The README's ``yaml`` blocks whose first line names the file they are (``# myconf/system/x.yaml``)."""
    files = {}
    for body in re.findall(r"```yaml\n(.*?)```", README.read_text(), flags=re.S):
        first = body.splitlines()[0]
        if first.startswith("# ") and first.endswith(".yaml"):
            files[first[2:].strip()] = body
    return files


def _is_install(c: Command) -> bool:
    return c.argv[:3] == ["python3", "-m", "venv"]


def _is_cluster(c: Command) -> bool:
    return c.lang == "bash" and "slurm" in c.line.lower()


def _is_server(c: Command) -> bool:
    return c.argv[:1] == ["tensorboard"]


def _is_run(c: Command) -> bool:
    if c.lang == "python":
        return True
    return (
        len(c.argv) >= 2 and c.argv[0] == "python" and c.argv[1] in SCRIPTS and not _is_cluster(c)
    )


CLASSES = {"install": _is_install, "cluster": _is_cluster, "server": _is_server, "run": _is_run}


def classify(c: Command) -> list[str]:
    return [name for name, test in CLASSES.items() if test(c)]


def _sweep_jobs(overrides: list[str]) -> list[list[str]]:
    """The jobs Hydra's basic sweeper makes of a multirun's overrides (the cartesian product of the lists)."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parsed = OverridesParser.create().parse_overrides(overrides)
    return [list(job) for batch in BasicSweeper.split_arguments(parsed, None) for job in batch]


def _group_options(overrides: list[str]) -> int:
    """How many combinations of config-group options (``critic=quadratic,mlp``) a multirun sweeps."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    groups = {p.name for p in (ROOT / "conf").iterdir() if p.is_dir()}
    n = 1
    for o in OverridesParser.create().parse_overrides(overrides):
        if o.is_sweep_override() and o.get_key_element() in groups:
            n *= len(list(o.sweep_string_iterator()))
    return n


# ---------------------------------------------------------------------------------------------------------
# the slow test's plan: each run and server command as the command line it runs, its folder and its checks


@dataclasses.dataclass
class Step:
    command: Command
    argv: list[str]
    cwd: Path
    check: Callable[[subprocess.CompletedProcess], list[str]]
    files: dict[Path, str] = dataclasses.field(default_factory=dict)  #: written before it runs


def _results(folder: Path) -> list[str]:
    """What is wrong with the run folder ``folder`` of a shortened run (empty: nothing)."""
    file = folder / "results.json"
    if not file.is_file():
        return [f"no {file}"]
    res = json.loads(file.read_text())
    bad = []
    if abs(res["t_final"] - T_SHORT) > 1e-9:
        bad.append(f"{file}: t_final {res['t_final']}, not the shortened {T_SHORT}")
    if any(res["diverged"]):
        bad.append(f"{file}: batch elements diverged: {res['diverged']}")
    return bad


def _user_files(tokens: list[str], work: Path) -> dict[Path, str]:
    """The files a ``train.py`` command needs in the folder it runs from: the README's YAMLs under a
    ``--config-dir`` it names, and the user modules named by their ``_target_`` (:data:`USER_MODULES`)."""
    files: dict[Path, str] = {}
    if "--config-dir" in tokens:
        conf = tokens[tokens.index("--config-dir") + 1]
        for name, text in readme_files().items():
            if name.startswith(conf.rstrip("/") + "/"):
                files[work / name] = text
    targets = [t.split("=", 1)[1] for t in tokens if "._target_=" in t or t.startswith("_target_=")]
    targets += re.findall(r"^_target_:\s*(\S+)", "\n".join(files.values()), flags=re.M)
    for target in targets:
        module = target.rsplit(".", 1)[0]
        if module.split(".")[0] in ("drcc_torch", "torch"):
            continue
        if module not in USER_MODULES:
            raise LookupError(f"no source for the user module {module!r} ({target})")
        page, containing = USER_MODULES[module]
        files[work / f"{module}.py"] = doc_block(page, "python", containing)
    return files


def plan(commands: list[Command], tmp: Path) -> list[Step]:
    """The ``run`` and ``server`` commands as the slow test runs them, in README order, into ``tmp``.

    ``scripts/train.py``: from the repository root with ``hydra.run.dir`` (or ``hydra.sweep.dir``) in ``tmp``
    and :data:`SHORT` appended after the command's own overrides (so a command's ``sim.t_final=60`` runs
    0.1 s); the first single run and the first sweep keep their logger (TensorBoard), which the Watch command
    reads. A command that needs files of the user's (``--config-dir myconf``, ``critic.net._target_=my_nets.Net``)
    runs from a folder in ``tmp`` holding them, as the pages they come from say (``python
    /path/to/scripts/train.py``). ``--help``: as it is. ``reproduce_paper.py --out reports/paper``: ``--out`` in
    ``tmp`` and ``--quick``. ``summarize.py multirun/DATE/TIME``: the folder of the sweep before it.
    ``tensorboard --logdir outputs``: ``--inspect`` of the runs' root in ``tmp`` (and of the sweep's folder, which
    its comment names). The "From Python" block: its text in a subprocess, with :data:`SHORT` appended to the
    overrides of its ``compose`` and ``train`` calls and ``runs/vl`` in ``tmp``.
    """
    steps: list[Step] = []
    sweep: Path | None = None
    single_logged = sweep_logged = False
    outputs = tmp / "outputs"
    py = sys.executable
    for k, c in enumerate(commands):
        kind = classify(c)
        if kind != ["run"] and kind != ["server"]:
            continue
        if c.lang == "python":
            if steps and steps[-1].command.block == c.block:
                continue  # the block runs as one script, at its first line
            steps.append(_python_step(c, tmp))
            continue
        argv = c.argv
        if kind == ["server"]:
            steps.append(_server_step(c, outputs, sweep))
            continue
        script, args = argv[1], argv[2:]
        if script == "scripts/train.py":
            if "--help" in args or "-h" in args:
                steps.append(Step(c, [py, str(ROOT / script), *args], ROOT, _help_check))
                continue
            files = _user_files(args, tmp / f"work{k}")
            cwd = tmp / f"work{k}" if files else ROOT
            multirun = "-m" in args or "--multirun" in args
            extra = list(SHORT)
            if multirun:
                folder = tmp / "multirun" / str(k)
                where = f"hydra.sweep.dir={folder}"
                keep = not sweep_logged
                sweep_logged, sweep = True, folder
                overrides = [a for a in args if "=" in a and not a.startswith("-")]
                jobs = len(_sweep_jobs(overrides))
                check = _sweep_check(folder, jobs)
            else:
                folder = outputs / str(k)
                where = f"hydra.run.dir={folder}"
                keep = not single_logged
                single_logged = True
                check = _run_check(folder, keep)
            if keep:
                extra.remove("logger=none")
            steps.append(Step(c, [py, str(ROOT / script), *args, where, *extra], cwd, check, files))
        elif script == "scripts/reproduce_paper.py":
            out = tmp / "paper"
            args = list(args)
            if "--out" not in args:
                raise LookupError(f"{c.line}: no --out")
            args[args.index("--out") + 1] = str(out)
            args += [] if "--quick" in args else ["--quick"]
            steps.append(Step(c, [py, str(ROOT / script), *args], ROOT, _report_check(out)))
        elif script == "scripts/summarize.py":
            if sweep is None:
                raise LookupError(f"{c.line}: no sweep before it in the README")
            args = [str(sweep) if a == "multirun/DATE/TIME" else a for a in args]
            grouped = "--group-by" in args
            steps.append(
                Step(c, [py, str(ROOT / script), *args], ROOT, _summary_check(sweep, grouped))
            )
    return steps


def _run_check(folder: Path, logged: bool) -> Callable:
    def check(proc: subprocess.CompletedProcess) -> list[str]:
        bad = _results(folder)
        if logged and not list(folder.glob("events.out.tfevents.*")):
            bad.append(f"{folder}: no TensorBoard events")
        return bad

    return check


def _sweep_check(folder: Path, jobs: int) -> Callable:
    def check(proc: subprocess.CompletedProcess) -> list[str]:
        bad = []
        if f"{jobs} of {jobs} jobs complete" not in proc.stdout + proc.stderr:
            bad.append(f"the sweep does not end with '{jobs} of {jobs} jobs complete'")
        done = sorted(p.parent for p in folder.glob("*/results.json"))
        if len(done) != jobs:
            bad.append(f"{folder}: {len(done)} job folders with results.json, not {jobs}")
        for job in done:
            bad += _results(job)
        return bad

    return check


def _help_check(proc: subprocess.CompletedProcess) -> list[str]:
    # the README's comment: "the common keys, groups, launchers, examples"
    wanted = ("== Common keys ==", "== Config groups ==", "== Launchers ==", "== Examples ==")
    return [f"--help has no {w!r}" for w in wanted if w not in proc.stdout]


def _report_check(out: Path) -> Callable:
    def check(proc: subprocess.CompletedProcess) -> list[str]:
        return [] if (out / "REPORT.md").is_file() else [f"no {out / 'REPORT.md'}"]

    return check


def _summary_check(sweep: Path, grouped: bool) -> Callable:
    def check(proc: subprocess.CompletedProcess) -> list[str]:
        names = ["summary.csv", *(["summary_grouped.csv"] if grouped else [])]
        return [f"no {sweep / n}" for n in names if not (sweep / n).is_file()]

    return check


def _tensorboard() -> list[str]:
    exe = Path(sys.executable).parent / "tensorboard"
    return [str(exe)] if exe.is_file() else [sys.executable, "-m", "tensorboard.main"]


def _server_step(c: Command, outputs: Path, sweep: Path | None) -> Step:
    args = c.argv[1:]
    logdir = args[args.index("--logdir") + 1]
    if logdir != "outputs":
        raise LookupError(f"{c.line}: a log folder other than outputs")
    dirs = [outputs] + ([sweep] if "multirun/DATE/TIME" in c.raw and sweep is not None else [])
    # --inspect reads the event files of a folder and prints their tags, without serving
    argv = [
        "bash",
        "-c",
        " && ".join(shlex.join([*_tensorboard(), "--inspect", "--logdir", str(d)]) for d in dirs),
    ]

    def check(proc: subprocess.CompletedProcess) -> list[str]:
        found = proc.stdout.count("Found event files in:")
        return [] if found == len(dirs) else [f"TensorBoard found event files in {found} of {dirs}"]

    return Step(c, argv, ROOT, check)


#: run after the README's Python block: what its comments say it made
PYTHON_EPILOGUE = """
import torch
assert rollout.metrics["tracking_error_final"].shape[0] == 1  # metrics (B, N)
assert isinstance(run, drcc_torch.LoadedRun) and (run.run_dir / "results.json").is_file()
assert torch.isfinite(run.value(torch.zeros(2), agent=0)).all()
print("the README's Python block ran")
"""


def _python_step(first: Command, tmp: Path) -> Step:
    text = README.read_text().split("## From Python", 1)[1].split("```python\n", 1)[1]
    code = text.split("```", 1)[0]
    if code.count('"runs/vl"') < 1:
        raise LookupError("the Python block no longer writes runs/vl")
    code = code.replace('"runs/vl"', repr(str(tmp / "runs" / "vl")))
    prelude = (
        "import drcc_torch\n"
        f"SHORT = {list(SHORT)!r}\n"
        "_compose, _train = drcc_torch.compose, drcc_torch.train\n"
        "drcc_torch.compose = lambda ov=None, *a, **k: _compose([*(ov or []), *SHORT], *a, **k)\n"
        "drcc_torch.train = lambda ov, out, *a, **k: _train([*(ov or []), *SHORT], out, *a, **k)\n"
    )
    script = tmp / "readme_python.py"
    epilogue = PYTHON_EPILOGUE

    def check(proc: subprocess.CompletedProcess) -> list[str]:
        bad = _results(tmp / "runs" / "vl")
        return bad + ([] if "the README's Python block ran" in proc.stdout else ["no epilogue"])

    return Step(
        first, [sys.executable, str(script)], ROOT, check, {script: prelude + code + epilogue}
    )


# ---------------------------------------------------------------------------------------------------------


def test_every_readme_command_has_a_class():
    """Each command falls into exactly one class, and the slow test knows how to run each ``run`` and
    ``server`` command (nothing is run here)."""
    commands = readme_commands()
    table = "\n".join(f"{'/'.join(classify(c)) or '?':8} {c.line}" for c in commands)
    unclassed = [c.line for c in commands if len(classify(c)) != 1]
    assert not unclassed, (
        "README commands in no class or in several (give each one a class in "
        "tests/test_readme_commands.py):\n" + "\n".join(unclassed) + f"\n\nall:\n{table}"
    )
    by_class = {name: [c for c in commands if classify(c) == [name]] for name in CLASSES}
    # install: the two commands of "Install, run, test"; the first ends with the run the README shows next
    install = by_class["install"]
    assert [c.block for c in install] == [install[0].block] * 2 and len(install) == 2, table
    assert install[0].section.startswith("Install")
    first_run = install[0].line.rsplit("&& ", 1)[1]
    assert first_run == ".venv/bin/python scripts/train.py"
    assert "python scripts/train.py" in [c.line for c in by_class["run"]]
    assert install[1].line in (ROOT / ".ci" / "run").read_text().splitlines()
    # every run and server command has a step in the slow test, the Python block one for all its lines
    steps = plan(commands, Path("/nonexistent/readme-commands"))
    python_blocks = {c.block for c in by_class["run"] if c.lang == "python"}
    bash = [c for c in by_class["run"] + by_class["server"] if c.lang == "bash"]
    assert len(steps) == len(bash) + len(python_blocks) == len(bash) + 1
    assert by_class["cluster"] and by_class["server"], table


def test_the_server_command_names_the_folders_runs_write():
    """``tensorboard --logdir outputs`` (or a sweep's ``multirun/DATE/TIME``): the roots of the folders a run
    and a sweep write by default; TensorBoard is a dependency, there to start."""
    import importlib.util

    from omegaconf import OmegaConf

    conf = OmegaConf.to_container(OmegaConf.load(ROOT / "conf" / "config.yaml"), resolve=False)
    run_dir, sweep_dir = conf["hydra"]["run"]["dir"], conf["hydra"]["sweep"]["dir"]
    (server,) = [c for c in readme_commands() if classify(c) == ["server"]]
    logdir = server.argv[server.argv.index("--logdir") + 1]
    assert run_dir.startswith(f"{logdir}/${{now:")
    assert "multirun/DATE/TIME" in server.raw and sweep_dir.startswith("multirun/${now:")
    assert importlib.util.find_spec("tensorboard") is not None


def test_cluster_only_commands_compose():
    """A SLURM command cannot run here. What can be checked without a cluster: every job of its sweep composes
    with the SLURM launcher selected and builds its experiment, the launcher hands groups to submitit's SLURM
    launcher (importable), and the jobs form one group per value of the keys that cannot be batched."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.utils import get_class
    from omegaconf import open_dict

    from drcc_torch.workflow.api import compose_config
    from drcc_torch.workflow.batched import group_key
    from drcc_torch.workflow.config import build_seeded

    cluster = [c for c in readme_commands() if classify(c) == ["cluster"]]
    assert cluster
    saved = HydraConfig.instance().cfg
    try:
        for c in cluster:
            args = c.argv[2:]
            assert c.argv[:2] == ["python", "scripts/train.py"] and args[0] == "-m", c.line
            jobs = _sweep_jobs(args[1:])
            keys = set()
            for job in jobs:
                cfg = compose_config(job, return_hydra_config=True)
                launcher = cfg.hydra.launcher
                assert launcher._target_.endswith("BatchedLauncher"), c.line
                assert "slurm" in launcher.groups_on._target_.lower(), c.line
                get_class(launcher.groups_on._target_)
                HydraConfig.instance().set_config(cfg)  # a job's interpolations resolve in it
                task = cfg.copy()
                with open_dict(task):
                    del task["hydra"]
                keys.add(group_key(task))
                build_seeded(task)
            # jobs that differ only in values batch; one group (one SLURM job) per swept group option
            assert len(keys) == _group_options(args[1:]), (c.line, len(keys))
    finally:
        HydraConfig.instance().cfg = saved


def _written() -> dict[str, int]:
    """Every file under the checkout's paths that the README's commands write to, with its mtime."""
    out = {}
    for name in WRITTEN:
        path = ROOT / name
        for p in [path] if path.is_file() else path.rglob("*") if path.is_dir() else []:
            if p.is_file():
                out[str(p.relative_to(ROOT))] = p.stat().st_mtime_ns
    return out


@pytest.mark.slow  # 2.5 min on two busy cores: 13 short runs, a 6-job sweep, reproduce_paper --quick (50 s)
def test_every_run_command_runs(tmp_path):
    """Every ``run`` command of the README exits 0, shortened and contained as :func:`plan` says (its
    ``sim.t_final`` overridden after its own by 0.1 s, ``figures=false``, ``logger=none`` but where TensorBoard
    reads the run, ``progress=false``, folders in ``tmp_path``), and leaves what it should (a results.json
    with no diverged element, a sweep's "N of N jobs complete", the report, the summary); the ``server``
    command then finds the runs' TensorBoard events. Nothing is written into the checkout."""
    before = _written()
    failures, timing = [], []
    for step in plan(readme_commands(), tmp_path):
        for path, text in step.files.items():
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
        start = time.perf_counter()
        proc = subprocess.run(step.argv, cwd=step.cwd, capture_output=True, text=True, timeout=600)
        timing.append(f"{time.perf_counter() - start:6.1f} s  {step.command.line}")
        problems = [f"exit {proc.returncode}"] if proc.returncode else step.check(proc)
        if problems:
            failures.append(
                f"{step.command.line}\n  ran: {shlex.join(step.argv)}\n  "
                + "\n  ".join(problems)
                + f"\n  stderr: {proc.stderr[-2000:]}"
            )
    print("\n".join(timing))
    assert not failures, "\n\n".join(failures) + "\n\n" + "\n".join(timing)
    assert _written() == before, "a README command wrote into the checkout"
