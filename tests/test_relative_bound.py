"""``uncertainty.bound=relative``: a Lipschitz bound of ``d(x_i) − d(x0)`` in ``δ_i = x_i − x0`` (Assumption 1
about the leader's path), with which ``Γ_i`` of (22) (DESIGN §7.5) vanishes at consensus and the feedforward
formulation's value has a finite integrand."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

import drcc_torch
from drcc_torch.models.layout import dot, full, times
from drcc_torch.models.per_element import NotStackable, side_by_side
from drcc_torch.models.uncertainty import PaperUncertainty, RandomSinusoidalUncertainty
from drcc_torch.sim.state import joint_internal
from tests.conftest import make_cfg
from drcc_torch.workflow.config import build_experiment

FF = ["experiment=paper_feedforward", "logger=none", "ablation.frozen=false"]
F64 = torch.float64


def _states(points: list[tuple[float, float]]) -> tuple[torch.Tensor, torch.Tensor]:
    """State-first components ``(N, B) = (len(points), 1)`` of hand-picked states."""
    x = torch.tensor(points, dtype=F64)
    return x[:, 0:1], x[:, 1:2]


def test_relative_bound_is_the_lipschitz_constant_times_the_distance():
    """``Π̄_i = bound_scale · 5|scale| · ‖x_i − x0‖`` at hand-picked states, through the state-first and the
    public call; with one ``scale`` per batch element, each element's own ``|scale|``."""
    points, x0 = [(0.4, -0.7), (1.5, 2.0), (-3.0, 0.25)], (0.1, -0.2)
    unc = PaperUncertainty(scale=-0.6, bound_scale=2.0, bound="relative")
    assert unc.relative
    got = unc.bound_at(_states(points), x0)
    want = [2.0 * 5 * 0.6 * math.hypot(a - x0[0], b - x0[1]) for a, b in points]
    assert got.shape == (3, 1)
    torch.testing.assert_close(got[:, 0], torch.tensor(want, dtype=F64), rtol=1e-15, atol=0)
    delta = torch.tensor([[a - x0[0], b - x0[1]] for a, b in points], dtype=F64)
    torch.testing.assert_close(unc.bound(delta), torch.tensor(want, dtype=F64), rtol=1e-15, atol=0)
    # per batch element: B = 2 columns, scales 2 and −0.5; the leader's state per element (B,)
    per = PaperUncertainty(scale=[2.0, -0.5], bound="relative")
    x = (
        torch.tensor([[0.3, 0.3], [1.0, -1.0]], dtype=F64),
        torch.tensor([[0.0, 0.0], [2.0, 2.0]], dtype=F64),
    )
    x0e = (torch.tensor([0.1, -0.1], dtype=F64), torch.tensor([0.5, 0.5], dtype=F64))
    got = per.bound_at(x, x0e)
    for b, s in enumerate((2.0, 0.5)):
        for i in range(2):
            dist = math.hypot(float(x[0][i, b] - x0e[0][b]), float(x[1][i, b] - x0e[1][b]))
            assert float(got[i, b]) == pytest.approx(5 * s * dist, rel=1e-15)


def test_absolute_bound_is_unchanged():
    """``bound=absolute`` (the default) is the paper's ``Π̄ = bound_scale · ‖x‖``, bit for bit, whatever the
    leader's state, and the monitored quantity is ``‖Π_i(x_i)‖``; so is a run's record."""
    x = _states([(0.4, -0.7), (1.5, 2.0), (-3.0, 0.25)])
    for unc in (
        PaperUncertainty(bound_scale=5.0),
        PaperUncertainty(bound_scale=5.0, bound="absolute"),
    ):
        assert not unc.relative
        got = unc.bound_at(x, (0.9, -1.1))
        assert torch.equal(got, times(5.0, torch.sqrt(dot(x, x))))
        torch.testing.assert_close(got, 5.0 * torch.hypot(*x), rtol=1e-15, atol=0)
        pi = unc.perturbation_sf(x)
        assert torch.equal(unc.bounded_norm(x, (0.9, -1.1), pi), torch.sqrt(dot(pi, pi)))
    run = build_experiment(make_cfg([*FF, "sim.t_final=0.5", "uncertainty.bound_scale=5"])).run()
    norm = torch.linalg.vector_norm(run.x, dim=-1)
    torch.testing.assert_close(run.bound, 5.0 * norm, rtol=1e-15, atol=0)
    d = 5.0 * torch.sin(run.x[..., 0]) * torch.cos(run.x[..., 1])
    torch.testing.assert_close(run.uncertainty, d.abs(), rtol=1e-15, atol=0)


