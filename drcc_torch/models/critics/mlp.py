"""A neural critic: one small MLP ``φ_i`` per follower, its weights the integrator's parameters ``θ_i``.

Structures (``structure``):

- ``"mlp"``: scalar output, ``V̂(E) = φ(E) − φ(0)`` (so ``V̂(0) = 0``);
- ``"mlp_pd"``: ``output_dim`` outputs, ``V̂(E) = ‖φ(E) − φ(0)‖² + eps ‖E‖²``, positive definite for
  ``eps > 0`` (``V̂ ≥ eps ‖E‖²``).

``φ(E) = W_{L+1} s(W_L s(… s(W_1 E + b_1) …) + b_L)`` with hidden widths ``hidden`` and a smooth
activation ``s``. The output layer has no bias: it cancels in ``φ(E) − φ(0)`` and would only be a
parameter with a zero regressor. Flat layout of ``θ`` (one row per batch element and follower): for
``l = 1..L`` the weights ``W_l`` (``hidden[l] × fan_in``, row-major) then the bias ``b_l``, then
``W_{L+1}`` (``out × hidden[-1]``). ``p = Σ_l (h_l h_{l−1} + h_l) + out · h_L`` with ``h_0 = n``.

All ``(B, N)`` networks are evaluated at once: ``θ`` is unflattened into ``(..., out, in)`` weight
tensors and batched matmuls run over the leading axes. :meth:`MLPCritic.grad` is the input gradient
``∇_E V̂`` by the chain rule in closed form (forward pass, then back through the layers with ``s'``),
written with ordinary torch operations so that autograd can differentiate it w.r.t. ``θ`` — what the
learning law's autograd regressor ``∂(∇V̂ · Ė)/∂θ`` needs. This critic is not linear in its parameters:
use ``learning.regressor=autograd``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Sequence

import numpy as np
import torch

from drcc_torch.models.critics.base import Critic
from drcc_torch.errors import ConfigError
from drcc_torch.checks import integer, non_negative, one_of, positive

__all__ = ["MLPCritic", "ACTIVATIONS", "STRUCTURES"]

STRUCTURES = ("mlp", "mlp_pd")


def _tanh(z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    t = torch.tanh(z)
    return t, 1.0 - t * t


def _sigmoid(z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    s = torch.sigmoid(z)
    return s, s * (1.0 - s)


def _softplus(z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    # log(1 + e^z) without the linear cut-off of F.softplus, so that s' = sigmoid holds everywhere
    return torch.logaddexp(z, torch.zeros_like(z)), torch.sigmoid(z)


def _silu(z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    s = torch.sigmoid(z)
    return z * s, s * (1.0 + z * (1.0 - s))


#: name -> ``z ↦ (s(z), s'(z))``; all are smooth (C^∞), so ``∇V̂`` is differentiable in ``θ`` and ``E``.
ACTIVATIONS: dict[str, Callable[[torch.Tensor], tuple[torch.Tensor, torch.Tensor]]] = {
    "tanh": _tanh,
    "sigmoid": _sigmoid,
    "softplus": _softplus,
    "silu": _silu,
}


class MLPCritic(Critic):
    """Per-follower MLP critic (see the module docstring for the structures and the parameter layout).

    Args:
        state_dim: ``n``.
        hidden: hidden-layer widths, positive integers (``critic.hidden``); ``[]`` makes ``φ`` linear.
        activation: one of :data:`ACTIVATIONS` (``tanh``, ``sigmoid``, ``softplus``, ``silu``).
        structure: ``"mlp"`` or ``"mlp_pd"``.
        output_dim: width of ``φ``'s output for ``mlp_pd`` (``mlp`` always has one output).
        eps: the ``eps ‖E‖²`` term of ``mlp_pd`` (``≥ 0``; ``> 0`` for a positive-definite ``V̂``). It is
            also what the policy (21) falls back to where the saturating network is flat (states the run
            has not visited), so it should not exceed the true value's smallest curvature and should be
            large enough to stabilise the plant there: 0.25 learns VL2010's ``V*`` (0.1 diverges).
        init_scale: factor on the Glorot-uniform bound ``√(6 / (fan_in + fan_out))`` of every weight
            (biases start at zero).
        seed: follower ``i``'s initial network is drawn from a generator seeded by ``(seed, i)``: the same
            for every batch element and independent of the number of followers.
    """

    linear_in_params = False

    def __init__(
        self,
        state_dim: int,
        hidden: Sequence[int] = (16, 16),
        activation: str = "tanh",
        structure: str = "mlp",
        output_dim: int = 8,
        eps: float = 0.25,
        init_scale: float = 1.0,
        seed: int = 0,
    ) -> None:
        super().__init__()
        n = self.state_dim = integer("state_dim", state_dim, 1)
        if isinstance(hidden, numbers.Integral) and not isinstance(hidden, bool):
            hidden = [hidden]
        if isinstance(hidden, (str, bytes)) or not isinstance(hidden, Sequence):
            raise ConfigError("hidden", f"must be a list of positive integers, got {hidden!r}")
        self.hidden = tuple(integer("hidden", h, 1) for h in hidden)
        self.activation = one_of("activation", activation, tuple(sorted(ACTIVATIONS)))
        self._act = ACTIVATIONS[activation]
        self.structure = one_of("structure", structure, tuple(STRUCTURES))
        self.output_dim = 1 if structure == "mlp" else integer("output_dim", output_dim, 1)
        self.eps = non_negative("eps", eps)
        self.init_scale = positive("init_scale", init_scale)
        self.seed = integer("seed", seed, 0)

        # (offset, out, in, has_bias) of each layer in the flat vector
        widths = (n, *self.hidden, self.output_dim)
        layers, offset = [], 0
        for k in range(len(widths) - 1):
            fan_in, fan_out = widths[k], widths[k + 1]
            bias = k < len(widths) - 2
            layers.append((offset, fan_out, fan_in, bias))
            offset += fan_out * fan_in + (fan_out if bias else 0)
        self._layers = tuple(layers)
        self.num_params = offset

    def extra_repr(self) -> str:
        return (
            f"state_dim={self.state_dim}, hidden={list(self.hidden)}, activation={self.activation!r}, "
            f"structure={self.structure!r}, output_dim={self.output_dim}, num_params={self.num_params}"
        )

    # -- parameters -----------------------------------------------------------------------------------
    def _follower_init(self, agent: int) -> torch.Tensor:
        state = np.random.SeedSequence([self.seed, agent]).generate_state(2, dtype=np.uint32)
        gen = torch.Generator().manual_seed(int(state[0]) << 31 | int(state[1]) >> 1)
        chunks = []
        for _, fan_out, fan_in, bias in self._layers:
            bound = self.init_scale * math.sqrt(6.0 / (fan_in + fan_out))
            w = (
                2.0 * torch.rand(fan_out * fan_in, generator=gen, dtype=torch.float64) - 1.0
            ) * bound
            chunks.append(w)
            if bias:
                chunks.append(torch.zeros(fan_out, dtype=torch.float64))
        return torch.cat(chunks)

    def initial_params(self, batch_size: int, num_agents: int) -> torch.Tensor:
        """``(B, N, p)``: follower ``i``'s seeded network, repeated over the batch."""
        per_agent = torch.stack([self._follower_init(i) for i in range(num_agents)])
        return per_agent.expand(batch_size, num_agents, self.num_params).clone()

    def unflatten(self, params: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor | None]]:
        """``θ (..., p)`` -> ``[(W_l (..., out, in), b_l (..., out) or None), …]`` (views)."""
        out = []
        for offset, fan_out, fan_in, bias in self._layers:
            w = params[..., offset : offset + fan_out * fan_in].unflatten(-1, (fan_out, fan_in))
            end = offset + fan_out * fan_in
            b = params[..., end : end + fan_out] if bias else None
            out.append((w, b))
        return out

    # -- the network ----------------------------------------------------------------------------------
    @staticmethod
    def _matvec(w: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        """``W v`` for ``W (..., o, i)``, ``v (..., i)`` with broadcasting leading axes."""
        return (w @ v[..., None])[..., 0]

    @staticmethod
    def _vecmat(v: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
        """``Wᵀ v`` for ``W (..., o, i)``, ``v (..., o)``."""
        return (v[..., None, :] @ w)[..., 0, :]

    def _forward(
        self, error: torch.Tensor | None, layers
    ) -> tuple[torch.Tensor, list[torch.Tensor]]:
        """``φ(E)`` and each hidden layer's ``s'(z_l)``; ``error=None`` evaluates ``φ(0)``."""
        h = error
        slopes = []
        for w, b in layers[:-1]:
            z = b if h is None else self._matvec(w, h) + b  # at E = 0 the first layer is its bias
            h, ds = self._act(z)
            slopes.append(ds)
        w_out = layers[-1][0]
        if h is None:  # no hidden layer and E = 0
            return torch.zeros(w_out.shape[:-1], dtype=w_out.dtype, device=w_out.device), slopes
        return self._matvec(w_out, h), slopes

    def _backward(
        self, cotangent: torch.Tensor, layers, slopes: list[torch.Tensor]
    ) -> torch.Tensor:
        """``J_φ(E)ᵀ c`` for an output-space cotangent ``c (..., out)``."""
        delta = self._vecmat(cotangent, layers[-1][0])
        for (w, _), ds in zip(reversed(layers[:-1]), reversed(slopes)):
            delta = self._vecmat(delta * ds, w)
        return delta

    def _shifted(self, error: torch.Tensor, params: torch.Tensor):
        layers = self.unflatten(params)
        phi, slopes = self._forward(error, layers)
        phi0, _ = self._forward(None, layers)
        return phi - phi0, layers, slopes

    # -- the contract ---------------------------------------------------------------------------------
    def value(self, error: torch.Tensor, params: torch.Tensor) -> torch.Tensor:
        diff, _, _ = self._shifted(error, params)
        if self.structure == "mlp":
            return diff[..., 0]
        return (diff * diff).sum(-1) + self.eps * (error * error).sum(-1)

    def grad(self, error: torch.Tensor, params: torch.Tensor) -> torch.Tensor:
        if self.structure == "mlp":
            layers = self.unflatten(params)
            _, slopes = self._forward(error, layers)
            w_out = layers[-1][0]
            return self._backward(
                torch.ones(w_out.shape[:-1], dtype=w_out.dtype, device=w_out.device), layers, slopes
            )
        diff, layers, slopes = self._shifted(error, params)
        return 2.0 * self._backward(diff, layers, slopes) + (2.0 * self.eps) * error
