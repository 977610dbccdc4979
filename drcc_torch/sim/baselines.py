"""Baselines beside a learned result: the same scenarios run with controllers that need no learning, so that
every run shows whether learning beat what the model already gives (:func:`run_baselines`).

- ``zld``: the distributed Riccati protocol of Zhang, Lewis & Das (IEEE TAC 2011), ``u_i = −c K E_i`` with the
  common gain ``K = R⁻¹BᵀP`` of the linearised follower's CARE ``AᵀP + PA + Q − PBR⁻¹BᵀP = 0`` and their
  coupling gain ``c = 1 / (2 min Re λ(L + G))`` (their sufficient condition for identical linear followers);
- ``care``: each follower's own CARE gain of its linearised error dynamics ``Ė_i = A E_i + (d_i + g_i) B u_i``
  (the neighbours' inputs left out), the quadratic critic ``V_i = E_iᵀ P_i E_i`` frozen;
- ``learned_mean``: the run's own critic frozen at the learned weights' mean over the last leader period
  (:attr:`~drcc_torch.models.leaders.Leader.period`; the last tenth of the run for a leader without one);
- the frozen initial critic is the run's ablation (``Rollout.frozen``, ``metrics_frozen``).

The linearisation is the system's at ``x = 0`` (``A = ∂F/∂x``, ``B = G(0)``), with the cost's ``Q`` and
``R_self``: a model-based design that uses no more than the extrapolation law does. Each baseline is a frozen
quadratic critic (the gains above written as weights of (21): the plant then receives what the protocol
prescribes, times the run's ``cost.coupling_gain``, plus the formulation's feedforward where it has one), run
through the same field, integrator and settings as the learned run, from the same initial states.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import torch

from drcc_torch.models.critics import QuadraticCritic
from drcc_torch.sim.experiment import Experiment, evaluates
from drcc_torch.sim.rollout import Rollout

__all__ = [
    "NAMES",
    "linearisation",
    "linearisations",
    "zld_coupling",
    "care_gains",
    "zld_gain",
    "learned_mean",
    "network_growth",
    "network_threshold",
    "run_baselines",
    "frozen_side_by_side",
]

#: the baselines :func:`run_baselines` knows, in the order they are reported
NAMES = ("zld", "care", "learned_mean")


def linearisations(
    experiment: Experiment, at: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of every batch element's followers at the state ``at`` ``(n,)`` (default ``x = 0``):
    ``A = ∂F/∂x`` ``(B, N, n, n)``, ``B = G(at)`` ``(B, N, n, m)`` (per element, where a batched sweep's system
    constants differ between elements)."""
    system = experiment.field.system
    batch, N, n = experiment.x_init.shape
    x = torch.zeros(batch, N, n, dtype=torch.float64)
    if at is not None:
        x = x + torch.as_tensor(at, dtype=torch.float64)
    x.requires_grad_(True)
    with torch.enable_grad():
        F = system.drift(x)
        rows = [
            torch.autograd.grad(F[..., r].sum(), x, retain_graph=r < n - 1)[0] for r in range(n)
        ]
    A = torch.stack(rows, -2).detach()
    B = system.input_matrix(x.detach()).detach()
    return A.numpy(), B.numpy()