def test_relative_assumption_holds_with_L_and_fails_with_half_of_it():
    """``|d(x) − d(x0)| ≤ 5|scale| ‖x − x0‖`` at random pairs (near the origin, where ``|∇d| → 5|scale|``,
    and far from it); with half that constant the bound fails at some of them."""
    gen = torch.Generator().manual_seed(3)
    near = torch.rand(2, 500, 4, generator=gen, dtype=F64) * 0.6 - 0.3
    far = torch.rand(2, 500, 4, generator=gen, dtype=F64) * 8.0 - 4.0
    for s in (1.0, -2.5):
        for box in (near, far):
            x0 = tuple(box[:, :, 0].unbind(0))  # (N,) per component: one leader state per row
            x = tuple(box[:, :, 1:].unbind(0))  # (N, 3)
            x0 = tuple(c.unsqueeze(-1) for c in x0)
            full_l = PaperUncertainty(scale=s, bound="relative")
            half = PaperUncertainty(scale=s, bound_scale=0.5, bound="relative")
            dev = full_l.bounded_norm(x, x0, full_l.perturbation_sf(x))
            want = torch.abs(
                s * 5 * torch.sin(x[0]) * torch.cos(x[1])
                - s * 5 * torch.sin(x0[0]) * torch.cos(x0[1])
            )
            torch.testing.assert_close(dev, want, rtol=1e-12, atol=1e-15)
            assert bool((dev <= full_l.bound_at(x, x0) * (1 + 1e-12)).all()), (s, "L fails")
            if box is near:
                assert bool((dev > half.bound_at(x, x0)).any()), (s, "L/2 holds everywhere")


def test_gamma_and_the_residual_vanish_at_consensus_with_the_relative_bound():
    """With every follower on the leader (``x_i = x0``, so ``E_i = 0`` and ``μ_i = 0``) the feedforward
    formulation's residual (22) is ``Γ_i``: 0 with the relative bound, ``> 0`` with the absolute one, in
    :meth:`residual` and at the trajectory's evaluation (the state's tile of the extrapolation points)."""
    residuals = {}
    for b in ("absolute", "relative"):
        exp = build_experiment(
            make_cfg([*FF, f"uncertainty.bound={b}", "uncertainty.bound_scale=5"])
        )
        t = torch.tensor(0.0, dtype=F64)
        x0 = exp.field._at(t, joint_internal(exp.initial_state()))[2]  # as the loop has it
        lead = torch.stack([full(c, torch.zeros(1, dtype=F64)) for c in x0], -1)  # (B, n) = (1, n)
        exp = exp.with_initial_states(lead.unsqueeze(1).expand(1, exp.field.num_agents, -1).clone())
        f, y = exp.field, joint_internal(exp.initial_state())
        x, params, x0, x0_rate, _, error, F, G, u_ff, _ = f._at(t, y)
        assert float(torch.stack(error).abs().max()) < 1e-15  # (3) sums the neighbours' differences
        gam = f.gamma(f.uncertainty.bound_at(x, x0))
        terms = f.residual(error, params, F, G, x0_rate, gam, u_ff=u_ff)
        for uk, fk in zip(terms.u, u_ff):  # the control is the feedforward: μ_i = 0
            torch.testing.assert_close(uk, fk, rtol=0, atol=1e-13)
        assert float(terms.cost.abs().max()) < 1e-24
        torch.testing.assert_close(terms.residual, gam, rtol=0, atol=1e-13)
        _, signals = f(t, y)  # learning at the points: the state's tile of at_points
        torch.testing.assert_close(signals.residual, gam, rtol=0, atol=1e-13)
        residuals[b] = (gam, signals)
    gam, signals = residuals["relative"]
    assert float(gam.abs().max()) == 0.0 and float(signals.residual.abs().max()) < 1e-13
    assert float(signals.bound.abs().max()) == 0.0 and float(signals.uncertainty.abs().max()) == 0.0
    gam, signals = residuals["absolute"]
    assert float(gam.min()) > 1e-3 and float(signals.residual.min()) > 1e-3


