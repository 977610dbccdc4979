"""The compiled chunk's package (sim/engine/packaged.py) and its name (sim/engine/fingerprint.py): what changes the name,
and that a package whose name missed a change is rebuilt, not used."""

from __future__ import annotations

import ast
import logging
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from drcc_torch.sim.engine import check, packaged
from drcc_torch.sim.engine.fingerprint import fingerprint


class _Gain(torch.nn.Module):
    def __init__(self, gain: float, init_weights: float = 0.0) -> None:
        super().__init__()
        self.register_buffer("gain", torch.tensor([gain, 2.0]))
        self.init_weights = init_weights

    untraced = ("init_weights",)


def _scaled(x: torch.Tensor) -> torch.Tensor:
    return 2 * x


def _shifted(x: torch.Tensor) -> torch.Tensor:
    return 2 * x + 1


def test_the_name_follows_values_shapes_and_code_not_identity():
    a = _Gain(1.5)
    assert fingerprint(a) == fingerprint(_Gain(1.5))  # another object computing the same
    assert fingerprint(a) != fingerprint(_Gain(1.25))  # a tensor's value
    assert fingerprint(a) == fingerprint(
        _Gain(1.5, init_weights=3.0)
    )  # an attribute the class calls untraced
    assert fingerprint(torch.zeros(2, 3)) != fingerprint(torch.zeros(3, 2))  # a shape
    assert fingerprint(torch.zeros(2, dtype=torch.float64)) != fingerprint(
        torch.zeros(2, dtype=torch.float32)
    )  # a dtype
    assert fingerprint(torch.zeros(3, 2).t()) != fingerprint(torch.zeros(2, 3))  # strides
    assert fingerprint(_scaled) != fingerprint(_shifted)  # a function's code
    assert fingerprint({"a": 1, "b": 0.5}) == fingerprint({"b": 0.5, "a": 1})  # no dict order
    assert fingerprint(0.3) != fingerprint(0.1 + 0.2)  # numbers exactly (0.30000000000000004)
    loop: list = [1]
    loop.append(loop)  # a cycle ends
    assert fingerprint(loop) == fingerprint(loop)


PACKAGE = Path(packaged.__file__).resolve().parents[2]


def test_the_code_a_segment_runs_imports_nothing_above_it():
    """The package name hashes only :data:`~drcc_torch.sim.engine.packaged.GRAPH_SOURCES` (``sim``, ``models``,
    ``errors.py``), which holds while none of them imports ``workflow``, ``studies`` or the package's top (which
    imports ``workflow``)."""
    files = [
        PACKAGE / "errors.py",
        *(PACKAGE / "sim").rglob("*.py"),
        *(PACKAGE / "models").rglob("*.py"),
    ]
    assert len(files) > 25
    above = []
    for path in files:
        for node in ast.walk(ast.parse(path.read_text())):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else ([node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            )
            above += [
                f"{path.name}: {n}"
                for n in names
                if n == "drcc_torch" or n.startswith(("drcc_torch.workflow", "drcc_torch.studies"))
            ]
    assert not above


def test_the_digest_follows_the_graph_sources_only(tmp_path):
    root = tmp_path / "drcc_torch"
    shutil.copytree(PACKAGE, root, ignore=shutil.ignore_patterns("__pycache__"))
    base = packaged.digest(root)
    assert base == packaged.digest(root) and len(base) == 16

    def edited(rel: str) -> str:
        path = root / rel
        text = path.read_text()
        path.write_text(text + "\n# an edit\n")
        try:
            return packaged.digest(root)
        finally:
            path.write_text(text)

    for rel in ("workflow/cli.py", "workflow/plots.py", "studies/paper.py", "__init__.py"):
        assert edited(rel) == base, rel
    changed = {
        edited(rel)
        for rel in (
            "sim/field.py",
            "sim/stepper.py",
            "models/cost.py",
            "models/critics/quadratic.py",
            "errors.py",
        )
    }
    assert base not in changed and len(changed) == 5


def _gain_of(k):
    def fn(x):
        return (x * k, x.sum())

    return fn


@pytest.mark.filterwarnings(
    "error::FutureWarning"
)  # torch's own pytree deprecation notices stay inside a build
def test_a_package_that_disagrees_with_its_reference_is_rebuilt(tmp_path, monkeypatch, caplog):
    """A package built for ``3x`` found under the name of ``2x`` (as if the name missed a change): the first call
    checks it against the eager function, warns, builds ``2x``'s package and gives its numbers."""
    monkeypatch.setenv("TORCHINDUCTOR_CACHE_DIR", str(tmp_path))
    x = torch.arange(4.0, dtype=torch.float64)
    packaged.forget()
    three = packaged.Packaged(_gain_of(3.0), "shared", _gain_of(3.0))
    assert not three.on_disk
    torch.testing.assert_close(three(x)[0], 3 * x, rtol=0, atol=0)
    assert three.on_disk and packaged.package_path("shared").is_relative_to(tmp_path)
    packaged.forget()
    two = packaged.Packaged(_gain_of(2.0), "shared", _gain_of(2.0))
    with caplog.at_level(logging.WARNING, logger="drcc_torch.sim"):
        got = two(x)
    assert any("disagrees with the eager step" in m for m in caplog.messages)
    torch.testing.assert_close(got[0], 2 * x, rtol=0, atol=0)
    torch.testing.assert_close(got[1], x.sum(), rtol=0, atol=0)
    packaged.forget()
    again = packaged.Packaged(
        _gain_of(2.0), "shared", _gain_of(2.0)
    )  # the rebuilt package serves the next process
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="drcc_torch.sim"):
        torch.testing.assert_close(again(x)[0], 2 * x, rtol=0, atol=0)
    assert not caplog.messages
    packaged.forget()
    # a process that loads it and ends with the package's owner still referenced (as a building process was seen
    # to keep its stepper) leaves no copy of the package's files behind: the loader unpacks it to a temporary
    # folder that it removes only when it is freed
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    subprocess.run(
        [sys.executable, "-c", _KEPT_TO_THE_END],
        check=True,
        timeout=120,
        env={**os.environ, "TORCHINDUCTOR_CACHE_DIR": str(tmp_path), "TMPDIR": str(tmp)},
    )
    assert not list(tmp.iterdir())


