"""The hot path's variants give the same numbers: compiled vs eager, sparse vs dense, float32 vs float64."""

from __future__ import annotations

import logging

import pytest
import torch

from conftest import make_cfg
from drcc_torch.workflow.config import build_experiment
from drcc_torch.sim.field import auto_sparse
from drcc_torch.models.topology import Topology


def _run(overrides):
    return build_experiment(
        make_cfg(["sim.t_final=0.5", "batch.size=3", "init.state=[-1,1]", *overrides])
    ).run()


def test_compiled_equals_eager(caplog):
    """Over segments whose counts all differ (points, steps per point, the last chunk's, a chunk split at
    metrics.settle_time's step 46 and an unrecorded one after it: 100 steps recorded every 7); the segment
    packaged as it should be (no fallback: an aliased constant, for one, would send it to torch.compile)."""
    common = ["sim.log_every=7", "metrics.settle_time=0.23"]
    eager = _run([*common, "sim.compile=false"])
    with caplog.at_level(logging.WARNING, logger="drcc_torch.sim"):
        compiled = _run([*common, "sim.compile=true"])
    assert not [m for m in caplog.messages if "could not be packaged" in m], caplog.messages
    assert compiled.stats["compiled"] and compiled.t.numel() == 16
    for name in ("x", "params", "u", "residual"):
        torch.testing.assert_close(
            compiled.trajectory()[name], eager.trajectory()[name], rtol=0, atol=1e-10
        )
    for key, value in eager.metrics.items():
        torch.testing.assert_close(
            compiled.metrics[key], value, rtol=0, atol=1e-10, equal_nan=True, msg=key
        )


@pytest.mark.slow  # 40 s of compilation; the default suite keeps test_compiled_equals_eager
def test_compiled_equals_eager_for_an_mlp_critic():
    """The autograd regressor inside the compiled loop (torch.func.vjp) against the eager one (autograd.grad)."""
    common = [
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
    eager = build_experiment(make_cfg(common)).run()
    compiled = build_experiment(make_cfg([*common, "sim.compile=true"])).run()
    assert compiled.stats[
        "compiled"
    ]  # the torch.compile'd chunk passed its check against the eager steps
    assert (eager.params[-1] - eager.params[0]).abs().max() > 1e-4  # the critic learned something
    for name in ("x", "params", "u", "residual"):
        torch.testing.assert_close(
            compiled.trajectory()[name], eager.trajectory()[name], rtol=0, atol=1e-10
        )


def test_sparse_equals_dense_on_a_random_graph():
    topo = Topology.random_bounded(40, 3, seed=2)
    assert topo.num_edges < 40 * 4
    exp = build_experiment(make_cfg(["sim.t_final=0.5", "batch.size=2"] + ["init.state=[-1,1]"]))
    results = []
    for sparse in (False, True):
        gen = torch.Generator().manual_seed(0)
        variant = exp.replace(
            topology=topo,
            sparse=sparse,
            x_init=torch.rand(2, 40, 2, generator=gen, dtype=torch.float64) * 2 - 1,
            params_init=torch.full((2, 40, 3), 100.0, dtype=torch.float64),
        )
        assert variant.field.sparse is sparse
        results.append(variant.run())
    dense, sparse = results
    for name in ("x", "params", "error", "residual"):
        torch.testing.assert_close(
            sparse.trajectory()[name], dense.trajectory()[name], rtol=1e-9, atol=1e-9
        )


def test_auto_sparsity_choice():
    assert build_experiment(make_cfg([])).field.sparse is False  # 3 followers: dense
    # dense below 400 followers, where its matrix product is faster than edge lists
    assert auto_sparse(Topology.ring(200)) is False and auto_sparse(Topology.ring(400)) is True
    assert auto_sparse(Topology.random_bounded(1000, 3, seed=1)) is True
    assert build_experiment(make_cfg(["sim.t_final=0.1", "sim.sparse=true"])).field.sparse is True


def test_float32_tracks_float64():
    a = _run(["sim.dtype=float64"])
    b = _run(["sim.dtype=float32"])
    assert b.params.dtype == torch.float32
    torch.testing.assert_close(b.params.double(), a.params, rtol=0, atol=5e-3)


@pytest.mark.slow
def test_compiled_equals_eager_on_vl2010_with_probing():
    """The component layout inside the compiled loop with another system, a probe and no uncertainty."""
    common = [
        "experiment=vl2010",
        "sim.t_final=0.5",
        "batch.size=2",
        "init.state=[-1,1]",
        "sim.log_every=7",
    ]
    eager = build_experiment(make_cfg(common)).run()
    compiled = build_experiment(make_cfg([*common, "sim.compile=true"])).run()
    for name in ("x", "params", "u", "residual"):
        torch.testing.assert_close(
            compiled.trajectory()[name], eager.trajectory()[name], rtol=0, atol=1e-10
        )


_CACHED_RUN = """
import json, sys
import torch
import drcc_torch
from drcc_torch.sim.engine.packaged import package_dir
r = drcc_torch.compose(["sim.t_final=0.2", "sim.compile=true", "learning.alpha=" + sys.argv[1]]).run()
print(json.dumps({"compiler": "torch._inductor" in sys.modules, "packages": len(list(package_dir().glob("*.pt2"))),
                  "params": r.params[-1].tolist()}))
"""


@pytest.mark.slow  # two cold compilations in fresh processes, about 70 s
def test_a_second_process_loads_the_compiled_chunk_and_a_changed_constant_misses(tmp_path):
    """The compiled chunk is kept as a package (sim/engine/packaged.py): the same run in a new process loads it
    without importing the compiler, with the same numbers; a learning rate changed inside the loop's body
    builds a second package and gives the eager run's numbers, not the first package's."""
    import json
    import os
    import subprocess
    import sys

    env = {**os.environ, "TORCHINDUCTOR_CACHE_DIR": str(tmp_path / "cache")}

    def run(alpha: str) -> dict:
        out = subprocess.run(
            [sys.executable, "-c", _CACHED_RUN, alpha],
            env=env,
            capture_output=True,
            text=True,
            check=True,
        )
        return json.loads(out.stdout.strip().splitlines()[-1])

    first, again, other = run("1.0"), run("1.0"), run("2.0")
    assert first["compiler"] and first["packages"] == 1
    assert not again["compiler"] and again["packages"] == 1
    assert again["params"] == first["params"]
    assert other["compiler"] and other["packages"] == 2
    import drcc_torch

    eager = drcc_torch.compose(["sim.t_final=0.2", "learning.alpha=2.0"]).run()
    torch.testing.assert_close(
        torch.tensor(other["params"], dtype=torch.float64), eager.params[-1], rtol=0, atol=1e-10
    )
    assert not torch.allclose(
        torch.tensor(first["params"], dtype=torch.float64), eager.params[-1], atol=1e-6
    )
