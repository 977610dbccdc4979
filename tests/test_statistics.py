"""The statistics study (drcc_torch/studies/statistics.py): its confidence intervals, convergence shares and
failure points on known data, and a quick run of the section."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import scipy.stats
import torch

from drcc_torch.studies import statistics as st


def test_mean_ci_is_students_t_interval():
    rng = np.random.default_rng(0)
    for n in (2, 5, 30, 256):
        v = rng.normal(3.0, 2.0, n)
        mean, half = st.mean_ci(v)
        lo, hi = scipy.stats.t.interval(0.95, n - 1, loc=v.mean(), scale=scipy.stats.sem(v))
        assert mean == pytest.approx(v.mean(), rel=1e-14)
        assert (mean - half, mean + half) == pytest.approx((lo, hi), rel=1e-12)
    assert st.mean_ci([1.5])[0] == 1.5 and math.isnan(st.mean_ci([1.5])[1])
    assert all(math.isnan(v) for v in st.mean_ci([]))


def test_mean_ci_covers_the_mean_at_its_level():
    """Over 4000 samples of 10 normal values the 95 % interval holds the true mean 95 % of the time (the binomial
    standard error of the rate is 0.0034)."""
    rng = np.random.default_rng(1)
    hits = 0
    for _ in range(4000):
        mean, half = st.mean_ci(rng.normal(-1.0, 0.5, 10))
        hits += abs(mean + 1.0) <= half
    assert hits / 4000 == pytest.approx(0.95, abs=0.012)


def test_paired_ci_uses_the_kept_pairs_only():
    a, b = np.array([1.0, 2.0, 3.0, 100.0]), np.array([0.5, 1.0, 2.0, 0.0])
    keep = np.array([True, True, True, False])
    assert st.paired_ci(a, b, keep) == pytest.approx(st.mean_ci([0.5, 1.0, 1.0]))


def test_share_converged_by_hand():
    tracking = np.array([0.1, 0.2, 0.5, 0.05, np.nan, 0.29, 0.31, 0.0])
    diverged = np.array([False, False, False, True, False, False, False, False])
    radius = np.array([1.0, 1.0, 1.0, 1.0, 2.0, 2.0, 2.0, 2.0])
    # r = 1: 0.1 and 0.2 converge, 0.5 is too far, the 0.05 one diverged; r = 2: nan, 0.31 do not
    assert st.share_converged(tracking, diverged, radius, threshold=0.3) == {1.0: 0.5, 2.0: 0.5}
    assert st.share_converged(tracking, diverged, radius, threshold=0.4) == {1.0: 0.5, 2.0: 0.75}


def test_failure_point_is_the_first_level_past_half():
    assert st.failure_point([0, 1, 2, 4], [0.0, 0.5, 0.75, 1.0]) == 2
    assert st.failure_point([0, 1], [0.0, 0.1]) == math.inf


def test_initial_weights_are_positive_definite():
    w = st.initial_weights(500, 3, 0.5, 2.0, torch.Generator().manual_seed(0))
    P = torch.stack(
        (torch.stack((w[..., 0], w[..., 2] / 2), -1), torch.stack((w[..., 2] / 2, w[..., 1]), -1)),
        -2,
    )
    assert bool((torch.linalg.eigvalsh(P)[..., 0] > 0).all())
    assert float(w[..., :2].min()) >= 0.5 and float(w[..., :2].max()) <= 2.0


class _Figures:
    def __init__(self) -> None:
        self.names: list[str] = []

    def save(self, fig, name: str) -> None:
        self.names.append(name)


def test_quick_section_has_a_row_per_controller_with_finite_numbers():
    """The reproduction's quick plan (``--quick``): the Monte Carlo table has a row per controller with a mean
    and an interval for each metric; every study's table is there, and the figures."""
    figures = _Figures()
    md = "\n".join(st.statistics_section(type("Plan", (), {"quick": True})(), figures))
    mc = md.split("### Monte Carlo")[1].split("Paired differences")[0]
    for name in st.CONTROLLERS:
        (row,) = [r for r in mc.splitlines() if r.startswith(f"| {name} |")]
        pairs = re.findall(r"(-?\d+(?:\.\d+)?(?:e[-+]\d+)?) ± (-?\d+(?:\.\d+)?(?:e[-+]\d+)?)", row)
        assert len(pairs) == len(st.METRICS), row
        assert all(np.isfinite(float(a)) and float(b) >= 0 for a, b in pairs)
    paired = md.split("Paired differences")[1].split("###")[0]
    # the header, then a row per controller other than the learned one
    assert sum(r.startswith("| ") for r in paired.splitlines()) == 1 + len(st.CONTROLLERS) - 1
    graphs = md.split("### Monte Carlo with random graph weights")[1].split("###")[0]
    for name in st.CONTROLLERS:  # pooled over the graphs drawn
        assert any(r.startswith(f"| {name} |") and " ± " in r for r in graphs.splitlines())
    for title in (
        "Region of attraction",
        "Sensitivity to the uncertainty",
        "Model error in F and G",
    ):
        assert f"### {title}" in md
    dt = md.split("### Time-step convergence")[1]
    assert len([r for r in dt.splitlines() if re.match(r"\| 0\.\d+[ |]", r)]) == len(st.QUICK.dts)
    assert figures.names == ["statistics_monte_carlo", "statistics_roa", "statistics_uncertainty"]


def test_graph_draw_keeps_the_edges_and_scales_the_weights():
    from drcc_torch.models.topology import Topology

    paper = Topology([[0.0, 0.1, 0.1], [0.5, 0.0, 0.5], [0.4, 0.4, 0.0]], [1.0, 0.0, 0.0])
    g = st.graph_draw(paper, 0.5, 2.0, torch.Generator().manual_seed(0))
    a, c = paper.adjacency_np, paper.pinning_np
    assert np.array_equal(g.adjacency_np > 0, a > 0) and np.array_equal(g.pinning_np > 0, c > 0)
    ratio = g.adjacency_np[a > 0] / a[a > 0]
    assert ratio.min() >= 0.5 and ratio.max() <= 2.0 and np.ptp(ratio) > 0


def test_settle_is_the_time_the_worst_follower_stays_within_for_good():
    """``settle``: after the last recorded point at or above the threshold; ``inf`` where the last one is above,
    and where the error is not finite."""
    from types import SimpleNamespace

    t = torch.arange(6, dtype=torch.float64)
    err = torch.tensor(  # (T, B = 3, N = 2): the first component of x − x0
        [
            [[1.0, 0.1], [0.1, 0.1], [1.0, 1.0]],
            [[0.5, 0.1], [0.1, 0.1], [1.0, 1.0]],
            [[0.1, 0.4], [0.1, 0.1], [0.1, 0.1]],
            [[0.1, 0.1], [0.1, 0.1], [0.1, float("nan")]],
            [[0.1, 0.1], [0.1, 0.1], [0.1, 0.1]],
            [[0.1, 0.1], [0.1, 0.1], [0.1, 0.5]],
        ],
        dtype=torch.float64,
    )
    x0 = torch.zeros(6, 3, 2, dtype=torch.float64)
    x = torch.stack((err, torch.zeros_like(err)), -1)
    zero = torch.zeros(3, 2, dtype=torch.float64)
    metrics = {metric: zero for _, _, metric, _ in st.METRICS}
    rollout = SimpleNamespace(t=t, x=x, x0=x0, metrics=metrics, diverged=torch.zeros(3, dtype=bool))
    settle = st.scenario_metrics(rollout)["settle"]
    assert settle.tolist() == [3.0, 0.0, math.inf]