_KEPT_TO_THE_END = """
import ctypes, torch
from drcc_torch.sim.engine.packaged import Packaged
fn = lambda x: (x * 2.0, x.sum())
owner = Packaged(fn, "shared", fn)
ctypes.pythonapi.Py_IncRef(ctypes.py_object(owner))  # never freed
assert torch.equal(owner(torch.arange(4.0, dtype=torch.float64))[0], torch.tensor([0.0, 2, 4, 6], dtype=torch.float64))
"""


def test_a_build_hands_its_settings_to_aotinductor(tmp_path, monkeypatch):
    """The settings a package is named with (``Packaged.configs``, e.g. the large-batch one) are the ones its
    build compiles with; a failed build leaves no file and is not tried again in the process."""
    import torch._inductor

    monkeypatch.setenv("TORCHINDUCTOR_CACHE_DIR", str(tmp_path))
    packaged.forget()
    seen = []

    def build(program, package_path, inductor_configs):
        seen.append(dict(inductor_configs))
        raise RuntimeError("no compiler here")

    monkeypatch.setattr(torch._inductor, "aoti_compile_and_package", build)
    configs = packaged.inductor_configs(packaged.LARGE)
    p = packaged.Packaged(_gain_of(2.0), "settings", _gain_of(2.0), configs=configs)
    for _ in range(2):
        with pytest.raises((RuntimeError, packaged.Refused)):
            p(torch.arange(4.0, dtype=torch.float64))
    assert seen == [configs] and configs["realize_opcount_threshold"] == 4
    assert p.failed and not list(tmp_path.rglob("*.pt2"))
    packaged.forget()


@pytest.mark.slow  # one torch.compile of the paper segment, about 60 s
def test_a_segment_that_cannot_be_packaged_is_compiled_in_the_process(
    tmp_path, monkeypatch, caplog
):
    """torch.export failing (an operation it does not take) costs a warning, not the run: the segment is
    compiled by torch.compile instead, once per process, with the eager numbers."""
    import drcc_torch

    monkeypatch.setenv("TORCHINDUCTOR_CACHE_DIR", str(tmp_path))
    packaged.forget()

    def refuse(*args, **kwargs):
        raise NotImplementedError("an operation export does not take")

    monkeypatch.setattr(torch.export, "export", refuse)
    common = ["logger=none", "ablation.frozen=false", "sim.t_final=0.5"]
    runs = []
    for _ in range(2):
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="drcc_torch.sim"):
            runs.append(drcc_torch.compose([*common, "sim.compile=true"]).run())
        warned = [m for m in caplog.messages if "could not be packaged" in m]
        assert (
            warned if not runs[1:] else not warned
        )  # the first run says so (the segment, then its chunks); the second not

    assert not any(tmp_path.rglob("*.pt2"))
    eager = drcc_torch.compose([*common, "sim.compile=false"]).run()
    for r in runs:
        assert r.stats["compiled"]
        torch.testing.assert_close(r.params, eager.params, rtol=0, atol=1e-10)
    packaged.forget()


