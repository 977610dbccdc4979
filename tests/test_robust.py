"""The robust-adaptive modifications of the continuous laws (drcc_torch.models.learning.LearningLaw.robust):
σ-modification, e-modification and the dead zone, against their formulas, and in a run."""

from __future__ import annotations

import pytest
import torch

import drcc_torch
from drcc_torch.errors import ConfigError
from drcc_torch.models.learning import Extrapolation, LeastSquares, NormalizedGradient, Points

N, B, P = 3, 2, 4
GEN = torch.Generator().manual_seed(0)


def _rand(*shape):
    return torch.randn(*shape, generator=GEN, dtype=torch.float64)


def _vec(p=P):
    return tuple(_rand(N, B) for _ in range(p))


def test_sigma_and_e_modification_pull_the_weights_towards_zero():
    rate, theta, e = _vec(), _vec(), _rand(N, B)
    gain = (_rand(P, P, N, B),)
    out, g = NormalizedGradient(sigma=0.3, e_sigma=2.0).robust(rate, gain, theta, e, None)
    for o, r, th in zip(out, rate, theta):
        torch.testing.assert_close(o, r - (0.3 + 2.0 * e.abs()) * th, rtol=0, atol=1e-15)
    assert g[0] is gain[0]  # the gain's rate is left alone
    out, _ = NormalizedGradient(sigma=0.3).robust(rate, gain, theta, e, None)
    torch.testing.assert_close(torch.stack(out), torch.stack(rate) - 0.3 * torch.stack(theta))
    stacked, _ = NormalizedGradient(e_sigma=2.0).robust(
        torch.stack(rate), gain, torch.stack(theta), e, None
    )  # a network's stacked (p, N, B) form
    torch.testing.assert_close(stacked, torch.stack(rate) - 2.0 * e.abs() * torch.stack(theta))


def test_off_by_default_and_the_rates_pass_untouched():
    law = LeastSquares()
    rate, gain = _vec(), (_rand(P, P, N, B),)
    assert not law.modified
    out, g = law.robust(rate, gain, _vec(), _rand(N, B), None)
    assert out is rate and g is gain


def test_the_dead_zone_stops_adaptation_where_every_residual_is_small():
    e = torch.tensor([[0.05, 0.5], [0.2, 0.01], [0.0, 1.0]], dtype=torch.float64)
    rate, gain = _vec(), (_rand(P, P, N, B),)
    out, g = LeastSquares(dead_zone=0.1).robust(rate, gain, _vec(), e, None)
    on = (e.abs() > 0.1).double()
    assert on.sum() == 3
    for o, r in zip(out, rate):
        torch.testing.assert_close(o, on * r, rtol=0, atol=0)
    torch.testing.assert_close(
        g[0], on * gain[0], rtol=0, atol=0
    )  # the gain frozen too (no windup)
    # extrapolation: the trajectory's residual and every point's count; one large point keeps it learning
    M = 2
    at_points = torch.zeros(N, M + 1, B, dtype=torch.float64)
    at_points[:, 0] = e
    at_points[0, 2, 0] = 3.0  # follower 1, element 0: the state's |e| = 0.05, a point's 3
    points = Points(at_points.view(N, (M + 1) * B), _vec(), M)
    out, _ = Extrapolation(points=M, dead_zone=0.1).robust(rate, gain, _vec(), e, points)
    on[0, 0] = 1.0
    for o, r in zip(out, rate):
        torch.testing.assert_close(o, on * r, rtol=0, atol=0)


@pytest.mark.parametrize("key", ["sigma", "e_sigma", "dead_zone"])
def test_a_bad_value_is_refused_naming_the_key(key):
    with pytest.raises(ConfigError, match=rf"learning.{key}"):
        drcc_torch.compose(["experiment=vl2010", f"learning.{key}=-1"])


def test_in_a_run_a_wide_dead_zone_holds_the_weights_and_sigma_changes_them():
    common = ["experiment=vl2010", "logger=none", "ablation.frozen=false", "sim.t_final=2"]
    start = drcc_torch.compose(common).params_init
    held = drcc_torch.compose([*common, "learning.dead_zone=1e9"]).run()
    torch.testing.assert_close(held.final_params, start, rtol=0, atol=0)
    plain = drcc_torch.compose(common).run().final_params
    leaky = drcc_torch.compose([*common, "learning.sigma=0.5"]).run().final_params
    assert float((leaky - plain).abs().max()) > 1e-3
    assert float(leaky.abs().sum()) < float(plain.abs().sum())  # pulled towards zero
