"""The benchmark's time-to-result section: regenerated alone inside docs/performance.md; the JAX port agrees with
our run where JAX is installed and runs on one core (on every core in a process of its own)."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import threading

import pytest

import drcc_torch
from benchmarks import jax_port
from benchmarks.time_to_result import HEADING, NEXT, relative, replace_section


def test_the_section_is_replaced_in_place_and_appended_where_missing():
    doc = f"# Performance\n\ntable\n\n{HEADING}\n\nold numbers\n\n{NEXT}\n\n- a target\n"
    out = replace_section(doc, [HEADING, "", "new numbers", ""])
    assert out == f"# Performance\n\ntable\n\n{HEADING}\n\nnew numbers\n\n{NEXT}\n\n- a target\n"
    assert (
        replace_section("# Performance\n", [HEADING, "", "n"])
        == f"# Performance\n\n{HEADING}\n\nn\n\n"
    )


@pytest.mark.skipif(not jax_port.available(), reason="JAX is the optional bench extra")
def test_the_jax_port_learns_our_weights():
    exp = drcc_torch.compose(
        [
            "logger=none",
            "ablation.frozen=false",
            "batch.size=3",
            "init.state=[-1,1]",
            "sim.t_final=0.5",
            "sim.compile=false",
        ]
    )
    assert jax_port.weight_gap(exp) < 1e-10


def test_a_target_in_seconds_is_read_against_the_runs_own_reference_loop():
    # 4 s when numpy took 1.33 s is 3.008× numpy; 10.52 s against 3.5 s is 3.006× (met), against 3.4 s 3.094×
    assert relative(10.52, 3.5, 4.0, "numpy").endswith("3.01× (4 s when it took 1.33 s) — **met**.")
    assert "3.01× it" in relative(10.52, 3.5, 4.0, "numpy")
    assert relative(10.52, 3.4, 4.0, "numpy").endswith("**not met**.")
    # 0.05 s when JAX took 0.012 s is 4.17×; 0.379 s against 0.0186 s is 20.38×
    line = relative(0.379, 0.0186, 0.05, "jax")
    assert "20.38× it" in line and "4.17×" in line and line.endswith("**not met**.")


@pytest.mark.skipif(
    not hasattr(os, "sched_setaffinity") or len(os.sched_getaffinity(0)) < 2,
    reason="pinning needs Linux and two CPUs",
)
def test_one_core_pins_the_calling_thread_and_the_threads_it_starts_then_restores_the_caller():
    allowed = os.sched_getaffinity(0)
    seen: list[set[int]] = []
    with jax_port.one_core():
        inside = os.sched_getaffinity(0)
        worker = threading.Thread(target=lambda: seen.append(os.sched_getaffinity(0)))
        worker.start()
        worker.join()
    assert inside == {min(allowed)} and seen == [inside]
    assert os.sched_getaffinity(0) == allowed


_THREADS = """
import os, sys
import numpy as np
from benchmarks import jax_port
jax_port.PINNED = sys.argv[1] == "1"
before = set(os.listdir("/proc/self/task"))
model = jax_port.JaxDRCC(np.array([[0.0, 1.0], [1.0, 0.0]]), np.array([1.0, 0.0]))
model.run(np.full((512, 2, 2), 0.5), np.ones((512, 2, 3)), 3, 0.005)
print(sorted(len(os.sched_getaffinity(int(t))) for t in set(os.listdir("/proc/self/task")) - before))
"""


def _thread_cpus(pinned: bool) -> list[int]:
    """The number of CPUs of each thread that JAX started in a fresh process for a run of its port."""
    out = subprocess.run(
        [sys.executable, "-c", _THREADS, "1" if pinned else "0"],
        capture_output=True,
        text=True,
        check=True,
    )
    return ast.literal_eval(out.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(
    not jax_port.available()
    or not os.path.isdir("/proc/self/task")
    or len(os.sched_getaffinity(0)) < 2,
    reason="JAX, Linux and two CPUs",
)
def test_the_jax_port_runs_on_one_core_and_on_every_core_in_its_own_process():
    pinned, free = _thread_cpus(True), _thread_cpus(False)
    assert pinned and set(pinned) == {1}  # XLA's threads, started inside one_core, keep its CPU
    assert max(free) == len(os.sched_getaffinity(0))  # unpinned, they may run anywhere
    exp = drcc_torch.compose(
        [
            "logger=none",
            "ablation.frozen=false",
            "batch.size=2",
            "sim.t_final=0.05",
            "sim.compile=false",
        ]
    )
    median, first = jax_port.both_cores(exp, 10, 2)
    assert 0 < median < 5 and first >= 0
