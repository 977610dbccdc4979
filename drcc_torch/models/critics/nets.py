"""Plain ``nn.Module`` networks for :class:`~drcc_torch.models.critics.module.ModuleCritic` (``critic=module``,
``critic=icnn``): nothing here knows about followers, batches or the learning law, as a user's own module."""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import nn

from drcc_torch.errors import ConfigError

__all__ = ["MLP", "ICNN", "ACTIVATIONS"]

#: smooth activations (``∇V̂`` must be differentiable in the parameters)
ACTIVATIONS = {
    "tanh": torch.tanh,
    "softplus": lambda z: torch.logaddexp(z, torch.zeros_like(z)),
    "silu": F.silu,
    "sigmoid": torch.sigmoid,
}  # softplus without F.softplus's linear cut-off (smooth everywhere)


def _widths(hidden: Sequence[int] | int, key: str = "hidden") -> tuple[int, ...]:
    if isinstance(hidden, numbers.Integral) and not isinstance(hidden, bool):
        hidden = [hidden]
    if isinstance(hidden, (str, bytes)) or not isinstance(hidden, Sequence):
        raise ConfigError(key, f"must be a list of positive integers, got {hidden!r}")
    out = []
    for h in hidden:
        if isinstance(h, bool) or not isinstance(h, numbers.Integral) or int(h) < 1:
            raise ConfigError(key, f"must be a list of positive integers, got {list(hidden)!r}")
        out.append(int(h))
    return tuple(out)


class MLP(nn.Module):
    """``E (..., n) -> (..., out_features)``: linear layers with a smooth activation between them.

    Args:
        state_dim: ``n``; hidden: the hidden widths; out_features: the output width (1 for ``shift``, the
            feature count for ``pd``); activation: one of :data:`ACTIVATIONS`.
        output_bias: whether the last layer has a bias (it cancels in ``f(E) − f(0)``).
        init_scale: ``None``: torch's default initialisation of ``nn.Linear``; a number: every weight uniform in
            ``±init_scale·√(6 / (fan_in + fan_out))`` (Glorot) drawn layer by layer, biases zero — with
            ``output_bias=False`` the parameters ``critic=mlp_pd`` starts from for the same seed.
    """

    def __init__(
        self,
        state_dim: int,
        hidden: Sequence[int] = (16, 16),
        out_features: int = 8,
        activation: str = "tanh",
        output_bias: bool = True,
        init_scale: float | None = None,
    ) -> None:
        super().__init__()
        if activation not in ACTIVATIONS:
            raise ConfigError(
                "activation", f"must be one of {sorted(ACTIVATIONS)}, got {activation!r}"
            )
        (out,) = _widths([out_features], "out_features")
        widths = (int(state_dim), *_widths(hidden), out)
        last = len(widths) - 2
        # built without drawing (skip_init), in float64, then initialised layer by layer in reset_parameters
        self.layers = nn.ModuleList(
            nn.utils.skip_init(
                nn.Linear, a, b, bias=k < last or bool(output_bias), dtype=torch.float64
            )
            for k, (a, b) in enumerate(zip(widths[:-1], widths[1:]))
        )
        self.activation = ACTIVATIONS[activation]
        if init_scale is not None and not (
            isinstance(init_scale, numbers.Real) and 0 < float(init_scale) < math.inf
        ):
            raise ConfigError(
                "init_scale", f"must be null or a positive number, got {init_scale!r}"
            )
        self.init_scale = None if init_scale is None else float(init_scale)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        for layer in self.layers:
            if self.init_scale is None:
                layer.reset_parameters()
                continue
            fan_out, fan_in = layer.weight.shape
            bound = self.init_scale * math.sqrt(6.0 / (fan_in + fan_out))
            with torch.no_grad():
                draw = torch.rand(fan_out * fan_in, dtype=torch.float64)
                layer.weight.copy_(((2.0 * draw - 1.0) * bound).view(fan_out, fan_in))
                if layer.bias is not None:
                    layer.bias.zero_()

    def forward(self, e: torch.Tensor) -> torch.Tensor:
        h = e
        for layer in self.layers[:-1]:
            h = self.activation(layer(h))
        return self.layers[-1](h)


class ICNN(nn.Module):
    """An input-convex network (Amos, Xu & Kolter, ICML 2017): ``f(E)`` convex in ``E``.

    ``z_1 = s(W_0 E + b_0)``, ``z_{k+1} = s(U_k z_k + W_k E + b_k)``, ``f = u_Lᵀ z_L + w_Lᵀ E`` with ``s`` the
    softplus (convex, non-decreasing) and the weights ``U_k``, ``u_L`` on the hidden path non-negative — held as
    ``softplus`` of free parameters, so that ``f`` stays smooth in them. Under ``structure=convex``,
    ``V̂ = f(E) − f(0) − ∇f(0)ᵀE + ε‖E‖²`` is convex and positive definite for any parameters.

    Args:
        state_dim: ``n``; hidden: the hidden widths (at least one layer).
    """

    def __init__(self, state_dim: int, hidden: Sequence[int] = (16, 16)) -> None:
        super().__init__()
        widths = _widths(hidden)
        if not widths:
            raise ConfigError("hidden", "an ICNN needs at least one hidden layer")
        n = int(state_dim)
        self.inputs = nn.ModuleList(nn.Linear(n, h) for h in widths)  # W_k E + b_k
        # the non-negative path z_k -> z_{k+1} -> output, as softplus(raw); raw starts around
        # log(e^{1/√h} − 1), each weight about 1/√h (at 1/h, the mean of the inputs, the curvature and the
        # regressor start so small that VL2010's V* is still 61 % off after 10 s, against 3 %)
        self.raw = nn.ParameterList(
            nn.Parameter(torch.empty(b, a)) for a, b in zip(widths, (*widths[1:], 1))
        )
        self.skip = nn.Linear(n, 1, bias=False)  # w_Lᵀ E
        self.reset_parameters()

    def reset_parameters(self) -> None:
        for layer in self.inputs:
            layer.reset_parameters()
        for raw in self.raw:
            fan_in = raw.shape[1]
            centre = math.log(math.expm1(1.0 / math.sqrt(fan_in)))
            with torch.no_grad():
                raw.uniform_(centre - 0.5, centre + 0.5)
        self.skip.reset_parameters()

    def forward(self, e: torch.Tensor) -> torch.Tensor:
        z = F.softplus(self.inputs[0](e))
        for layer, raw in zip(self.inputs[1:], self.raw[:-1]):
            z = F.softplus(F.linear(z, F.softplus(raw)) + layer(e))
        return F.linear(z, F.softplus(self.raw[-1])) + self.skip(e)
