"""Batch slices of a compiled segment (:mod:`drcc_torch.sim.engine.slices`): how a batch is cut, and that a run in slices
gives the numbers of the run in one piece."""

from __future__ import annotations

import pytest
import torch

import drcc_torch
from drcc_torch.models.learning import NormalizedGradient
from drcc_torch.models.per_element import side_by_side
from drcc_torch.sim.engine import packaged, slices

COMMON = ["logger=none", "ablation.frozen=false", "init.state=[-1,1]"]


def test_the_paper_state_takes_273_bytes_an_element_and_16384_run_as_four_slices():
    """Inside the loop, per element in float64: x and q 2 and 3 components of (N = 3, B) (48 + 72 bytes), θ 3
    components (72), the three running metrics (N, B) (72), ``diverged_at`` (8) and ``active`` (1 byte, bool);
    the closed-form leader's (0, B) and the empty safeguard count take nothing: 273 bytes."""
    exp = drcc_torch.compose([*COMMON, "batch.size=16384"])
    state = exp.start_state().internal()
    assert slices._element_bytes(state, 16384) == 273
    assert slices.bounds(exp.field, state, 16384) == [
        (0, 4096),
        (4096, 8192),
        (8192, 12288),
        (12288, 16384),
    ]
    # ceil(10000 · 273 / limit) = 3 slices, as equal as can be; within the limit, one piece
    fewer = slices.cut(state, 0, 10000, 10000, 16384)  # the first 10000 elements
    assert slices.bounds(exp.field, fewer, 10000, limit=10000 * 273 // 2 - 1) == [
        (0, 3334),
        (3334, 6668),
        (6668, 10000),
    ]
    assert slices.bounds(exp.field, state, 16384, limit=16384 * 273) is None


def test_fields_with_per_element_constants_are_not_sliced():
    """Their constants are baked into a package, which would then differ between slices."""
    exp = drcc_torch.compose([*COMMON, "batch.size=4"])
    state = exp.start_state().internal()
    assert slices.uniform(exp.field) and slices.bounds(exp.field, state, 4, limit=1) == [
        (0, 1),
        (1, 2),
        (2, 3),
        (3, 4),
    ]
    law = side_by_side(
        [NormalizedGradient(alpha=a) for a in (1.0, 2.0)], [2, 2], torch.float64, "cpu"
    )
    for field in (exp.field.replace(learning=law), exp.field.replace(learn_mask=torch.ones(4))):
        assert not slices.uniform(field) and slices.bounds(field, state, 4, limit=1) is None


def test_cut_pads_with_the_last_element_and_join_and_paste_undo_it():
    B = 5
    tree = {
        "a": torch.arange(2 * 3 * B, dtype=torch.float64).view(2, 3, B),
        "b": (torch.zeros(0, B), torch.tensor(7)),
    }
    part = slices.cut(tree, 3, 5, 3, B)
    assert part["a"].tolist() == [
        [[r * B + 3, r * B + 4, r * B + 4] for r in range(3 * k, 3 * k + 3)] for k in range(2)
    ]
    assert part["b"][0].shape == (0, 3) and part["b"][0].stride() == (
        3,
        1,
    )  # canonical strides: the package's inputs
    assert part["b"][1] is tree["b"][1] and part["a"].is_contiguous()
    assert slices.cut(tree, 0, 3, 3, B, blank=True)["a"].shape == (2, 3, 3)

    spans = [(0, 3), (3, 5)]
    parts = [slices.cut(tuple(tree.values()), a, b, 3, B) for a, b in spans]
    joined = slices.join(parts, spans, tuple(tree.values()), B)
    assert (
        torch.equal(joined[0], tree["a"])
        and joined[1][0].shape == (0, B)
        and joined[1][1] is tree["b"][1]
    )

    into = {
        "a": torch.zeros(2, 3, B, dtype=torch.float64),
        "b": (torch.zeros(0, B), torch.tensor(0)),
    }
    slices.paste(into, part, 3, 5, B)
    assert torch.equal(into["a"][..., 3:], tree["a"][..., 3:]) and not into["a"][..., :3].any()


@pytest.fixture
def tiny_slices(monkeypatch):
    """Every compiled call run by the segment's eager reference, which writes the rows and sums in place as the
    package does: records the calls' batch sizes."""
    sizes = []

    def run(self, *args):
        sizes.append(int(args[0].active.shape[-1]))
        return self.reference(*args)

    monkeypatch.setattr(packaged.Packaged, "__call__", run)
    return sizes


def test_a_run_in_slices_gives_the_numbers_of_the_eager_run(tiny_slices):
    """B = 7 in slices of 3, 3 and 1 (padded to 3: ``sim.slice_bytes`` 819 = 3 · 273, the paper state's bytes an
    element), over segments of several recorded points: the trajectory, the final state, the metrics (the
    diagnostics' sums included) equal to the eager run's, bit for bit. ``null``: the whole batch in each call."""
    overrides = [*COMMON, "batch.size=7", "sim.t_final=0.6"]
    eager = drcc_torch.compose([*overrides, "sim.compile=false"]).run()
    drcc_torch.compose([*overrides, "sim.compile=true", "sim.slice_bytes=null"]).run()
    assert tiny_slices and set(tiny_slices) == {7}
    tiny_slices.clear()
    sliced = drcc_torch.compose([*overrides, "sim.compile=true", "sim.slice_bytes=819"]).run()
    assert tiny_slices and set(tiny_slices) == {3} and len(tiny_slices) % 3 == 0
    assert (eager.params[-1] - eager.params[0]).abs().max() > 1e-3  # the critics learned
    for name, value in eager.trajectory().items():
        assert torch.equal(sliced.trajectory()[name], value), name
    for name, value in eager.metrics.items():
        assert torch.equal(sliced.metrics[name].nan_to_num(), value.nan_to_num()), name
    assert torch.equal(sliced.final.y[1], eager.final.y[1]) and torch.equal(
        sliced.final.active, eager.final.active
    )


@pytest.mark.slow  # one package build for a slice's shapes, about 60 s
def test_a_compiled_run_in_slices_agrees_with_the_eager_run(tmp_path, monkeypatch):
    monkeypatch.setenv("TORCHINDUCTOR_CACHE_DIR", str(tmp_path))
    packaged.forget()
    overrides = [*COMMON, "batch.size=7", "sim.t_final=0.6", "sim.slice_bytes=819"]
    eager = drcc_torch.compose([*overrides, "sim.compile=false"]).run()
    sliced = drcc_torch.compose([*overrides, "sim.compile=true"]).run()
    assert (
        sliced.stats["compiled"] and len(list(tmp_path.rglob("*.pt2"))) == 1
    )  # one package for every slice
    for name in ("x", "params", "u", "residual"):
        torch.testing.assert_close(
            sliced.trajectory()[name], eager.trajectory()[name], rtol=1e-9, atol=1e-10
        )
    for name, value in eager.metrics.items():
        torch.testing.assert_close(
            sliced.metrics[name], value, rtol=1e-9, atol=1e-10, equal_nan=True
        )
    packaged.forget()