def test_the_points_and_the_discrete_gradient_use_the_relative_bound():
    """At the points ``x_m`` of :meth:`at_points` the relative field's residual differs from the absolute one's
    by ``Γ(5‖x_m − x0‖) − Γ(‖x_m‖)``, point by point; the discrete laws' gradient ``e_i Φ_i``
    (:meth:`residual_gradient`) by ``(Γ(5‖x_i − x0‖) − Γ(‖x_i‖)) Φ_i``."""
    fields = {}
    for b in ("absolute", "relative"):
        exp = build_experiment(
            make_cfg([*FF, f"uncertainty.bound={b}", "batch.size=2", "init.state=[-1,1]"])
        )
        fields[b] = exp.field
        y = joint_internal(exp.initial_state())
    t = torch.tensor(0.3, dtype=F64)
    got = {}
    for b, f in fields.items():
        x, params, x0, x0_rate, *_ = f._at(t, y)
        got[b] = f.at_points(x, params, x0, x0_rate)[1].residual
    f = fields["relative"]
    N, B, M = f.num_agents, 2, f.learning.points
    xs = tuple(
        torch.cat((xk, (full(c, x[0]).unsqueeze(1) + o.unsqueeze(-1)).reshape(N, M * B)), -1)
        for xk, c, o in zip(x, x0, f._offsets)
    )
    x0s = tuple(full(c, x[0]).repeat(1, M + 1) for c in x0)
    dist = torch.sqrt(sum((a - b) ** 2 for a, b in zip(xs, x0s)))
    want = f.gamma(5.0 * dist) - f.gamma(torch.sqrt(sum(a**2 for a in xs)))
    torch.testing.assert_close(got["relative"] - got["absolute"], want, rtol=1e-9, atol=1e-12)
    assert float(want.abs().max()) > 1e-3
    grad = {b: torch.stack(list(g.residual_gradient(t, y))) for b, g in fields.items()}
    phi = torch.stack(list(f.regressor_at(t, y, "analytic")))
    gap = want[:, :B]  # the state's own tile
    torch.testing.assert_close(
        grad["relative"] - grad["absolute"], gap * phi, rtol=1e-9, atol=1e-12
    )
    assert float((gap * phi).abs().max()) > 1e-4


def test_a_run_monitors_the_deviation_from_the_leaders_uncertainty():
    """With the relative bound a run records ``|d(x_i) − d(x0)|`` and ``5‖x_i − x0‖`` (Assumption 1's monitoring
    compares them): no violation with ``L = 5|scale|``."""
    run = build_experiment(make_cfg([*FF, "uncertainty.bound=relative", "sim.t_final=2"])).run()
    x, x0 = run.x, run.x0.unsqueeze(-2)  # (T, B, N, n), (T, B, 1, n)
    d = 5.0 * torch.sin(x[..., 0]) * torch.cos(x[..., 1])
    d0 = 5.0 * torch.sin(x0[..., 0]) * torch.cos(x0[..., 1])
    torch.testing.assert_close(run.uncertainty, (d - d0).abs(), rtol=1e-12, atol=1e-15)
    torch.testing.assert_close(
        run.bound, 5.0 * torch.linalg.vector_norm(x - x0, dim=-1), rtol=1e-14, atol=1e-15
    )
    assert float(run.metrics["bound_violation_rate"].max()) == 0.0
    assert float(run.metrics["bound_excess_max"].max()) <= 0.0
    assert float((d - d0).abs().max()) > 0.1  # the deviation is there to monitor


class _NominalWithBound(PaperUncertainty):
    """The nominal plant (5) (``Π = 0``) with the paper uncertainty's bound: the model the learner's value
    ``V_i = ∫ (r_i + Γ_i) dt`` is the value of."""

    def perturbation_sf(self, x):
        return (torch.zeros_like(x[0]),)


