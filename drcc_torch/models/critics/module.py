"""Any ``nn.Module`` as a critic: one independent copy per follower, batched with :mod:`torch.func`.

``critic=module critic.net._target_=my_nets.Net`` wraps a plain module ``f`` mapping ``E (..., n)`` to a scalar
(``(...)`` or ``(..., 1)``) — or, under ``pd``, to features ``(..., k)`` — into the critic contract
(:class:`~drcc_torch.models.critics.base.Critic`). A value function must be positive definite with
``V(0) = 0``; the structure wrapper (``critic.structure``) makes it so:

- ``shift``: ``V̂(E) = f(E) − f(0)`` (``V̂(0) = 0``; positive only if ``f`` learns it);
- ``pd``: ``V̂(E) = ‖f(E) − f(0)‖² + ε‖E‖²`` (positive definite for ``ε > 0``; ``critic=mlp_pd`` for any ``f``);
- ``convex``: ``V̂(E) = f(E) − f(0) − ∇f(0)ᵀE + ε‖E‖²``: for an input-convex ``f``
  (:class:`~drcc_torch.models.critics.icnn.ICNN`, ``critic=icnn``) convex and positive definite by
  construction (a convex function lies above its tangent at 0).

Each follower's network is built by calling the factory ``net`` (Hydra's ``_partial_: true``) with torch's
generator seeded by ``(seed, i)``, so the copies are independent and a run is reproducible; its parameters,
flattened in ``named_parameters()`` order, are follower ``i``'s ``θ_i`` — the integrator's state, one row per
batch element and follower, which every learning law advances. ``V̂`` and ``∇V̂`` are evaluated for all
``(B, N)`` at once with :func:`torch.func.functional_call` under :func:`torch.func.vmap`, the input gradient
with :func:`torch.func.grad`; the learning law's regressor ``∂e/∂θ`` is the field's autograd (vjp) regressor
through them. Buffers are shared by the followers (taken from follower 0's copy).
"""

from __future__ import annotations

import copy
import functools
import inspect
import math
from collections.abc import Callable

import numpy as np
import torch
from torch import nn
from torch.func import functional_call, grad, vmap

from drcc_torch.errors import ConfigError
from drcc_torch.models.critics.base import Critic
from drcc_torch.checks import integer, non_negative, one_of

__all__ = ["ModuleCritic", "WRAPPERS"]

WRAPPERS = ("shift", "pd", "convex")


def _seed_for(seed: int, agent: int) -> int:
    state = np.random.SeedSequence([seed, agent]).generate_state(2, dtype=np.uint32)
    return int(state[0]) << 31 | int(state[1]) >> 1


