"""``sim.compile=auto``: the cost model's arithmetic, the operation count, the compiled package's name, the
choice a run makes and records."""

from __future__ import annotations

import logging
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
import torch

from conftest import make_cfg
from drcc_torch.sim.engine import autocompile as ac
from drcc_torch.sim.state import RunState
from drcc_torch.sim.stepper import Stepper
from drcc_torch.sim.engine.packaged import (
    INDUCTOR_CONFIGS,
    INLINE_UNIT_GROWTH,
    LARGE,
    SCALAR,
    inlining_configs,
    inductor_configs,
    package_path,
)
from drcc_torch.sim.rollout import segment_package
from drcc_torch.workflow.config import build_experiment


def test_the_cost_model_by_hand():
    """The paper run's numbers written out: 389 operations writing 2.9k elements, no matrix product, 6000
    steps; then a network critic's step, whose elements and products dominate."""
    paper = ac.Cost(ops=389, elements=2900, flops=0)
    eager = 6000 * (389 * 4.5e-6 + 2900 * 6e-10)
    cold = 16.0 + 389 * 0.05 + 6000 * (2.5e-5 + 2900 * 1.35e-10)
    warm = 0.3 + 6000 * (2.5e-5 + 2900 * 1.35e-10)
    c = ac.choose(paper, 6000, warm=False)
    assert c.eager_s == pytest.approx(eager, rel=1e-12) and c.compiled_s == pytest.approx(
        cold, rel=1e-12
    )
    assert not c.compile  # 35.6 s compiled against 10.5 s eager
    w = ac.choose(paper, 6000, warm=True)
    assert w.compiled_s == pytest.approx(warm, rel=1e-12) and w.compile  # 0.45 s against 10.5 s
    # a short run never pays, a long large batch does from a cold cache
    assert not ac.choose(paper, 20, warm=True).compile
    big = ac.Cost(ops=377, elements=1_424_388, flops=0)  # B = 1024
    assert ac.choose(big, 40000, warm=False).compile  # 43.5 s against 102 s
    assert "eager" in c.describe() and "cold cache" in c.describe() and "compiled" in w.describe()
    assert "389 operations, 2.9k elements and 0 multiply-adds per step" in c.describe()
    # replayed from its trace (sim.trace), the eager run costs a third: still eager against a cold build; a
    # large batch pays for a cold build later than at Python's price
    t = ac.choose(paper, 6000, warm=False, traced=True)
    assert (
        t.eager_s == pytest.approx(0.1 + 6000 * (389 * 1.6e-6 + 2900 * 6e-10), rel=1e-12)
        and not t.compile
    )
    assert (
        "auto: eager, traced" in t.describe()
        and ac.choose(paper, 6000, warm=True, traced=True).compile
    )
    assert not ac.choose(big, 20000, warm=False, traced=True).compile  # 39.2 s against 29.2 s
    assert ac.choose(big, 100000, warm=False, traced=True).compile  # 56.5 s against 146 s
    # the extrapolating network critic: its products are the same arithmetic compiled or not
    net = ac.Cost(ops=1665, elements=16_528_105, flops=62_995_712)
    n = ac.choose(net, 3000, warm=False)
    step = 1665 * 4.5e-6 + 16_528_105 * 6e-10 + 62_995_712 * 1e-10  # 23.8 ms, as measured
    assert n.eager_s == pytest.approx(3000 * step, rel=1e-12) and not n.compile
    assert ac.choose(net, 3000, warm=True).compile


def test_the_counter_sees_elements_and_matrix_products():
    a, b = torch.ones(3, 4, dtype=torch.float64), torch.ones(4, 5, dtype=torch.float64)
    assert ac.count_cost(lambda _: a @ b, None) == ac.Cost(1, 0, 3 * 5 * 4)
    batch = torch.ones(7, 3, 4, dtype=torch.float64), torch.ones(7, 4, 2, dtype=torch.float64)
    assert ac.count_cost(lambda _: torch.bmm(*batch), None).flops == 7 * 3 * 2 * 4
    bias = torch.ones(3, 5, dtype=torch.float64)
    assert ac.count_cost(lambda _: torch.addmm(bias, a, b), None).flops == 3 * 5 * 4
    assert ac.count_cost(lambda _: (a + 1.0).sin(), None) == ac.Cost(2, 24, 0)
    # an einsum of a gain and a regressor reaches the dispatcher as a batched product
    gain, phi = torch.ones(2, 6, 6, dtype=torch.float64), torch.ones(2, 6, 3, dtype=torch.float64)
    assert (
        ac.count_cost(lambda _: torch.einsum("bij,bjk->bik", gain, phi), None).flops
        == 2 * 6 * 3 * 6
    )


