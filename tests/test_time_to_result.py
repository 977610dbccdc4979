"""The benchmark's time-to-result section: regenerated alone inside docs/performance.md; the JAX port agrees with
our run where JAX is installed."""

from __future__ import annotations

import pytest

import drcc_torch
from drcc_torch.studies import jax_port
from drcc_torch.studies.time_to_result import HEADING, NEXT, replace_section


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
