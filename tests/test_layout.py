"""Components in the public ``(..., n)`` convention run through the one adapter and give the numbers of the
built-in state-first ones (drcc_torch.models.layout)."""

from __future__ import annotations

import pytest
import torch

from conftest import make_cfg
from test_train import USER_MODULE
from drcc_torch.models.layout import flip, join, muladd, public_call, split, state_first_call
from drcc_torch.models.systems import SingleLinkArm, System
from drcc_torch.models.uncertainty import PaperUncertainty, Uncertainty
from drcc_torch.sim.state import joint_internal
from drcc_torch.workflow.config import build_experiment

GRAVITY, DAMPING, GAIN = [4.9, 5.0, 5.1], [0.2, 0.3, 0.1], [0.1, 0.2, 0.3]
SCALES = [1.0, 2.0, 0.5, 3.0]


class PublicArm(System):
    """The paper's arm written the way a user would: ``(..., N, 2)`` tensors, per-agent constants ``(N,)``."""

    state_dim, input_dim = 2, 1

    def __init__(self) -> None:
        super().__init__()
        for name, value in (("gravity", GRAVITY), ("damping", DAMPING), ("gain", GAIN)):
            self.register_buffer(name, torch.tensor(value, dtype=torch.float64))

    @property
    def input_bound(self) -> torch.Tensor:
        return self.gain.abs()

    def drift(self, x: torch.Tensor) -> torch.Tensor:
        return torch.stack(
            (x[..., 1], -self.gravity * torch.sin(x[..., 0]) - self.damping * x[..., 1]), -1
        )

    def input_matrix(self, x: torch.Tensor) -> torch.Tensor:
        g = self.gain * torch.ones_like(x[..., 0])
        return torch.stack((torch.zeros_like(g), g), -1)[..., None]


class PublicUncertainty(Uncertainty):
    """The paper's uncertainty with one scale per batch element, ``x (B, N, 2)``."""

    def __init__(self) -> None:
        super().__init__()
        self.register_buffer("scale", torch.tensor(SCALES, dtype=torch.float64)[:, None])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (self.scale * 5.0 * torch.sin(x[..., 0]) * torch.cos(x[..., 1]))[..., None]

    def bound(self, x: torch.Tensor) -> torch.Tensor:
        return torch.linalg.vector_norm(x, dim=-1)


def _experiments():
    exp = build_experiment(
        make_cfg(
            [f"batch.size={len(SCALES)}", "init.state=[-1,1]", "sim.t_final=0.2", "logger=none"]
        )
    )
    built_in = exp.replace(
        system=SingleLinkArm(GRAVITY, DAMPING, GAIN), uncertainty=PaperUncertainty(scale=SCALES)
    )
    return built_in, exp.replace(system=PublicArm(), uncertainty=PublicUncertainty())


def test_public_components_give_the_built_in_field():
    built_in, user = _experiments()
    y = joint_internal(built_in.initial_state())
    t = torch.tensor(0.37, dtype=torch.float64)
    (rates_a, sig_a), (rates_b, sig_b) = built_in.field(t, y), user.field(t, y)
    for a, b in zip(rates_a, rates_b):
        if isinstance(a, tuple) and not a:  # no learning-law state under (23)
            assert b == ()
            continue
        torch.testing.assert_close(
            join(a) if isinstance(a, tuple) else a,
            join(b) if isinstance(b, tuple) else b,
            rtol=0,
            atol=1e-12,
        )
    torch.testing.assert_close(sig_b.residual, sig_a.residual, rtol=0, atol=1e-12)
    assert float(sig_a.uncertainty.abs().max()) > 0.1  # the per-element scales reached the plant


def test_public_components_give_the_built_in_run():
    built_in, user = _experiments()
    a, b = built_in.run(), user.run()
    for name in ("x", "params", "u", "residual", "uncertainty"):
        torch.testing.assert_close(getattr(b, name), getattr(a, name), rtol=0, atol=1e-12)
    assert (a.params[-1] - a.params[0]).abs().max() > 1e-3


def test_the_adapter_both_ways_on_per_agent_constants():
    x = torch.randn(5, 3, 2, dtype=torch.float64)  # (B, N, n)
    arm = SingleLinkArm(GRAVITY, DAMPING, GAIN)
    expected = torch.stack(
        (
            x[..., 1],
            -torch.tensor(GRAVITY, dtype=torch.float64) * torch.sin(x[..., 0])
            - torch.tensor(DAMPING, dtype=torch.float64) * x[..., 1],
        ),
        -1,
    )
    torch.testing.assert_close(
        arm.drift(x), expected, rtol=0, atol=1e-15
    )  # public from state-first
    comps = split(flip(x))
    torch.testing.assert_close(
        join(PublicArm().drift_sf(comps)), join(arm.drift_sf(comps)), rtol=0, atol=1e-15
    )
    G = PublicArm().input_matrix_sf(comps)  # state-first from public: n rows of m entries
    assert len(G) == 2 and len(G[0]) == 1
    torch.testing.assert_close(
        G[1][0], torch.tensor(GAIN, dtype=torch.float64)[:, None].expand(3, 5)
    )
    # more leading axes than (B, N): the agent axis stays the one before the state axis
    xt = torch.randn(4, 5, 3, 2, dtype=torch.float64)
    torch.testing.assert_close(arm.drift(xt)[2], arm.drift(xt[2]), rtol=0, atol=0)