def _probe(overrides):
    exp = build_experiment(make_cfg(["logger=none", "ablation.frozen=false", *overrides]))
    y0 = exp.initial_state()
    law = exp.field.learning
    s = RunState.initial(y0, law.safeguarded).internal()
    stepper = Stepper(exp.field, exp.integrator, exp.settings.dt, 1e6, 10.0)
    return ac.count_ops(stepper.step, s), stepper, s


def test_operation_count_is_a_property_of_the_config():
    """The same config counts the same operations whatever the batch values; a richer law counts more; the
    probe leaves the state as it was."""
    a, stepper, s = _probe(["seed=0", "init.state=[-1,1]"])
    b, _, _ = _probe(["seed=5", "init.state=[-2,2]"])
    assert a == b and a > 100
    before = [t.clone() for t in s.y[0]]
    ac.count_ops(stepper.step, s)
    assert all(torch.equal(x, y) for x, y in zip(before, s.y[0]))
    more, _, _ = _probe(["learning=extrapolation"])
    assert more > a


def test_counting_does_not_import_dynamo_and_a_run_draws_nothing_before_its_results():
    """``auto`` decides a cold run in a blink: a dispatch mode imports Dynamo (1.5-2 s) unless told it never runs
    under compilation, and nothing else of an eager run needs it. Nor does the command line import matplotlib
    (about 0.7 s) before a run has its results: figures are drawn after results.json."""
    code = (
        "import sys, drcc_torch, drcc_torch.workflow.cli, hydra_plugins.drcc_torch_launcher.batched_launcher\n"
        "exp = drcc_torch.compose(['logger=none', 'progress=false', 'sim.compile=auto', 'sim.t_final=0.1'])\n"
        "exp.run()\n"
        "print(sorted(m for m in sys.modules if m.startswith('matplotlib'))[:3])\n"
        "print(sorted(m for m in sys.modules if m.startswith('torch._dynamo'))[:3])\n"
    )
    env = {**os.environ, "TORCHINDUCTOR_CACHE_DIR": str(Path(tempfile.mkdtemp()))}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().splitlines()[-2:] == ["[]", "[]"], out.stdout


def _package_name(overrides):
    return _package(overrides).name


def _package(overrides):
    exp = build_experiment(make_cfg(["logger=none", "ablation.frozen=false", *overrides]))
    return segment_package(exp.field, exp.start_state(), exp.integrator, exp.settings)


def test_the_package_name_follows_the_thread_count():
    """Inductor writes a kernel's loops for the thread count it builds at (a 2-thread package's kernels split them
    with OpenMP): a process at another count gets a package of its own, not one that runs at the builder's."""
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        one, again = _package_name(["batch.size=2"]), _package_name(["batch.size=2"])
        torch.set_num_threads(2)
        two = _package_name(["batch.size=2"])
    finally:
        torch.set_num_threads(before)
    assert one == again and one != two


