"""Any ``nn.Module`` as a critic (``critic=module``, ``critic=icnn``): one copy per follower through torch.func."""

from __future__ import annotations

import functools
import sys

import numpy as np
import pytest
import torch
from torch import nn

import drcc_torch
from conftest import make_cfg, train
from test_critic_runs import doc_block
from drcc_torch.errors import ConfigError
from drcc_torch.models.critics import ModuleCritic
from drcc_torch.models.critics.nets import ICNN, MLP
from drcc_torch.workflow.config import build_experiment

VL = [
    "logger=none",
    "experiment=vl2010",
    "excitation=none",
    "ablation.frozen=false",
    "learning=extrapolation",
]

#: the 10-line module of docs/custom_critic.md, written to a folder outside the package by the test
USER_NET = doc_block("custom_critic.md", "python", "class Net(nn.Module)")


def _grid() -> torch.Tensor:
    g = torch.linspace(-1, 1, 41, dtype=torch.float64)
    return torch.stack(torch.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)


def _vstar(E: torch.Tensor) -> torch.Tensor:
    return 0.5 * E[..., 0] ** 2 + E[..., 1] ** 2  # VL2010's optimal value


def _relative_rms(value) -> float:
    E = _grid()
    return float(torch.sqrt(((value(E) - _vstar(E)) ** 2).mean() / (_vstar(E) ** 2).mean()))


def test_a_users_plain_module_learns_vl2010_and_comes_back_as_itself(tmp_path):
    """The 10-line nn.Module of docs/custom_critic.md in the user's own file, through _target_, the pd wrapper and Bellman-error
    extrapolation: within 5 % relative RMS of V* on [-1, 1]² after 10 s, and the learned network is the
    user's class again, its forward under the wrapper equal to the run's V̂ to 1e-12."""
    user = tmp_path / "user"
    user.mkdir()
    (user / "my_nets.py").write_text(USER_NET)
    out = tmp_path / "run"
    assert len(USER_NET.strip().splitlines()) <= 12
    proc = train(
        out,
        *VL,
        "critic=module",
        "critic.net._target_=my_nets.Net",
        "critic.structure=pd",
        "sim.t_final=10",
        cwd=user,
    )
    assert proc.returncode == 0, proc.stderr
    sys.path.insert(0, str(user))
    try:
        run = drcc_torch.load_run(out, trust=["my_nets"])
        before = _relative_rms(
            lambda E: run.critic.value(E, run.experiment.params_init[0, 0].expand(len(E), -1))
        )
        after = _relative_rms(run.value)
        assert after < 0.05 and after < 0.2 * before, (before, after)
        net = run.critic_module(agent=0, batch=0)
        assert type(net).__module__ == "my_nets" and type(net).__name__ == "Net"
        E = _grid()
        with torch.no_grad():
            diff = net(E) - net(torch.zeros(1, 2, dtype=torch.float64))
            wrapped = (diff * diff).sum(-1) + run.critic.eps * (E * E).sum(-1)
        torch.testing.assert_close(wrapped, run.value(E), rtol=0, atol=1e-12)
        # the checkpoint holds the follower's state dict, tensors only, batch first
        saved = run.checkpoint["critic_modules"][0]
        assert set(saved) == set(net.state_dict())
        for name, tensor in net.state_dict().items():
            torch.testing.assert_close(saved[name][0], tensor, rtol=0, atol=0)
    finally:
        sys.path.remove(str(user))
        sys.modules.pop("my_nets", None)


def _icnn_critic(seed: int = 0) -> ModuleCritic:
    return ModuleCritic(functools.partial(ICNN, hidden=[16, 16]), 2, "convex", eps=0.0, seed=seed)


def _second_differences(
    critic: ModuleCritic, theta: torch.Tensor, generator: torch.Generator
) -> torch.Tensor:
    """``V(a) + V(b) − 2 V((a + b)/2)`` on 1000 random segments in ``[−2, 2]²`` (one θ per segment)."""
    a, b = (4 * torch.rand(2, 1000, 2, generator=generator, dtype=torch.float64) - 2).unbind(0)
    V = lambda E: critic.value(E, theta)  # noqa: E731
    return V(a) + V(b) - 2 * V((a + b) / 2)


def test_icnn_is_convex_along_random_lines_and_an_mlp_is_not():
    gen = torch.Generator().manual_seed(0)
    critic = _icnn_critic()
    base = critic.initial_params(1000, 1)[:, 0]
    theta = base + 2.0 * torch.randn(
        base.shape, generator=gen, dtype=torch.float64
    )  # any parameters at all
    assert float(_second_differences(critic, theta, gen).min()) >= -1e-12
    mlp = ModuleCritic(functools.partial(MLP, hidden=[16], out_features=1), 2, "shift")
    theta = mlp.initial_params(1000, 1)[:, 0] * 3.0
    assert float(_second_differences(mlp, theta, gen).min()) < -1e-3  # the check can fail


