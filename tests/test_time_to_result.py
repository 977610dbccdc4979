"""The benchmark's time-to-result section: regenerated alone inside docs/performance.md; the JAX port agrees with
our run where JAX is installed."""

from __future__ import annotations

import pytest

import drcc_torch
from drcc_torch.studies import jax_port
from drcc_torch.studies.time_to_result import HEADING, NEXT, relative, replace_section


def test_the_section_is_replaced_in_place_and_appended_where_missing():
    doc = f"# Performance\n\ntable\n\n{HEADING}\n\nold numbers\n\n{NEXT}\n\n- a target\n"
    out = replace_section(doc, [HEADING, "", "new numbers", ""])
    assert out == f"# Performance\n\ntable\n\n{HEADING}\n\nnew numbers\n\n{NEXT}\n\n- a target\n"
    assert replace_section("# Performance\n", [HEADING, "", "n"]) == f"# Performance\n\n{HEADING}\n\nn\n\n"


@pytest.mark.skipif(not jax_port.available(), reason="JAX is the optional bench extra")
def test_the_jax_port_learns_our_weights():
    exp = drcc_torch.compose(["logger=none", "ablation.frozen=false", "batch.size=3", "init.state=[-1,1]",
                              "sim.t_final=0.5", "sim.compile=false"])
    assert jax_port.weight_gap(exp) < 1e-10


def test_a_target_in_seconds_is_read_against_the_runs_own_reference_loop():
    # 4 s when numpy took 1.33 s is 3.008× numpy; 10.52 s against 3.5 s is 3.006× (met), against 3.4 s 3.094×
    assert relative(10.52, 3.5, 4.0, "numpy").endswith("3.01× (4 s when it took 1.33 s) — **met**.")
    assert "3.01× it" in relative(10.52, 3.5, 4.0, "numpy")
    assert relative(10.52, 3.4, 4.0, "numpy").endswith("**not met**.")
    # 0.05 s when JAX took 0.012 s is 4.17×; 0.379 s against 0.0186 s is 20.38×
    line = relative(0.379, 0.0186, 0.05, "jax")
    assert "20.38× it" in line and "4.17×" in line and line.endswith("**not met**.")