@pytest.mark.slow  # two package builds and a torch.compile, about 3 minutes
def test_a_segment_that_records_wrongly_is_refused_and_recorded_outside(tmp_path, monkeypatch):
    """vl2010 with the quartic polynomial critic and probing: inductor miscompiles the segment that records its
    points in place (1e-4 after two steps). The package's check refuses it, marks it so that later processes do
    not build it again, and the run records outside the graph, with the eager numbers."""
    import drcc_torch
    from drcc_torch.sim.rollout import segment_package

    monkeypatch.setenv("TORCHINDUCTOR_CACHE_DIR", str(tmp_path))
    packaged.forget()
    common = [
        "logger=none",
        "experiment=vl2010",
        "critic=polynomial",
        "critic.degree=4",
        "init.state=[[0.3,0.3]]",
        "excitation.amplitude=1.5",
        "learning.alpha=20",
        "sim.t_final=2",
    ]
    run = drcc_torch.compose([*common, "sim.compile=true"])
    compiled = run.run()
    assert list(tmp_path.rglob("*.refused"))
    eager = drcc_torch.compose([*common, "sim.compile=false"]).run()
    torch.testing.assert_close(compiled.params, eager.params, rtol=0, atol=1e-10)
    torch.testing.assert_close(compiled.x, eager.x, rtol=0, atol=1e-10)
    package = segment_package(run.field, run.start_state(), run.integrator, run.settings)
    assert not package.refused  # auto's warm check now names the segment that records outside
    packaged.forget()


@pytest.mark.parametrize("honest", [True, False])
def test_the_torch_compile_fallback_is_checked_against_the_eager_steps(honest, monkeypatch, caplog):
    """A network critic's segment goes to torch.compile (not packaged); its first call in the process is checked
    against the eager steps as a package's is. Here ``torch.compile`` is replaced by the segment's eager reference
    (honest) or by one whose first-point residual is off by 1e-6: the first runs compiled, the second warns and goes on
    eagerly, and both give the eager run's numbers exactly."""
    import drcc_torch
    from drcc_torch.sim.engine import compiled

    monkeypatch.setattr(compiled, "_FALLBACKS", {})
    monkeypatch.setattr(compiled, "_CHECKED", {})

    def fake_compile(
        fn, **kwargs
    ):  # fn: the stepper's segment graph; its eager reference stands in for its code
        def run(*args):
            state, first = fn.__self__._reference(*args)
            return state, (first if honest else first._replace(residual=first.residual + 1e-6))

        return run

    monkeypatch.setattr(torch, "compile", fake_compile)
    common = [
        "logger=none",
        "experiment=vl2010",
        "critic=mlp_pd",
        "critic.hidden=[5]",
        "critic.output_dim=3",
        "sim.t_final=0.3",
        "sim.dt=0.02",
        "sim.log_every=4",
        "batch.size=2",
        "init.state=[-1,1]",
    ]
    eager = drcc_torch.compose([*common, "sim.compile=false"]).run()
    with caplog.at_level(logging.WARNING, logger="drcc_torch.sim"):
        compiled = drcc_torch.compose([*common, "sim.compile=true"]).run()
    warned = [m for m in caplog.messages if "disagrees with the eager steps" in m]
    assert compiled.stats["compiled"] is honest and bool(warned) is not honest
    assert (eager.params[-1] - eager.params[0]).abs().max() > 1e-4  # the critic learned something
    for name in ("x", "params", "u", "residual"):
        torch.testing.assert_close(
            compiled.trajectory()[name], eager.trajectory()[name], rtol=0, atol=0
        )


def test_disagreement_compares_tensors_numbers_and_absent_signals():
    """The check's comparison: within RTOL of each other agrees; a number stands for its 0-d tensor; a signal
    absent (None) on both sides agrees, on one side does not; shapes and integer values must match exactly."""
    x = torch.tensor([[1.0, 2.0]], dtype=torch.float64)
    assert (
        check.disagreement(
            [x, torch.tensor(0.5), None, torch.tensor(3)],
            [x * (1 + 1e-12), 0.5, None, torch.tensor(3)],
        )
        is None
    )
    assert "output 0" in check.disagreement([x], [x + 1e-6])
    assert "output 1" in check.disagreement([x, None], [x, x])
    assert "shape" in check.disagreement([x], [x.T])
    assert "differs" in check.disagreement([torch.tensor(2)], [torch.tensor(3)])
    assert "outputs" in check.disagreement([x], [x, x])
