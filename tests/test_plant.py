"""Model error: a real plant (1) that differs from the model the controller and the learning law use
(``ClosedLoop.plant``)."""

from __future__ import annotations

import pytest
import torch

import drcc_torch
from drcc_torch.errors import ConfigError
from drcc_torch.models.layout import add, lin
from drcc_torch.models.per_element import side_by_side
from drcc_torch.models.systems import SingleLinkArm, VL2010

COOPERATIVE = ["logger=none", "progress=false", "experiment=paper_cooperative"]


def _experiment(extra: list[str]) -> drcc_torch.Experiment:
    return drcc_torch.compose([*COOPERATIVE, "ablation.frozen=false", *extra])


def test_plant_enters_the_state_rate_only():
    """With a plant ``F_p, G_p``: ``ẋ = F_p(x) + G_p(x)(u + Π(x))``, where ``u``, the weights' rate and the
    residual are those of the model, i.e. of the field without a plant."""
    exp = _experiment(["batch.size=2", "init.state=[-1,1]"])
    plant = SingleLinkArm(gravity=1.2 * 4.905, damping=0.8 * 0.2, gain=1.2 * 0.1)
    wrong = exp.replace(plant=plant)
    y = exp.start_state().internal().y
    (rate, sig) = exp.field(0.3, y)
    (rate_p, sig_p) = wrong.field(0.3, y)
    for a, b in zip(rate[1:], rate_p[1:]):  # weights, leader, integrals, gain: the model's
        for u, v in zip(a if isinstance(a, tuple) else (a,), b if isinstance(b, tuple) else (b,)):
            torch.testing.assert_close(u, v, rtol=0, atol=0)
    torch.testing.assert_close(sig.residual, sig_p.residual, rtol=0, atol=0)
    x = y[0]
    pi = wrong.field.uncertainty.perturbation_sf(x)
    drive = [add(uj, pj) for uj, pj in zip(sig_p.u, pi)]
    want = [add(f, g) for f, g in zip(plant.drift_sf(x), lin(plant.input_matrix_sf(x), drive))]
    for got, w in zip(rate_p[0], want):
        torch.testing.assert_close(got, w + torch.zeros_like(got), rtol=1e-15, atol=1e-15)


def test_plant_equal_to_the_model_changes_nothing():
    exp = _experiment(["batch.size=2", "init.state=[-1,1]", "sim.t_final=0.5"])
    same = exp.replace(plant=SingleLinkArm())
    a, b = exp.run(), same.run()
    torch.testing.assert_close(a.x, b.x, rtol=0, atol=0)
    torch.testing.assert_close(a.params, b.params, rtol=0, atol=0)


def test_per_element_plant_matches_separate_runs():
    """One batch with a plant per element (:func:`side_by_side`) gives each element's separate run, and the
    frozen ablation repeats the plant's constants with the batch."""
    gains = (0.8, 1.2)
    plants = [SingleLinkArm(gravity=4.905 * g, gain=0.1 / g) for g in gains]
    over = ["init.state=[[0.5, 0.0], [-0.5, 0.5], [1.0, -0.5]]", "sim.t_final=0.5"]
    exp = drcc_torch.compose([*COOPERATIVE, "ablation.frozen=true", "batch.size=2", *over])
    plant = side_by_side(plants, [1, 1], torch.float64, "cpu")
    batch = exp.replace(plant=plant).run()
    for b, p in enumerate(plants):
        one = drcc_torch.compose([*COOPERATIVE, "ablation.frozen=true", *over]).replace(plant=p)
        alone = one.run()
        torch.testing.assert_close(batch.x[:, b], alone.x[:, 0], rtol=1e-12, atol=1e-12)
        torch.testing.assert_close(
            batch.frozen.x[:, b], alone.frozen.x[:, 0], rtol=1e-12, atol=1e-12
        )
    assert not torch.equal(batch.x[:, 0], batch.x[:, 1])


def test_plant_of_another_shape_is_refused():
    exp = _experiment([])
    with pytest.raises(ConfigError, match="plant"):
        exp.replace(plant=drcc_torch.models.systems.LinearSystem([[0.0]], [[1.0]]))
    exp.replace(
        plant=VL2010()
    )  # n = 2, m = 1: accepted (any control-affine plant of the same sizes)