def test_icnn_value_is_zero_at_zero_and_positive_definite():
    critic = ModuleCritic(functools.partial(ICNN, hidden=[8]), 2, "convex", eps=0.25)
    theta = critic.initial_params(1, 1)[0, 0]
    E = 2 * torch.rand(500, 2, generator=torch.Generator().manual_seed(1), dtype=torch.float64) - 1
    assert abs(float(critic.value(torch.zeros(2, dtype=torch.float64), theta))) < 1e-15
    assert bool((critic.value(E, theta.expand(500, -1)) >= 0.25 * (E * E).sum(-1) - 1e-12).all())


@pytest.mark.slow  # about 25 s (a module critic learning vl2010 in the default suite: the plain-module test)
def test_icnn_learns_vl2010():
    """Within 5 % relative RMS of V* on [-1, 1]² after 4 s (3.5 %; 2.7 % after 10 s)."""
    exp = build_experiment(make_cfg(VL + ["critic=icnn", "sim.t_final=4"]))
    rollout = exp.run()
    critic = exp.field.critic
    before = _relative_rms(lambda E: critic.value(E, exp.params_init[0, 0].expand(len(E), -1)))
    after = _relative_rms(lambda E: critic.value(E, rollout.final_params[0, 0].expand(len(E), -1)))
    assert after < 0.05 and after < 0.2 * before, (before, after)