def _integrand_at_end(bound: str, t_final: float) -> torch.Tensor:
    """``r_i + Γ_i`` (what (22) integrates) at the end of a feedforward run of the nominal plant, ``(N, B)``."""
    overrides = [f"uncertainty.bound={bound}", f"sim.t_final={t_final}", "sim.dt=0.01"]
    exp = build_experiment(make_cfg([*FF, *overrides]))
    exp = exp.replace(uncertainty=_NominalWithBound(bound=bound))
    run = exp.run()
    f, y = exp.field, joint_internal(run.final.y)
    t = torch.tensor(t_final, dtype=F64)
    x, params, x0, x0_rate, _, error, F, G, u_ff, _ = f._at(t, y)
    gam = f.gamma(f.uncertainty.bound_at(x, x0))
    return f.residual(error, params, F, G, x0_rate, gam, u_ff=u_ff).cost + gam


def test_the_value_integrand_vanishes_with_the_relative_bound_only():
    """On the nominal plant the feedforward run reaches consensus; the integrand ``r_i + Γ_i`` of ``V_i`` then
    falls far below the absolute bound's, whose ``Γ_i(x)`` stays at its value on the leader's path (so that
    ``V_i`` is infinite)."""
    absolute, relative = _integrand_at_end("absolute", 20.0), _integrand_at_end("relative", 20.0)
    assert float(absolute.min()) > 1e-3
    assert float(relative.max()) < 1e-3 * float(absolute.min())


def test_traced_and_plain_runs_agree_with_the_relative_bound():
    """``sim.trace`` replays the step with the relative bound (its ``x − x0`` and ``d(x0)``) as stepped from
    Python."""
    exp = build_experiment(
        make_cfg([*FF, "uncertainty.bound=relative", "sim.t_final=0.5", "sim.compile=false"])
    )
    plain = exp.replace(settings=dataclasses.replace(exp.settings, trace=False)).run()
    traced = exp.replace(settings=dataclasses.replace(exp.settings, trace=True)).run()
    assert traced.stats["traced"] and not plain.stats["traced"]
    for a, b in (
        (plain.x, traced.x),
        (plain.params, traced.params),
        (plain.residual, traced.residual),
        (plain.uncertainty, traced.uncertainty),
        (plain.bound, traced.bound),
    ):
        assert float((a - b).abs().max()) < 1e-9


def test_the_bound_is_offered_where_a_lipschitz_constant_exists():
    """``RandomSinusoidalUncertainty`` (``∇Π`` grows with ``‖x‖``) has no relative bound; a wrong ``bound`` is
    refused naming the argument."""
    assert not RandomSinusoidalUncertainty(1, 3).relative
    with pytest.raises(TypeError):
        RandomSinusoidalUncertainty(1, 3, bound="relative")  # type: ignore[call-arg]
    with pytest.raises(drcc_torch.ConfigError) as err:
        PaperUncertainty(bound="foo")
    assert err.value.key == "bound" and "absolute" in err.value.message
    with pytest.raises(drcc_torch.ConfigError) as err:  # from the config: one line naming the key
        build_experiment(make_cfg(["uncertainty.bound=foo"]))
    assert err.value.key == "uncertainty.bound" and "\n" not in str(err.value)


def test_jobs_side_by_side_keep_their_own_bound():
    """A batched sweep holds ``scale`` per element under one relative bound (each element's ``5|scale|``) and
    keeps an absolute and a relative job apart."""
    jobs = [PaperUncertainty(scale=s, bound="relative") for s in (1.0, -3.0)]
    both = side_by_side(jobs, [1, 1], F64, "cpu")
    assert both.relative and "scale" in both._stacked
    x = (torch.tensor([[0.5, 0.5]], dtype=F64), torch.tensor([[0.0, 0.0]], dtype=F64))
    torch.testing.assert_close(
        both.bound_at(x, (0.2, 0.4)),
        torch.tensor([[5.0, 15.0]], dtype=F64) * 0.5,
        rtol=1e-15,
        atol=0,
    )
    with pytest.raises(NotStackable):
        side_by_side([PaperUncertainty(), PaperUncertainty(bound="relative")], [1, 1], F64, "cpu")
