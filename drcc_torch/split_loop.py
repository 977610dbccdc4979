"""The compiled fast path: the closed-loop field and a step in the component layout (drcc_torch.parts).

:class:`SplitField` evaluates the same equations as :class:`~drcc_torch.dynamics.ClosedLoop` — the error
(3), the policy (21), the residual (22) with ``Γ_i``, the analytic regressor and the learning law (23), the
real plant (1) — on states held as components of shape ``(N, B)``, through the components' ``*_parts``
methods. ``sim.compile`` runs its steps this way wherever it applies (a linear-in-parameter critic with
the analytic regressor, a continuous learning law, at most ``matrices.SMALL`` states, inputs and weights):
the generated code then loops over the batch in SIMD vectors instead of over the short state axis.
tests/test_split_loop.py checks it against the eager ``(B, N, n)`` field, tests/test_hot_path.py compiled.
"""

from __future__ import annotations

import torch

from drcc_torch.dynamics import ClosedLoop, Signals
from drcc_torch.matrices import SMALL
from drcc_torch.parts import Parts, full, join, lin, per_agent, quad, split, total
from drcc_torch.uncertainty import gamma

__all__ = ["SplitField"]

State = tuple[torch.Tensor, ...]


class SplitField:
    """``f(t, y)`` of :class:`~drcc_torch.dynamics.ClosedLoop` on ``y = (x_1..x_n, θ_1..θ_p, z, q_1, q_2)``.

    Every ``x_k``, ``θ_k`` and ``q_k`` is ``(N, B)``; ``z`` is the leader's own state ``(B, k)``. The cost
    matrices become numbers of the compiled code (a graph per cost, as for ``sim.dt``).
    """

    def __init__(self, field: ClosedLoop) -> None:
        self.field = field
        self.n, self.m, self.p = field.state_dim, field.input_dim, field.critic.num_params
        self.Q, self.R, self.R_nb, self.R_inv = field.cost_numbers
        self.lc, self.pinning = field.lc[:, None], field.pinning[:, None]
        self.num_neighbors, self.input_bound = field.num_neighbors[:, None], per_agent(field.input_bound)

    @staticmethod
    def applies(field: ClosedLoop) -> bool:
        """Whether ``field`` can run in the component layout."""
        return (
            field.regressor_mode == "analytic"
            and not field.learning.discrete
            and max(field.state_dim, field.input_dim, field.critic.num_params) <= SMALL
        )

    # -- layout ---------------------------------------------------------------------------------------
    def split(self, y: State) -> State:
        """``(x, θ, z, q)`` of the ``(B, N, n)`` layout into components (each its own contiguous tensor)."""
        x, params, z, q = y
        own = (*split(x), *split(params), z, *split(q))
        return tuple(v.clone(memory_format=torch.contiguous_format) for v in own)

    def join(self, y: State) -> State:
        """The inverse of :meth:`split`."""
        n, p = self.n, self.p
        return join(y[:n]), join(y[n:n + p]), y[n + p], join(y[n + p + 1:])

    def batch_axes(self) -> tuple[int, ...]:
        """The batch axis of each tensor of ``y``: last for the components, first for ``z``."""
        return (1,) * (self.n + self.p) + (0,) + (1, 1)

    def states(self, y: State) -> tuple[Parts, Parts]:
        """The components of ``x`` and of ``θ`` in ``y``."""
        return y[:self.n], y[self.n:self.n + self.p]

    # -- the vector field -----------------------------------------------------------------------------
    def __call__(self, t: torch.Tensor, y: State) -> tuple[State, tuple]:
        f = self.field
        x, params = self.states(y)
        z = y[self.n + self.p]
        lc, pin, mix = self.lc, self.pinning, f.mix.rows
        x0, x0_rate, z_rate = f.leader.evaluate(t, z)
        x0, x0_rate = x0.unbind(-1), x0_rate.unbind(-1)  # (B,) each
        error = tuple(lc * xk - mix(xk) - pin * x0k for xk, x0k in zip(x, x0))  # (3)
        F = f.system.drift_parts(x)
        G = f.system.input_matrix_parts(x)
        pi = f.uncertainty.forward_parts(x)
        bound = f.uncertainty.bound_parts(x)

        grad_v = f.critic.grad_parts(error, params)
        gtv = lin(list(zip(*G)), grad_v)  # G_iᵀ ∇V̂_i
        u = tuple(full(-0.5 * lc * c, x[0]) for c in lin(self.R_inv, gtv))  # (21)
        own = tuple(Fk + Gu for Fk, Gu in zip(F, lin(G, u)))  # nominal (5); the neighbours' u equal ours here
        error_rate = tuple(lc * ok - mix(full(ok, x[0])) - pin * rk for ok, rk in zip(own, x0_rate))  # (6)
        residual = (
            quad(error, self.Q) + quad(u, self.R) + f.mix_mask.rows(full(quad(u, self.R_nb), x[0]))
            + total([g * r for g, r in zip(grad_v, error_rate)])
        )  # (22)
        if f.learning.include_gamma:
            residual = residual + gamma(bound**2, self.input_bound, lc, f.mix_sq.rows, self.num_neighbors)
        if f.frozen:
            params_rate = tuple(torch.zeros_like(w) for w in params)
        else:
            regressor = f.critic.feature_jvp_parts(error, error_rate)
            params_rate = tuple(full(r, x[0]) for r in f.learning.param_rate_parts(residual, regressor))  # (23)

        probe = f.excitation.value(t)
        x_rate = tuple(full(Fk + Gv, x[0]) for Fk, Gv in zip(F, lin(G, [uj + probe + pj for uj, pj in zip(u, pi)])))
        q_rate = (torch.sqrt(total([e * e for e in error])), full(total([uj * uj for uj in u]), x[0]))
        uncertainty = torch.sqrt(full(total([pj * pj for pj in pi]), x[0]))
        aux = (x0, error, u, residual, uncertainty, full(bound, x[0]))
        return (*x_rate, *params_rate, z_rate, *q_rate), aux

    @staticmethod
    def signals(aux: tuple) -> Signals:
        """The recorder's :class:`~drcc_torch.dynamics.Signals` from an evaluation's ``aux``."""
        x0, error, u, residual, uncertainty, bound = aux
        return Signals(torch.stack(x0, -1), join(error), join(u), residual.T, uncertainty.T, bound.T)