def test_a_large_batch_is_built_with_its_reused_intermediates_in_memory():
    """From N·B = LARGE numbers per state component on, a package realizes every reused intermediate of more than
    4 operations (measured faster at B = 1024 and 16384, twice as slow at B = 1); below, inductor's own settings."""
    below, at = (
        _package([f"batch.size={b}"]) for b in (LARGE // 3 - 1, -(-LARGE // 3))
    )  # the paper's 3 followers
    assert below.configs == INDUCTOR_CONFIGS and "realize_opcount_threshold" not in below.configs
    assert at.configs == {**INDUCTOR_CONFIGS, "realize_opcount_threshold": 4, **inlining_configs()}


@pytest.mark.skipif(
    platform.machine() != "x86_64" or not sys.platform.startswith("linux"),
    reason="g++ on x86-64 Linux",
)
def test_a_large_package_raises_gxx_inlining_limit_only_for_gxx(monkeypatch):
    """A large batch's package passes g++ ``--param=inline-unit-growth`` (its fused kernel then inlines
    inductor's vector helpers) through ``cpp.march`` beside inductor's own ``native``; not for another compiler,
    nor where the user chose a ``-march`` (``TORCHINDUCTOR_CPP_MARCH``), and never below LARGE."""
    monkeypatch.delenv("TORCHINDUCTOR_CPP_MARCH", raising=False)
    for cxx in (None, "g++", "/usr/bin/x86_64-linux-gnu-g++-12", "gcc"):
        if cxx is None:
            monkeypatch.delenv("CXX", raising=False)
        else:
            monkeypatch.setenv("CXX", cxx)
        assert inlining_configs() == {
            "cpp.march": f"native --param=inline-unit-growth={INLINE_UNIT_GROWTH}"
        }
        assert inductor_configs(LARGE)["cpp.march"] == inlining_configs()["cpp.march"]
        assert "cpp.march" not in inductor_configs(
            LARGE - 1
        ) and "cpp.march" not in inductor_configs(1)
    for cxx in ("clang++", "/opt/bin/clang++-17", "icpx"):
        monkeypatch.setenv("CXX", cxx)
        assert inlining_configs() == {} and "cpp.march" not in inductor_configs(LARGE)
    monkeypatch.delenv("CXX")
    monkeypatch.setenv("TORCHINDUCTOR_CPP_MARCH", "haswell")
    assert "cpp.march" not in inductor_configs(LARGE)


def test_a_batch_too_small_for_one_simd_vector_is_built_without_vectors():
    """Below N·B = SCALAR numbers per state component, a package is built with ``cpp.simdlen = 1``; from it on
    with inductor's own vectors (the paper's 3 followers: B = 2 gives 6 numbers, B = 3 gives 9)."""
    assert SCALAR == 8
    for b in (1, 2):
        assert _package([f"batch.size={b}"]).configs == {**INDUCTOR_CONFIGS, "cpp.simdlen": 1}
    assert _package(["batch.size=3"]).configs == INDUCTOR_CONFIGS


def test_package_name_ignores_what_does_not_reach_the_graph():
    """Seeds, initial states and weights, the run's length and options enter the chunk as tensors or not at
    all: one package serves them; a constant of the equations, the batch's shape or the critic do not share it."""
    base = _package_name([])
    same = [
        "seed=3",
        "sim.t_final=5",
        "init.state=[-1,1]",
        "progress=true",
        "init.weights=2",
        "logger=tensorboard",
    ]
    assert _package_name(same) == base
    for change in (
        "learning.alpha=2",
        "sim.dt=0.01",
        "batch.size=4",
        "critic=polynomial",
        "system.damping=0.3",
        "sim.dtype=float32",
    ):
        assert _package_name([change]) != base, change


def test_auto_runs_eagerly_where_compiling_does_not_pay_and_says_so(tmp_path, monkeypatch, caplog):
    """A short run from a cold cache picks eager; its stats say so, and the log gives the predictions."""
    monkeypatch.setenv("TORCHINDUCTOR_CACHE_DIR", str(tmp_path))
    exp = build_experiment(make_cfg(["logger=none", "sim.t_final=0.5"]))
    assert exp.settings.compile == "auto"
    with caplog.at_level(logging.INFO, logger="drcc_torch.sim"):
        r = exp.run()
    assert r.stats["compiled"] is False
    assert any("sim.compile=auto: eager" in m and "cold cache" in m for m in caplog.messages)
    eager = build_experiment(
        make_cfg(["logger=none", "sim.t_final=0.5", "sim.compile=false"])
    ).run()
    torch.testing.assert_close(r.params, eager.params, rtol=0, atol=0)
    assert not any(tmp_path.rglob("*.pt2"))  # nothing compiled, nothing written


@pytest.mark.slow  # one compilation, about 35 s
def test_a_compiled_run_leaves_its_package_and_auto_then_compiles(tmp_path, monkeypatch, caplog):
    """``sim.compile=true`` writes its chunk's package under TORCHINDUCTOR_CACHE_DIR; a longer run of the same
    config then finds it, compiles, and gives the eager numbers to 1e-10."""
    monkeypatch.setenv("TORCHINDUCTOR_CACHE_DIR", str(tmp_path))
    common = ["logger=none", "ablation.frozen=false"]
    build_experiment(make_cfg([*common, "sim.t_final=0.1", "sim.compile=true"])).run()
    name = _package_name([])
    assert package_path(name).exists() and package_path(name).is_relative_to(tmp_path)
    long = build_experiment(make_cfg([*common, "sim.t_final=20"]))
    with caplog.at_level(logging.INFO, logger="drcc_torch.sim"):
        r = long.run()
    assert r.stats["compiled"] is True
    assert any("sim.compile=auto: compiled" in m and "warm cache" in m for m in caplog.messages)
    eager = build_experiment(make_cfg([*common, "sim.t_final=20", "sim.compile=false"])).run()
    torch.testing.assert_close(r.params, eager.params, rtol=0, atol=1e-10)