class ModuleCritic(Critic):
    """A plain ``nn.Module`` learnt per follower (module docstring).

    Args:
        net: a factory returning the module (a class or a ``functools.partial``; Hydra's ``_partial_: true``;
            given ``state_dim=n`` where it takes that argument and the config leaves it unset), or a module,
            whose copies are then re-initialised with ``reset_parameters()`` where it has one.
        state_dim: ``n``.
        structure: ``shift`` | ``pd`` | ``convex`` (module docstring).
        eps: the ``ε‖E‖²`` term of ``pd`` and ``convex`` (``≥ 0``).
        seed: follower ``i``'s network is built under ``torch.manual_seed`` of ``(seed, i)``.
    """

    linear_in_params = False

    def __init__(
        self,
        net: Callable[[], nn.Module] | nn.Module,
        state_dim: int,
        structure: str = "pd",
        eps: float = 0.25,
        seed: int = 0,
    ) -> None:
        super().__init__()
        self.state_dim = integer("state_dim", state_dim, 1)
        self.structure = one_of("structure", structure, tuple(WRAPPERS))
        self.eps = non_negative("eps", eps)
        self.seed = integer("seed", seed, 0)
        if not (isinstance(net, nn.Module) or callable(net)):
            raise ConfigError(
                "net", f"must be an nn.Module or a factory of one (_partial_: true), got {net!r}"
            )
        self._factory = net
        template = self.build(0)
        self.net = template  # follower 0's copy: the architecture, the buffers and the dtype/device
        names, shapes = [], []
        for name, p in template.named_parameters():
            names.append(name)
            shapes.append(tuple(p.shape))
        if not names:
            raise ConfigError("net", f"{type(template).__name__} has no parameters to learn")
        self._names, self._shapes = tuple(names), tuple(shapes)
        self._sizes = tuple(math.prod(s) for s in shapes)
        self.num_params = sum(self._sizes)
        self._check_output(template)

    @property
    def label(self) -> str:
        """``ModuleCritic(Net, pd)``: the class and the wrapper, for the start-up line."""
        return f"{type(self).__name__}({type(self.net).__name__}, {self.structure})"

    def extra_repr(self) -> str:
        return f"state_dim={self.state_dim}, structure={self.structure!r}, eps={self.eps}, num_params={self.num_params}"

    # -- the followers' modules -----------------------------------------------------------------------------
    def build(self, agent: int) -> nn.Module:
        """Follower ``agent``'s freshly initialised module (seeded by ``(seed, agent)``), float64."""
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(_seed_for(self.seed, agent))
            if isinstance(self._factory, nn.Module):
                module = copy.deepcopy(self._factory)
                for sub in module.modules():
                    if hasattr(sub, "reset_parameters"):
                        sub.reset_parameters()
            else:
                try:
                    module = self._factory(**self._fill())
                except TypeError as exc:
                    raise ConfigError("net", f"could not build the network: {exc}") from None
        if not isinstance(module, nn.Module):
            raise ConfigError("net", f"must build an nn.Module, got {type(module).__name__}")
        return module.to(torch.float64)

    def _fill(self) -> dict[str, int]:
        """``{"state_dim": n}`` where the factory takes a ``state_dim`` argument the config leaves unset."""
        bound = self._factory.keywords if isinstance(self._factory, functools.partial) else {}
        try:
            params = inspect.signature(self._factory).parameters
        except (TypeError, ValueError):
            return {}
        return (
            {"state_dim": self.state_dim}
            if "state_dim" in params and "state_dim" not in bound
            else {}
        )

    def _check_output(self, module: nn.Module) -> None:
        with torch.no_grad():
            try:
                out = module(torch.zeros(3, self.state_dim, dtype=torch.float64))
            except Exception as exc:  # the user's module: say what it was given
                raise ConfigError(
                    "net",
                    f"{type(module).__name__} fails on an input of shape (3, {self.state_dim}): "
                    f"{type(exc).__name__}: {exc}",
                ) from None
        if not torch.is_tensor(out) or out.shape[:1] != (3,) or out.ndim > 2:
            raise ConfigError(
                "net",
                f"{type(module).__name__} must map (..., {self.state_dim}) to (...) or (..., k); "
                f"(3, {self.state_dim}) gave {getattr(out, 'shape', type(out).__name__)}",
            )
        k = 1 if out.ndim == 1 else out.shape[1]
        if self.structure != "pd" and k != 1:
            raise ConfigError(
                "net",
                f"structure={self.structure} needs a scalar output, {type(module).__name__} gives {k} "
                "(use structure=pd for a feature map)",
            )

    def state_dict_of(self, params: torch.Tensor) -> dict[str, torch.Tensor]:
        """One follower's parameters ``θ_i (p,)`` as its module's parameter tensors (views), by name."""
        out, offset = {}, 0
        for name, shape, size in zip(self._names, self._shapes, self._sizes):
            out[name] = params[..., offset : offset + size].view(*params.shape[:-1], *shape)
            offset += size
        return out

    def follower_state_dicts(self, params: torch.Tensor) -> list[dict[str, torch.Tensor]]:
        """``θ (B, N, p)`` as one state dict per follower, each entry ``(B, *shape)`` (the shared buffers
        repeated in each): what a checkpoint stores."""
        buffers = {k: v.detach().cpu().clone() for k, v in self.net.named_buffers()}
        return [
            {**{k: v.clone() for k, v in self.state_dict_of(params[:, i]).items()}, **buffers}
            for i in range(params.shape[1])
        ]

    def flatten(self, module: nn.Module) -> torch.Tensor:
        """A module's parameters in this critic's order, ``(p,)``."""
        named = dict(module.named_parameters())
        return torch.cat(
            [named[name].detach().reshape(-1).to(torch.float64) for name in self._names]
        )

    def module(self, params: torch.Tensor) -> nn.Module:
        """A fresh module of the user's class holding ``θ_i (p,)`` (the learned follower's network)."""
        module = self.build(0)
        with torch.no_grad():
            for name, value in self.state_dict_of(params.detach().to(torch.float64)).items():
                module.get_parameter(name).copy_(value)
        for name, buffer in self.net.named_buffers():
            module.get_buffer(name).copy_(buffer)
        return module

    def initial_params(self, batch_size: int, num_agents: int) -> torch.Tensor:
        """``(B, N, p)``: follower ``i``'s seeded network, repeated over the batch."""
        per_agent = torch.stack(
            [self.flatten(self.net if i == 0 else self.build(i)) for i in range(num_agents)]
        )
        return per_agent.expand(batch_size, num_agents, self.num_params).clone()

    # -- one follower at one point ----------------------------------------------------------------------------
    def _f(self, theta: torch.Tensor, e: torch.Tensor) -> torch.Tensor:
        """``f(e; θ)`` for a stack of points ``e (r, n)``: ``(r, k)``, one call of the module."""
        out = functional_call(self.net, self.state_dict_of(theta), (e,))
        return out.reshape(e.shape[0], -1)

    def _value(self, theta: torch.Tensor, e: torch.Tensor) -> torch.Tensor:
        """``V̂(e; θ)`` for one point ``e (n,)`` (a 0-d tensor): the structure wrapper around ``f``, with
        ``f(e)`` and ``f(0)`` from one call on the stacked pair."""
        zero = torch.zeros_like(e)
        f_e, f_0 = self._f(theta, torch.stack((e, zero))).unbind(0)
        diff = f_e - f_0
        if self.structure == "shift":
            return diff[0]
        if self.structure == "pd":
            return (diff * diff).sum() + self.eps * (e * e).sum()
        slope = grad(lambda z: self._f(theta, z.unsqueeze(0))[0, 0])(
            zero
        )  # convex: f minus its tangent at 0
        return diff[0] - (slope * e).sum() + self.eps * (e * e).sum()

    # -- the contract: all (…) points at once ----------------------------------------------------------------
    def _batched(self, fn, error: torch.Tensor, params: torch.Tensor) -> torch.Tensor:
        lead = torch.broadcast_shapes(error.shape[:-1], params.shape[:-1])
        e = error.expand(*lead, error.shape[-1]).reshape(-1, error.shape[-1])
        theta = params.expand(*lead, params.shape[-1]).reshape(-1, params.shape[-1])
        out = vmap(fn)(theta, e)
        return out.reshape(tuple(lead) + tuple(out.shape[1:]))

    def value(self, error: torch.Tensor, params: torch.Tensor) -> torch.Tensor:
        """``V̂(E; θ)``: ``(..., n), (..., p) -> (...)``."""
        return self._batched(self._value, error, params)

    def grad(self, error: torch.Tensor, params: torch.Tensor) -> torch.Tensor:
        """``∇V̂(E; θ)`` (19) by :func:`torch.func.grad`: ``(..., n)``."""
        return self._batched(grad(self._value, argnums=1), error, params)