def linearisation(
    experiment: Experiment, at: np.ndarray | None = None, element: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Batch element ``element``'s ``(A, B)`` of :func:`linearisations`: ``(N, n, n)``, ``(N, n, m)``."""
    A, B = linearisations(experiment, at)
    return A[element], B[element]


def _cost(experiment: Experiment, element: int) -> tuple[np.ndarray, np.ndarray, float]:
    """``(Q, R_self, c)`` of batch element ``element`` (a batched sweep's per-element constants are ``(…, B)``)."""
    cost = experiment.field.cost

    def of(v: object, dims: int) -> np.ndarray:
        arr = np.asarray(v.detach().cpu() if torch.is_tensor(v) else v, dtype=float)
        return arr[..., element] if arr.ndim > dims else arr

    return of(cost.Q, 2), of(cost.R_self, 2), float(of(cost.coupling_gain, 0))


def _weights(P: np.ndarray, critic: QuadraticCritic) -> torch.Tensor:
    """The quadratic critic's weights with ``V = Eᵀ P E`` (``P (..., n, n)``, symmetrised first)."""
    return critic.weights_of(torch.as_tensor(0.5 * (P + np.swapaxes(P, -1, -2))))


def _lc(experiment: Experiment) -> np.ndarray:
    topology = experiment.field.topology
    return topology.degree_np + topology.pinning_np


def _care(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, known: dict) -> np.ndarray:
    """scipy's CARE solution, each distinct problem solved once (``known``: the solutions so far)."""
    import scipy.linalg  # here: a run that reports no baseline does not pay for importing scipy

    key = (A.tobytes(), B.tobytes(), Q.tobytes(), R.tobytes())
    if key not in known:
        known[key] = scipy.linalg.solve_continuous_are(A, B, Q, R)
    return known[key]


def care_gains(
    experiment: Experiment, at: np.ndarray | None = None, element: int = 0
) -> np.ndarray:
    """Each follower's ``P_i`` ``(N, n, n)`` of the CARE with ``A``, ``(d_i + g_i) B``, ``Q``, ``R_self``
    (linearised at ``at``, default ``x = 0``; batch element ``element``'s constants)."""
    return _care_gains(experiment, linearisation(experiment, at, element), element, {})


def _care_gains(experiment: Experiment, AB: tuple, element: int, known: dict) -> np.ndarray:
    (A, B), (Q, R, _) = AB, _cost(experiment, element)
    return np.stack([_care(A[i], lc * B[i], Q, R, known) for i, lc in enumerate(_lc(experiment))])


def zld_coupling(experiment: Experiment) -> float:
    """Zhang, Lewis & Das's coupling gain ``c = 1 / (2 min Re λ(L + G))``: sufficient for identical linear
    followers with the common CARE gain."""
    topology = experiment.field.topology
    lam = np.linalg.eigvals(topology.laplacian_np + np.diag(topology.pinning_np))
    return float(0.5 / lam.real.min())


def zld_gain(experiment: Experiment, element: int = 0) -> tuple[np.ndarray, float]:
    """``(P, c)`` of the Zhang–Lewis–Das protocol: the common CARE solution with ``A``, ``B``, ``Q``, ``R_self``
    (follower 1's linearisation, batch element ``element``'s constants) and :func:`zld_coupling`."""
    A, B = linearisation(experiment, None, element)
    Q, R, _ = _cost(experiment, element)
    return _care(A[0], B[0], Q, R, {}), zld_coupling(experiment)


def network_growth(experiment: Experiment, c: float, at: np.ndarray | None = None) -> float:
    """The largest real part of the eigenvalues of the followers' network linearised at ``at`` (every follower
    and the leader there, frozen time), each follower with its own CARE gain (:func:`care_gains`), the plant
    receiving ``c`` times it: ``δ̇ = (I⊗A − c·blkdiag((d_i + g_i) B K_i)·((L + G)⊗I)) δ``, ``K_i = R⁻¹BᵀP_i``.
    Negative: the linearisation is stable at that gain. Batch element 0's constants."""
    import scipy.linalg

    A, B = linearisation(experiment, at)
    P = care_gains(experiment, at)
    _, R, _ = _cost(experiment, 0)
    topology = experiment.field.topology
    H = topology.laplacian_np + np.diag(topology.pinning_np)
    lc, N, n = _lc(experiment), *experiment.x_init.shape[1:]
    gains = scipy.linalg.block_diag(
        *[lc[i] * B[i] @ np.linalg.solve(R, B[i].T @ P[i]) for i in range(N)]
    )
    M = scipy.linalg.block_diag(*A) - c * gains @ np.kron(H, np.eye(n))
    return float(np.linalg.eigvals(M).real.max())


def network_threshold(
    experiment: Experiment, at: np.ndarray | None = None, top: float = 10.0, tol: float = 1e-4
) -> float:
    """The smallest coupling gain ``c ≤ top`` from which :func:`network_growth` stays negative on a grid of
    ``c`` (then refined by bisection to ``tol``); ``0`` where it is stable at every gain of the grid (from
    ``1e-3``), ``inf`` where at none. A frozen-time bound of one linearisation: it says where the linearised
    network is stable, not that the nonlinear one is."""
    grid = np.geomspace(1e-3, top, 200)
    stable = np.array([network_growth(experiment, c, at) < 0 for c in grid])
    if not stable[-1]:
        return math.inf
    first = len(grid) - int(np.argmin(stable[::-1])) if not stable.all() else 0
    if first == 0:
        return 0.0
    lo, hi = float(grid[first - 1]), float(grid[first])
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if network_growth(experiment, mid, at) < 0 else (mid, hi)
    return hi


def learned_mean(
    experiment: Experiment, rollout: Rollout, earlier: dict | None = None
) -> tuple[torch.Tensor, float]:
    """The learned weights' mean over the last leader period of ``rollout`` (its recorded points from
    ``t_end − period`` on), ``(B, N, p)``, and the window's length. ``earlier``: the recorded points (``t``,
    ``params``) of the run that ``rollout`` continues (``resume=``), those before its first point taken with
    it, so that a continued run's mean is the uninterrupted run's."""
    t, params = rollout.t, rollout.params
    if earlier is not None:
        t0 = float(t[0])
        keep = np.asarray(earlier["t"]) < t0 - 1e-9 * max(1.0, abs(t0))
        t = torch.cat([torch.as_tensor(np.asarray(earlier["t"])[keep]).to(t), t])
        params = torch.cat(
            [torch.as_tensor(np.asarray(earlier["params"])[keep]).to(params), params]
        )
    period = getattr(experiment.field.leader, "period", None)
    span = float(t[-1] - t[0])
    window = min(span, period if period else 0.1 * span)
    recent = t >= t[-1] - window - 1e-9
    return params[recent].mean(0), window


def _quadratic(experiment: Experiment) -> Experiment:
    critic = experiment.field.critic
    if isinstance(critic, QuadraticCritic):
        return experiment
    quadratic = QuadraticCritic(experiment.x_init.shape[-1])
    B, N = experiment.x_init.shape[:2]
    return experiment.replace(
        critic=quadratic,
        params_init=torch.zeros(B, N, quadratic.num_params, dtype=experiment.params_init.dtype),
    )


def frozen_side_by_side(experiment: Experiment, params: list[torch.Tensor]) -> list[Rollout]:
    """``experiment`` run once with its critic frozen at each of ``params`` (``(B, N, p)`` each): the copies side
    by side in one batch (the components' per-element constants repeated), split back into one rollout per
    copy; one run per copy where a component's constants do not stretch to the longer batch."""
    frozen = experiment.frozen()
    k, B = len(params), experiment.batch_size
    field_ = frozen.field.tiled(k)
    together = frozen.replace(
        x_init=frozen.x_init.repeat(k, 1, 1),
        params_init=torch.cat([p.to(frozen.params_init) for p in params]),
    )
    together = dataclasses.replace(together, field=field_)
    if k == 1 or not evaluates(field_, together.start_state(), together.settings.dt):
        return [experiment.frozen(p).run() for p in params]
    rollout = together.run()
    return [rollout.select(slice(j * B, (j + 1) * B)) for j in range(k)]


def run_baselines(
    experiment: Experiment,
    rollout: Rollout,
    names: tuple[str, ...] = NAMES,
    earlier: dict | None = None,
) -> dict[str, Rollout]:
    """The baselines ``names`` (of :data:`NAMES`) on ``experiment``'s scenarios, each a frozen run from its
    initial states to its end, by name (the quadratic ones in one batch, and ``learned_mean`` with them where
    the run's critic is quadratic). ``rollout``: the learned run (its weights give ``learned_mean``);
    ``earlier``: the trajectory of the run it continues (:func:`learned_mean`)."""
    unknown = [name for name in names if name not in NAMES]
    if unknown:
        raise ValueError(f"unknown baseline {unknown[0]!r}; known: {', '.join(NAMES)}")
    batch, N = experiment.x_init.shape[:2]
    quad = _quadratic(experiment)
    critic = quad.field.critic
    lc, known = _lc(experiment), {}
    AB = linearisations(experiment)
    per_element: dict[str, list[np.ndarray]] = {k: [] for k in ("zld", "care") if k in names}
    for b in range(batch):  # each element's own constants (a batched sweep's may differ)
        A, B = AB[0][b], AB[1][b]
        Q, R, c = _cost(experiment, b)
        if "zld" in names:
            # u_i = −c_zld K E_i as (21)'s −c (d_i + g_i) R⁻¹ Bᵀ P_i E_i: P_i = c_zld P / (c (d_i + g_i))
            P, c_zld = _care(A[0], B[0], Q, R, known), zld_coupling(experiment)
            per_element["zld"].append(np.stack([c_zld * P / (c * lc[i]) for i in range(N)]))
        if "care" in names:
            per_element["care"].append(_care_gains(experiment, (A, B), b, known))
    weights = {k: _weights(np.stack(v), critic) for k, v in per_element.items()}
    weights = {k: w.expand_as(quad.params_init).clone() for k, w in weights.items()}
    own = {}
    if "learned_mean" in names:
        own["learned_mean"] = learned_mean(experiment, rollout, earlier)[0]
    if quad is experiment:  # one critic for all: one batch
        weights, own = {**weights, **own}, {}
    out = dict(zip(weights, frozen_side_by_side(quad, list(weights.values())))) if weights else {}
    if own:
        out.update(zip(own, frozen_side_by_side(experiment, list(own.values()))))
    return {name: out[name] for name in names}
