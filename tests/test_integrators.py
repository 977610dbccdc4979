"""Fixed-step integrators (DESIGN §4): convergence order on a linear ODE, tuple states, built by ``_target_``."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
import torch

from conftest import make_cfg
from drcc_torch.errors import ConfigError
from drcc_torch.sim.integrators import RK4, Euler, Integrator
from drcc_torch.workflow.config import build_experiment

M_NP = np.array([[0.0, 1.0], [-2.0, -0.3]])
M = torch.tensor(M_NP, dtype=torch.float64)
Y0_NP = np.array([1.0, 0.0])
T = 2.0


def _linear_field(
    t: torch.Tensor, y: tuple[torch.Tensor, ...]
) -> tuple[tuple[torch.Tensor, ...], dict]:
    (v,) = y
    dv = M @ v
    return (dv,), {"t": t.clone(), "v": v.clone()}


def _integrate(integrator: Integrator, f, y0: tuple[torch.Tensor, ...], t_final: float, dt: float):
    steps = int(round(t_final / dt))
    assert abs(steps * dt - t_final) < 1e-12
    t = torch.tensor(0.0, dtype=torch.float64)
    y = y0
    for _ in range(steps):
        y, _ = integrator.step(f, t, y, dt)
        t = t + dt
    return y


def _error(integrator: Integrator, dt: float) -> float:
    exact = scipy.linalg.expm(M_NP * T) @ Y0_NP
    (y,) = _integrate(integrator, _linear_field, (torch.tensor(Y0_NP, dtype=torch.float64),), T, dt)
    assert y.dtype == torch.float64
    return float(np.linalg.norm(y.numpy() - exact))


def _observed_orders(integrator: Integrator, steps: list[float]) -> list[float]:
    errors = [_error(integrator, h) for h in steps]
    return [math.log2(e1 / e2) for e1, e2 in zip(errors, errors[1:])]


def test_rk4_is_fourth_order() -> None:
    orders = _observed_orders(RK4(), [0.1, 0.05, 0.025, 0.0125])
    assert len(orders) == 3
    for p in orders:
        assert abs(p - 4.0) < 0.25, orders
    assert _error(RK4(), 0.0125) < 1e-8


def test_euler_is_first_order() -> None:
    orders = _observed_orders(Euler(), [0.01, 0.005, 0.0025])
    assert len(orders) == 2
    for p in orders:
        assert abs(p - 1.0) < 0.25, orders
    assert _error(Euler(), 0.0025) < 1e-2


def test_declared_orders_and_names() -> None:
    assert RK4.order == 4 and RK4.name == "rk4"
    assert Euler.order == 1 and Euler.name == "euler"


def test_single_steps_by_hand() -> None:
    # One step of y' = -y from y = 1 with dt = 0.1:
    #   Euler: 1 - 0.1 = 0.9
    #   RK4:   1 - h + h^2/2 - h^3/6 + h^4/24 = 1 - 0.1 + 0.005 - 0.000166666... + 0.0000041666... = 0.9048375
    def f(t, y):
        return (-y[0],), None

    t = torch.tensor(0.0, dtype=torch.float64)
    y = (torch.tensor(1.0, dtype=torch.float64),)
    (ye,), _ = Euler().step(f, t, y, 0.1)
    (yr,), _ = RK4().step(f, t, y, 0.1)
    assert float(ye) == pytest.approx(0.9, abs=1e-14)
    assert float(yr) == pytest.approx(0.9048375, abs=1e-14)


def test_aux_is_from_the_start_of_the_step() -> None:
    t = torch.tensor(0.3, dtype=torch.float64)
    v = torch.tensor([1.0, -2.0], dtype=torch.float64)
    for integrator in (RK4(), Euler()):
        _, aux = integrator.step(_linear_field, t, (v,), 0.1)
        torch.testing.assert_close(aux["t"], t)
        torch.testing.assert_close(aux["v"], v)


def test_tuple_state_of_different_shapes() -> None:
    # a: (3, 2), each row follows y' = M y; b: (3,), each entry decays with its own rate k.
    a0_np = np.array([[1.0, 0.0], [0.0, 1.0], [-0.5, 2.0]])
    k_np = np.array([0.5, 1.0, 2.0])
    b0_np = np.array([1.0, -3.0, 0.25])
    k = torch.tensor(k_np, dtype=torch.float64)

    def f(t, y):
        a, b = y
        assert a.shape == (3, 2) and b.shape == (3,)
        return (a @ M.T, -k * b), None

    y0 = (torch.tensor(a0_np, dtype=torch.float64), torch.tensor(b0_np, dtype=torch.float64))
    expm = scipy.linalg.expm(M_NP * T)
    a_exact = a0_np @ expm.T
    b_exact = b0_np * np.exp(-k_np * T)

    for integrator, dt, tol in ((RK4(), 0.01, 1e-8), (Euler(), 0.001, 5e-3)):
        out = _integrate(integrator, f, y0, T, dt)
        assert isinstance(out, tuple) and len(out) == 2
        a, b = out
        assert a.shape == (3, 2) and b.shape == (3,)
        assert a.dtype == torch.float64 and b.dtype == torch.float64
        np.testing.assert_allclose(a.numpy(), a_exact, rtol=0, atol=tol)
        np.testing.assert_allclose(b.numpy(), b_exact, rtol=0, atol=tol)
    # The initial state was not modified in place.
    np.testing.assert_array_equal(y0[0].numpy(), a0_np)
    np.testing.assert_array_equal(y0[1].numpy(), b0_np)


@pytest.mark.parametrize(("option", "cls"), [("rk4", RK4), ("euler", Euler)])
def test_integrator_options_build_by_target(option: str, cls: type[Integrator]) -> None:
    assert type(build_experiment(make_cfg([f"integrator={option}"])).integrator) is cls


@pytest.mark.parametrize("target", ["nope", "drcc_torch.models.systems.VL2010"])
def test_bad_integrator_target_names_the_group(target: str) -> None:
    with pytest.raises(ConfigError) as err:
        build_experiment(make_cfg([f"integrator._target_={target}"]))
    assert err.value.key == "integrator"
    assert "\n" not in str(err.value)
