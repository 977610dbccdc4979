"""Long-horizon regressions (slow): every shipped experiment with each law the docs recommend for it learns,
and what it learned lasts for many times the time it took (docs/learning.md, "How long a result lasts").

A claim of convergence here is a claim over the whole horizon: within the tolerance from a time on, at
every recorded point up to the end, not only at the end. The formulations on the paper's arms have no
constant optimum (the error dynamics follow the leader's phase), so for them "lasts" means bounded, with
each weight's mean over a leader period settled and the tracking no worse at the end than before."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drcc_torch.workflow.config import build_experiment
from tests.conftest import make_cfg
from tests.test_laws import LINEAR, _riccati_weights, linear_chain

pytestmark = pytest.mark.slow

QUIET = ["ablation.frozen=false", "logger=none"]
VL = ["experiment=vl2010", *QUIET]
VL_OPT = np.array([0.5, 1.0, 0.0])
#: the paper leader (31)'s period: its two harmonics, 2 and 0.5 rad/s
PERIOD = 4 * math.pi


def _run(overrides):
    return build_experiment(make_cfg(overrides)).run()


def _error(rollout, optimum):
    """``max_k |W_k − W*_k|`` at every recorded point (follower 1, element 0)."""
    return np.abs(rollout.params[:, 0, 0].numpy() - optimum).max(-1)


def _holds_from(rollout, error, tol):
    """The first recorded time from which ``error < tol`` at every later recorded point (``inf``: never)."""
    t = rollout.t.numpy()
    bad = np.flatnonzero(error >= tol)
    if not len(bad):
        return float(t[0])
    return math.inf if bad[-1] + 1 >= len(t) else float(t[bad[-1] + 1])


def _gain_healthy(rollout):
    assert float(rollout.metrics["gain_asymmetry"].max()) < 1e-14
    assert float(rollout.metrics["gain_min_eig"].min()) > 0.0


def test_vl2010_extrapolation_without_a_probe_lasts_600_s():
    rollout = _run(VL + ["excitation=none", "learning=extrapolation", "sim.t_final=600"])
    error = _error(rollout, VL_OPT)
    assert _holds_from(rollout, error, 0.01) <= 5.0  # measured: 3.8 s
    assert error[-1] < 1e-9  # 5e-15 measured; integrating Γ itself diverged at 37-39 s
    _gain_healthy(rollout)


def test_vl2010_polynomial_critic_by_extrapolation_lasts_300_s():
    """A degree-4 polynomial critic (14 weights): V*'s quadratic block [0.5, 1, 0], every other weight 0."""
    overrides = [
        "excitation=none",
        "learning=extrapolation",
        "critic=polynomial",
        "critic.degree=4",
    ]
    rollout = _run(VL + overrides + ["sim.compile=false", "sim.t_final=300"])
    optimum = np.zeros(rollout.params.shape[-1])
    optimum[:3] = VL_OPT
    error = _error(rollout, optimum)
    assert _holds_from(rollout, error, 0.005) <= 12.0  # measured: 9.9 s
    assert error[-1] < 1e-9  # 1e-15 measured at 300 and 600 s
    _gain_healthy(rollout)


@pytest.mark.parametrize("name", sorted(LINEAR))
def test_linear_chains_stay_at_the_riccati_solution_600_s(name):
    A, B = LINEAR[name]
    W = _riccati_weights(A, B)
    rollout = _run(VL + ["excitation=none", *linear_chain(name, 600)])
    relative = _error(rollout, W) / np.abs(W).max()
    assert _holds_from(rollout, relative, 0.01) <= 10.0  # measured: 8.0 s (n = 3), 6.8 s (n = 4)
    assert relative[-1] < 1e-9  # integrating Γ itself diverged at 56-59 s (n = 3)
    _gain_healthy(rollout)


def test_vl2010_presets_with_the_probe_last_600_s():
    """(23) with α = 10 (the preset) and least squares, the probe on until 80 s: both reach W* and stay."""
    gradient = _run(VL + ["sim.t_final=600"])
    error = _error(gradient, VL_OPT)
    assert _holds_from(gradient, error, 0.01) <= 50.0  # measured: 40 s
    assert error[-1] < 2e-3  # (23) stops where the probe ends (t = 80 s): 6.6e-4 measured
    squares = _run(VL + ["learning=least_squares", "sim.t_final=600"])
    error = _error(squares, VL_OPT)
    assert _holds_from(squares, error, 0.01) <= 20.0  # measured: 15.3 s
    assert error[-1] < 1e-6
    _gain_healthy(squares)


def _periods(rollout, count):
    """Each weight's mean over each of the run's first ``count`` leader periods, ``(count, N, p)``, and the max
    tracking error ``‖x_i − x0‖`` over each, ``(count, N)`` (element 0)."""
    t = rollout.t.numpy()
    params = rollout.params[:, 0].numpy()
    track = np.linalg.norm(rollout.x[:, 0].numpy() - rollout.x0[:, 0, None].numpy(), axis=-1)
    spans = [(t >= k * PERIOD) & (t < (k + 1) * PERIOD) for k in range(count)]
    return np.stack([params[s].mean(0) for s in spans]), np.stack([track[s].max(0) for s in spans])


@pytest.mark.parametrize(
    "experiment, law_state",
    [
        ("paper_cooperative", True),  # extrapolation, no safeguard
        ("paper_feedforward", True),  # extrapolation, projection and weight bound
        ("paper", False),  # (23), the paper's own
    ],
)
def test_paper_arms_stay_bounded_for_20_leader_periods(experiment, law_state):
    periods = 20
    rollout = _run(
        [
            f"experiment={experiment}",
            *QUIET,
            f"sim.t_final={math.ceil(periods * PERIOD * 10 + 5) / 10:.1f}",
        ]
    )
    assert not bool(rollout.diverged.any())
    means, track = _periods(rollout, periods)
    # the tracking over the last 5 periods no worse than over the 5 before them
    assert (track[-5:].max(0) <= 1.02 * track[-10:-5].max(0)).all(), track
    if (
        law_state
    ):  # the learned critics have settled: every weight's period mean moves < 1 % over the last 5
        last = means[-5:]
        moved = (last.max(0) - last.min(0)) / np.abs(last).max(0)
        assert moved.max() < 0.01, (
            moved
        )  # measured: 0.2 % (paper_cooperative), 0.3 % (paper_feedforward)
        _gain_healthy(rollout)
    else:  # (23) on the paper's cost, which has no finite value for a moving leader: the weights drift, slowly
        first = rollout.params[0, 0].numpy()
        assert np.abs(rollout.final_params[0].numpy() - first).max() < 0.5 * np.abs(first).max()


def test_paper_cooperative_stays_bounded_with_5x_the_uncertainty_and_no_safeguard():
    """docs/learning.md, "Robust to disturbances": 20 leader periods at 5x the paper's uncertainty, no projection,
    no weight bound, no modification: bounded, every weight's period mean settled."""
    periods = 20
    t_final = math.ceil(periods * PERIOD * 10 + 5) / 10
    rollout = _run(
        [
            "experiment=paper_cooperative",
            "uncertainty.scale=5",
            *QUIET,
            f"sim.t_final={t_final:.1f}",
        ]
    )
    assert not bool(rollout.diverged.any())
    means, track = _periods(rollout, periods)
    assert float(rollout.params.abs().max()) < 20.0  # measured: 15.2
    last = means[-5:]
    assert ((last.max(0) - last.min(0)) / np.abs(last).max(0)).max() < 0.01  # measured: 0.2 %
    assert (track[-5:].max(0) <= 1.02 * track[-10:-5].max(0)).all(), track