def test_value_and_gradient_are_the_modules():
    """V̂ and ∇V̂ for all (B, N) against each follower's module evaluated by hand (autograd of the wrapper)."""
    critic = ModuleCritic(
        functools.partial(MLP, hidden=[6], out_features=3), 2, "pd", eps=0.1, seed=3
    )
    theta = critic.initial_params(2, 3)
    theta = theta + 0.1 * torch.randn(
        theta.shape, generator=torch.Generator().manual_seed(2), dtype=torch.float64
    )
    E = torch.randn(2, 3, 2, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    V, G = critic.value(E, theta), critic.grad(E, theta)
    for b in range(2):
        for i in range(3):
            net = critic.module(theta[b, i])
            e = E[b, i].clone().requires_grad_(True)
            diff = net(e) - net(torch.zeros(2, dtype=torch.float64))
            v = (diff * diff).sum() + 0.1 * (e * e).sum()
            (g,) = torch.autograd.grad(v, e)
            torch.testing.assert_close(V[b, i], v.detach(), rtol=0, atol=1e-14)
            torch.testing.assert_close(G[b, i], g, rtol=0, atol=1e-14)
    # the followers' networks are independent draws, reproducible from the seed
    assert (theta[0, 0] - theta[0, 1]).abs().max() > 0.01
    torch.testing.assert_close(
        critic.initial_params(1, 3)[0],
        ModuleCritic(
            functools.partial(MLP, hidden=[6], out_features=3), 2, "pd", seed=3
        ).initial_params(1, 3)[0],
        rtol=0,
        atol=0,
    )


@pytest.mark.parametrize(
    "hand, wrapper, law",
    [
        ("mlp_pd", "pd", "extrapolation"),
        ("mlp", "shift", "extrapolation"),
        ("mlp_pd", "pd", "adam"),
        pytest.param("mlp_pd", "pd", "normalized_gradient", marks=pytest.mark.slow),
        pytest.param("mlp_pd", "pd", "least_squares", marks=pytest.mark.slow),
    ],
)
def test_the_generic_path_reproduces_the_hand_batched_mlp(hand, wrapper, law):
    """critic=module with MLP(output_bias=false, init_scale=1) is critic=mlp/mlp_pd's network, drawn alike:
    the same initial parameters exactly and, under every learning law, the same run to 1e-12 (torch.func
    against hand-written matmuls and input gradients)."""
    common = [
        "logger=none",
        "experiment=vl2010",
        f"learning={law}",
        "sim.t_final=1",
        "ablation.frozen=false",
        "seed=1",
        *(["excitation=none"] if law == "extrapolation" else []),
    ]
    a = build_experiment(make_cfg(common + [f"critic={hand}"]))
    extra = ["+critic.net.out_features=1"] if wrapper == "shift" else []
    b = build_experiment(
        make_cfg(
            common
            + [
                "critic=module",
                f"critic.structure={wrapper}",
                "+critic.net.output_bias=false",
                "+critic.net.init_scale=1.0",
                *extra,
            ]
        )
    )
    torch.testing.assert_close(b.params_init, a.params_init, rtol=0, atol=0)
    ra, rb = a.run(), b.run()
    assert (
        float((ra.params[-1] - ra.params[0]).abs().max()) > 1e-5
    )  # it learned ((23) moves slowest)
    np.testing.assert_allclose(rb.params.numpy(), ra.params.numpy(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(rb.x.numpy(), ra.x.numpy(), rtol=0, atol=1e-12)


def test_a_batch_of_16_is_16_runs_of_one():
    common = [
        "logger=none",
        "experiment=vl2010",
        "critic=module",
        "+critic.net.hidden=[6]",
        "+critic.net.out_features=3",
        "learning=extrapolation",
        "learning.points=5",
        "ablation.frozen=false",
        "sim.t_final=0.3",
        "sim.dt=0.02",
    ]
    batch = build_experiment(make_cfg(common + ["batch.size=16", "init.state=[-1,1]"]))
    together = batch.run()
    one = build_experiment(make_cfg(common))
    for b in range(16):
        alone = one.with_initial_states(batch.x_init[b : b + 1]).run()
        np.testing.assert_allclose(
            alone.params[:, 0].numpy(), together.params[:, b].numpy(), rtol=0, atol=1e-12
        )
        np.testing.assert_allclose(
            alone.x[:, 0].numpy(), together.x[:, b].numpy(), rtol=0, atol=1e-12
        )
    assert float((together.params[-1] - together.params[0]).abs().max()) > 1e-3  # it learned


@pytest.mark.slow
@pytest.mark.parametrize(
    "law",
    [["learning=extrapolation", "learning.points=4"], ["learning=adam"], ["learning.alpha=10"]],
    ids=["extrapolation", "adam", "normalized_gradient"],
)
def test_module_critic_compiled_equals_eager(law):
    common = [
        "logger=none",
        "experiment=vl2010",
        "critic=module",
        "+critic.net.hidden=[5]",
        "+critic.net.out_features=3",
        "sim.t_final=0.3",
        "sim.dt=0.02",
        "sim.log_every=4",
        "batch.size=2",
        "init.state=[-1,1]",
        *law,
    ]
    eager = build_experiment(make_cfg(common)).run()
    compiled = build_experiment(make_cfg([*common, "sim.compile=true"])).run()
    assert compiled.stats["compiled"]  # its torch.compile'd chunk agreed with the eager steps
    assert (eager.params[-1] - eager.params[0]).abs().max() > 1e-4
    for name in ("x", "params", "u", "residual"):
        torch.testing.assert_close(
            compiled.trajectory()[name], eager.trajectory()[name], rtol=0, atol=1e-10
        )


class _Vector(nn.Module):
    def __init__(self, state_dim: int):
        super().__init__()
        self.lin = nn.Linear(state_dim, 3)

    def forward(self, e):
        return self.lin(e)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"net": 3}, "nn.Module or a factory"),
        ({"net": functools.partial(_Vector), "structure": "convex"}, "scalar output"),
        ({"net": functools.partial(_Vector), "structure": "cube"}, "structure"),
        ({"net": functools.partial(_Vector, state_dim=5)}, "fails on an input of shape"),
        ({"net": functools.partial(nn.Tanh)}, "no parameters"),
        ({"net": functools.partial(_Vector), "eps": -1}, "eps"),
    ],
)
def test_bad_modules_are_refused_with_the_reason(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        ModuleCritic(state_dim=2, **{"structure": "pd", **kwargs})


def test_bad_module_config_names_the_key():
    with pytest.raises(ConfigError) as info:
        build_experiment(make_cfg(VL + ["critic=module", "critic.net._target_=torch.nn.Tanh"]))
    assert info.value.key == "critic.net"
    with pytest.raises(ConfigError) as info:
        build_experiment(make_cfg(VL + ["critic=module", "critic.structure=cube"]))
    assert info.value.key == "critic.structure"


@pytest.mark.slow  # one torch.compile of a network critic's chunk, about 70 s
def test_the_default_module_critic_compiles_at_one_scenario():
    """The benchmark's ``critic=module`` (its default 16-16-8 tanh network under ``pd``) on VL2010 at B = 1: its
    torch.compile'd chunk agrees with the eager steps, so the run is compiled (``layout.quad``'s terms as
    ``addcmul`` once made it disagree by 3e-6 and fall back to eager)."""
    common = [
        "logger=none",
        "progress=false",
        "ablation.frozen=false",
        "experiment=vl2010",
        "critic=module",
        "batch.size=1",
        "init.state=[-1,1]",
        "sim.t_final=0.2",
    ]
    eager = build_experiment(make_cfg(common)).run()
    compiled = build_experiment(make_cfg([*common, "sim.compile=true"])).run()
    assert compiled.stats["compiled"]
    for name in ("x", "params", "u", "residual"):
        torch.testing.assert_close(
            compiled.trajectory()[name], eager.trajectory()[name], rtol=0, atol=1e-10
        )