def test_a_system_that_implements_neither_convention_says_so():
    class Nothing(System):
        state_dim, input_dim = 2, 1

    with pytest.raises(NotImplementedError, match="neither drift nor drift_sf"):
        Nothing().drift_sf((torch.zeros(3, 2), torch.zeros(3, 2)))
    with pytest.raises(NotImplementedError, match="neither drift nor drift_sf"):
        Nothing().drift(torch.zeros(3, 2))


def test_public_call_and_state_first_call_are_inverse():
    v = torch.randn(6, 3, 4, dtype=torch.float64)

    def public(u: torch.Tensor) -> torch.Tensor:  # (B, N, c) -> (B, N, c)
        return u * torch.arange(1.0, 5.0, dtype=torch.float64)

    there = state_first_call(public, split(flip(v)), out_axes=1)
    back = public_call(lambda comps: state_first_call(public, comps, out_axes=1), v, out_axes=1)
    torch.testing.assert_close(flip(join(there)), public(v), rtol=0, atol=0)
    torch.testing.assert_close(back, public(v), rtol=0, atol=0)


def _readme_system() -> type:
    """The DoubleIntegrator of docs/guide/extending.md, public convention (test_train runs it as a user's file)."""
    namespace: dict = {}
    exec(USER_MODULE, namespace)
    return namespace["DoubleIntegrator"]


DoubleIntegrator = _readme_system()


class DoubleIntegratorSF(DoubleIntegrator):
    """The same example in the state-first convention (docs/guide/extending.md)."""

    drift = System.drift
    input_matrix = System.input_matrix

    def drift_sf(self, x):
        x1, x2 = x
        return x2, -self.drag * x2

    def input_matrix_sf(self, x):
        return (0.0,), (1.0,)


def test_the_readme_system_in_both_conventions():
    exp = build_experiment(
        make_cfg(["experiment=vl2010", "sim.t_final=0.5", "batch.size=2", "init.state=[-1,1]"])
    )
    a = exp.replace(system=DoubleIntegrator(0.5)).run()
    b = exp.replace(system=DoubleIntegratorSF(0.5)).run()
    x = torch.randn(4, 1, 2, dtype=torch.float64)
    torch.testing.assert_close(
        DoubleIntegratorSF(0.5).drift(x), DoubleIntegrator(0.5).drift(x), rtol=0, atol=0
    )
    torch.testing.assert_close(
        DoubleIntegratorSF(0.5).input_matrix(x), DoubleIntegrator(0.5).input_matrix(x)
    )
    for name in ("x", "params", "u"):
        torch.testing.assert_close(b.trajectory()[name], a.trajectory()[name], rtol=0, atol=1e-12)


def test_muladd_folds_numbers_and_is_one_operation_on_tensors():
    """``acc + value·a·b``: numeric zeros and ones folded (no operation), one ``addcmul`` for two tensors, one
    ``add`` with ``alpha`` for a number times a tensor; the numbers of the two-operation form to rounding."""
    from drcc_torch.sim.engine.autocompile import count_ops

    gen = torch.Generator().manual_seed(0)
    acc, a, b = (torch.rand(3, 4, generator=gen, dtype=torch.float64) for _ in range(3))
    assert muladd(acc, 0.0, b) is acc and muladd(acc, a, 2.0, value=0.0) is acc
    assert muladd(0.0, 1.0, b) is b
    assert muladd(1.5, 2.0, 3.0, value=0.5) == 4.5
    torch.testing.assert_close(muladd(acc, a, b, value=-2.0), acc - 2.0 * a * b, rtol=0, atol=1e-15)
    torch.testing.assert_close(muladd(acc, 3.0, b), acc + 3.0 * b, rtol=0, atol=1e-15)
    torch.testing.assert_close(muladd(0.0, a, b, value=0.25), 0.25 * (a * b), rtol=0, atol=1e-15)
    assert count_ops(lambda _: muladd(acc, a, b, value=-2.0), None) == 1
    assert count_ops(lambda _: muladd(acc, 3.0, b), None) == 1
    assert count_ops(lambda _: muladd(acc, b, 1.0), None) == 1
