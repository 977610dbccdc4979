"""The online learning run: plant and critics advanced together, recorded, measured (DESIGN §3, §6).

``simulate`` integrates the joint state with one fixed-step scheme, records the trajectory every
``log_every`` steps into preallocated buffers, accumulates the metrics of DESIGN §6, and freezes any
batch element whose state becomes non-finite or exceeds ``divergence_bound`` (flagging it) instead of
stopping the batch.
"""

from __future__ import annotations

import functools
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import torch

from drcc_torch.errors import ConfigError
from drcc_torch.models.layout import dot, flip
from drcc_torch.models.learning import LearningLaw
from drcc_torch.sim.engine.autocompile import Cost, choose, count_cost
from drcc_torch.sim.engine.base import Stopped
from drcc_torch.sim.diagnostics import Diagnostics
from drcc_torch.sim.field import ClosedLoop, Signals, tracking_error
from drcc_torch.sim.integrators import Integrator
from drcc_torch.sim.engine.packaged import Packaged
from drcc_torch.sim.recorder import TRAJECTORY_KEYS, Recorder
from drcc_torch.sim.state import RunState, take
from drcc_torch.sim.stepper import Stepper

__all__ = [
    "Control",
    "Rollout",
    "SimSettings",
    "simulate",
    "segment_rows",
    "segment_package",
    "TRAJECTORY_KEYS",
    "SEGMENT",
    "SEGMENT_S",
    "SEGMENT_BYTES",
]

log = logging.getLogger("drcc_torch.sim")


#: a compiled run's recorded points per compiled call at most: each call writes its points into the recorder's
#: buffers and the diagnostics' sums in place, and ``on_log`` and ``control`` see them after the call, so a call
#: spans at most about SEGMENT_S seconds (measured per call) and SEGMENT_BYTES of recorded rows
SEGMENT, SEGMENT_S, SEGMENT_BYTES = 50, 0.5, 64 << 20


def segment_rows(batch: int, agents: int, dims: tuple[int, int, int], element_size: int) -> int:
    """How many recorded points one compiled call may write: :data:`SEGMENT`, fewer where their rows would take
    more than :data:`SEGMENT_BYTES` (``dims``: ``(n, m, p)``, the rows of :class:`~drcc_torch.sim.recorder.Recorder`)."""
    n, m, p = dims
    row = element_size * batch * (n + agents * (2 * n + m + p + 3))
    return max(1, min(SEGMENT, SEGMENT_BYTES // max(row, 1)))


def segment_package(
    field_: ClosedLoop, start: RunState, integrator: Integrator, settings: "SimSettings"
) -> Packaged:
    """The package a compiled run from ``start`` (public layout) runs its segments with; its ``on_disk`` says
    whether it is built (``sim.compile=auto``'s warm cache). Made from small buffers of the run's shapes."""
    x, p = start.y[0], start.y[1].shape[-1]
    (B, N), dims = x.shape[:2], (field_.state_dim, field_.input_dim, p)
    rows = segment_rows(B, N, dims, x.element_size())
    window = Recorder(0, (B, N), dims, x, spare=rows).window(rows)
    diagnose = Diagnostics(field_, (B, N), p, x)
    stepper = Stepper(
        field_,
        integrator,
        settings.dt,
        settings.divergence_bound,
        settings.settle_time,
        slice_bytes=settings.slice_bytes,
    )
    every = settings.log_every
    return stepper.package(
        start.internal(), 1, every, every, True, window, (diagnose.gram, diagnose.min_eig)
    )


@dataclass
class SimSettings:
    """Plain run settings (the ``sim`` and ``metrics`` config groups), as the builder made them from the
    checked :mod:`drcc_torch.workflow.settings` (not checked again here)."""

    t_final: float = 20.0
    dt: float = 5e-3
    log_every: int = 10
    divergence_bound: float = 1e6
    settle_time: float = 10.0
    compile: bool | str = (
        False  # or "auto": :mod:`drcc_torch.sim.engine.autocompile` decides per run
    )
    frozen_ablation: bool = False  # also run every element with its critic frozen (Experiment.run)
    #: after a run that learns, the same scenarios under these controllers (:mod:`drcc_torch.sim.baselines`)
    baselines: tuple[str, ...] = ()
    #: a compiled CPU batch's slices (:mod:`drcc_torch.sim.engine.slices`): at most this many bytes of loop state each;
    #: "auto": :data:`~drcc_torch.sim.engine.slices.SLICE_BYTES`; None: the whole batch in one call
    slice_bytes: int | str | None = "auto"
    #: an eager run replays its step from a trace (:mod:`drcc_torch.sim.engine.traced`); False: every step from Python
    trace: bool = True

    @property
    def num_steps(self) -> int:
        return max(1, int(round(self.t_final / self.dt)))


#: the gain diagnostics (:func:`gain_metrics`) are computed where ``p³·N·B`` stays below this (a few seconds)
GAIN_METRICS_MAX = 1 << 32


def gain_metrics(law: LearningLaw, state: tuple[torch.Tensor, ...]) -> dict[str, torch.Tensor]:
    """:meth:`LearningLaw.gain_metrics <drcc_torch.models.learning.LearningLaw.gain_metrics>` of the law's state at
    the end of a run (public ``(B, N)``: ``gain_min_eig``, ``gain_asymmetry`` for a gain); none above
    :data:`GAIN_METRICS_MAX`."""
    if not state:
        return {}
    factor = state[0]
    B, N, p = factor.shape[:3]
    return law.gain_metrics(state) if p**3 * N * B <= GAIN_METRICS_MAX else {}


def _ordinary(v: object) -> object:
    """A tensor made under ``torch.inference_mode`` copied to an ordinary one (which takes in-place updates and
    autograd afterwards); anything else as it is. Call it outside inference mode."""
    return v.clone() if torch.is_tensor(v) and v.is_inference() else v


@dataclass
class Rollout:
    """The result of one run. Trajectory tensors have the time axis first: ``(T, B, ...)``."""

    t: torch.Tensor
    x: torch.Tensor
    x0: torch.Tensor
    error: torch.Tensor
    u: torch.Tensor
    params: torch.Tensor
    residual: torch.Tensor
    #: ‖Π_i(x_i)‖ (with a relative bound ‖Π_i(x_i) − Π_i(x0)‖): what ``bound`` bounds
    uncertainty: torch.Tensor
    bound: torch.Tensor  # Π̄_i, the uncertainty's bound (Assumption 1; Uncertainty.bound_at)
    final: RunState
    metrics: dict[str, torch.Tensor]
    stats: dict[str, float] = field(default_factory=dict)
    frozen: "Rollout | None" = (
        None  # the same scenarios with the critics frozen at their initial parameters
    )
    history: dict[str, torch.Tensor] = field(
        default_factory=dict
    )  # what a continued run needs besides `final`
    #: the same scenarios under controllers that need no learning, by name (:mod:`drcc_torch.sim.baselines`)
    baselines: dict[str, "Rollout"] = field(default_factory=dict)

    @property
    def metrics_frozen(self) -> dict[str, torch.Tensor] | None:
        """The frozen-critic ablation's metrics (``sim.frozen_ablation``), else ``None``."""
        return None if self.frozen is None else self.frozen.metrics

    def select(self, index: slice) -> "Rollout":
        """The batch elements ``index`` (a slice of the batch axis) of this run, its frozen ablation's with them."""
        traj = {k: (v if k == "t" else v[:, index]) for k, v in self.trajectory().items()}
        return Rollout(
            **traj,
            final=take(self.final, index),
            metrics=take(self.metrics, index),
            stats=dict(self.stats),
            frozen=None if self.frozen is None else self.frozen.select(index),
            history=take(self.history, index),
            baselines={k: v.select(index) for k, v in self.baselines.items()},
        )

    def split(self, batch: int) -> "Rollout":
        """A run of ``2·batch`` elements whose second half ran frozen, as the first half with ``frozen`` set."""
        learned = self.select(slice(0, batch))
        learned.frozen = self.select(slice(batch, 2 * batch))
        return learned

    @property
    def final_state(self) -> torch.Tensor:
        return self.final.y[0]

    @property
    def final_params(self) -> torch.Tensor:
        return self.final.y[1]

    @property
    def diverged(self) -> torch.Tensor:
        return ~self.final.active

    @property
    def diverged_at(self) -> torch.Tensor:
        return self.final.diverged_at

    @property
    def batch_size(self) -> int:
        return int(self.final_state.shape[0])

    @property
    def num_agents(self) -> int:
        return int(self.final_state.shape[1])

    def trajectory(self) -> dict[str, torch.Tensor]:
        """The recorded arrays, as a run folder's ``trajectory/`` holds them."""
        return {k: getattr(self, k) for k in TRAJECTORY_KEYS}


#: asked at every recorded step ``k`` (time ``t``) after the first: ``None`` to go on, ``"snapshot"`` for
#: a :class:`Rollout` of the run so far (passed to ``on_snapshot``; the run goes on), ``"stop"`` to end the
#: run there (its rollout then ends at ``t``: a checkpoint to continue from)
Control = Callable[[int, float], "str | None"]


def simulate(
    field_: ClosedLoop,
    start: RunState,
    integrator: Integrator,
    settings: SimSettings,
    on_log: Callable[[int, float, tuple[torch.Tensor, ...], Signals], None] | None = None,
    history: dict[str, torch.Tensor] | None = None,
    control: Control | None = None,
    on_snapshot: Callable[["Rollout"], None] | None = None,
) -> Rollout:
    """Runs the closed loop from ``start`` (public layout, integrator step ``start.step``) to step
    ``settings.num_steps``.

    Time is ``t = k·dt`` at step ``k``, so a run continued from a checkpoint sees the same times as an
    uninterrupted one. The steps between two recorded points form one chunk, and consecutive chunks one
    segment of the :class:`~drcc_torch.sim.stepper.Stepper`, which writes each point into the recorder's
    buffers as it runs (state-first): eagerly one point per segment, compiled (``settings.compile``) up to
    :data:`SEGMENT` points per compiled call. The state is turned at the start and the end. Recorded: every
    step with ``k % log_every == 0`` and the last.

    Args:
        on_log: called at every recorded step with ``(k, t, (x, θ), signals)`` in public layout (compiled:
            for a segment's points after it ran).
        history: what the run being continued accumulated (its ``Rollout.history``: the parameters
            ``θ(0)`` of ``weight_travel``, the sums of :class:`~drcc_torch.sim.diagnostics.Diagnostics`);
            default: none, ``θ(0)`` being ``start``'s.
        control: :data:`Control`, asked at every recorded step that starts a segment (interruption, periodic
            checkpoints; compiled, every :data:`SEGMENT_S` seconds or so); a
            stopped or snapshot rollout continued with ``start=rollout.final, history=rollout.history``
            gives the uninterrupted run's numbers. ``stats["stopped"]`` says whether the run was stopped.
        on_snapshot: receives the rollouts ``control`` asks for.
    """
    steps, dt, every = settings.num_steps, float(settings.dt), settings.log_every
    k0 = start.step
    if k0 > steps:
        raise ConfigError(
            "sim.t_final",
            f"the run to continue is already at t = {k0 * dt:g}, beyond {steps * dt:g}",
        )
    x, params = start.y[0], start.y[1]
    num_logs = len(range(-(-k0 // every) * every, steps, every)) + 1
    B, N = x.shape[:2]
    diagnose = Diagnostics(field_, (B, N), params.shape[-1], x, history)
    sums = (diagnose.gram, diagnose.min_eig)
    compile_ = settings.compile
    rows = (
        1
        if compile_ is False
        else segment_rows(
            B, N, (field_.state_dim, field_.input_dim, params.shape[-1]), x.element_size()
        )
    )
    record = Recorder(
        num_logs,
        (B, N),
        (field_.state_dim, field_.input_dim, params.shape[-1]),
        x,
        on_log,
        spare=rows,
    )
    if compile_ == "auto":
        probe = Stepper(
            field_,
            integrator,
            dt,
            settings.divergence_bound,
            settings.settle_time,
            trace=settings.trace,
        )
        package = segment_package(field_, start, integrator, settings)
        # one probe step for the three numbers, and only where the package has not kept them
        probed = functools.cache(lambda: count_cost(probe.step, start.internal()))
        cost = Cost(*(package.remembered(k, lambda k=k: getattr(probed(), k)) for k in Cost.KEYS))
        choice = choose(cost, steps - k0, package.on_disk, traced=probe.trace)
        log.info(choice.describe())
        compile_ = choice.compile
    stepper = Stepper(
        field_,
        integrator,
        dt,
        settings.divergence_bound,
        settings.settle_time,
        bool(compile_),
        slice_bytes=settings.slice_bytes,
        trace=settings.trace,
    )
    origin = params if history is None or "origin" not in history else history["origin"].to(params)

    # the running cost counts from the first step at or after metrics.settle_time: a chunk ends there, where
    # ∫ r_i dt so far is read (a run continued past it has it in its history)
    settle_step = max(0, math.ceil(settings.settle_time / dt - 1e-9))
    cost_settle = None if history is None else history.get("cost_settle")
    # the largest |u_i| (any component) at the recorded points so far, (B, N): the run being continued's first
    peak_before = None if history is None else history.get("control_peak")
    wall0 = time.perf_counter()

    def finish(s, end: int, snapshot: bool) -> Rollout:
        """The rollout of the run so far, ending at step ``end`` (the state ``s``); a snapshot leaves the
        recorder as it was (the run records this point again)."""
        _, sig = field_(end * dt, s.y)
        hook, record.on_log = record.on_log, (None if snapshot else record.on_log)
        record(end, end * dt, s.y, sig)
        record.on_log = hook
        trajectory = record.trajectory()
        u = trajectory["u"]
        peak = (
            u.abs().amax((0, -1)) if u.shape[0] and u.shape[-1] else torch.zeros_like(s.track_max.T)
        )
        if peak_before is not None:
            peak = torch.maximum(peak, peak_before.to(peak))
        if snapshot:
            record.count -= 1
        diagnose(
            end * dt, s.y, sig, last=True
        )  # the Gram sum leaves the last point out: no double count
        track = tracking_error(s.y[0], sig.x0)
        settled_window = end * dt >= settings.settle_time - 1e-12
        if settled_window:
            s = s._replace(track_max=torch.maximum(s.track_max, track))
        with torch.inference_mode(
            False
        ):  # results that outlive the loop: ordinary tensors (see `grad_free` below)
            final = s.public().map(_ordinary)
        settled = cost_settle
        if end <= settle_step:  # the run ends before metrics.settle_time: no running cost yet
            settled = final.y[3][..., 2]
        elif settled is None:  # continued past it from a checkpoint older than the running cost
            settled = torch.zeros_like(final.track_max)
        wall = time.perf_counter() - wall0
        q = final.y[3]
        metrics = {
            "tracking_error_final": flip(track),
            "consensus_error_final": flip(torch.sqrt(dot(sig.error, sig.error))),
            # no value (nan, null in results.json) where the run ends before metrics.settle_time
            "tracking_error_max_after_settle": final.track_max
            if settled_window
            else torch.full_like(final.track_max, math.nan),
            "iae": q[..., 0],
            "control_energy": q[..., 1],
            "running_cost": q[..., 2]
            - settled.to(q),  # ∫ r_i dt after metrics.settle_time, r_i the cost (7)
            "hjb_residual_final": flip(sig.residual),
            "bound_violation_rate": final.violations / max(end, 1),
            "bound_excess_max": final.excess_max,
            # share of steps at which a safeguard (learning.projection, learning.weight_bound) changed θ_i
            "safeguard_rate": (
                final.clipped if final.clipped.numel() else torch.zeros_like(final.track_max)
            )
            / max(end, 1),
            # max over the recorded points of max_k |u_i,k|, (B, N): inputs compared at equal peaks
            "control_peak": peak,
            "weight_travel": torch.linalg.vector_norm(
                final.y[1] - origin, dim=-1
            ),  # ‖θ_i(T) − θ_i(0)‖
            **diagnose.metrics(),
            **gain_metrics(field_.learning, final.y[4]),
        }
        with torch.inference_mode(False):
            metrics = {k: _ordinary(v) for k, v in metrics.items()}
            history = {
                k: _ordinary(v)
                for k, v in {
                    "origin": origin.clone(),
                    "control_peak": peak.clone(),
                    "cost_settle": settled.clone(),
                    **diagnose.history(),
                }.items()
            }
        return Rollout(
            **trajectory,
            final=final,
            metrics=metrics,
            history=history,
            stats={
                "steps": end - k0,
                "evaluations": (end - k0) * integrator.stages + 1,
                "wall_time_s": wall,
                "agent_steps_per_s": B * N * (end - k0) / max(wall, 1e-12),
                "stopped": end < steps,
                "compiled": stepper.compile,  # false where a compiled chunk disagreed and the run went on eagerly
                "traced": stepper.traced,  # eager steps replayed from a trace (sim.trace)
            },
        )

    # an eager run whose derivatives are all analytic (a linear-in-parameter critic's regressor, the default) needs
    # no autograd at all: inference mode spares every operation the version counters and autograd bookkeeping
    # that no_grad still keeps (a tenth or more of the default paper run's time:
    # docs/decisions/2026-12-22-inference-mode.md); runs with the autograd regressor (network critics,
    # critic=module) and compiled runs keep no_grad
    grad_free = not compile_ and field_.regressor == "analytic"
    with torch.inference_mode() if grad_free else torch.no_grad():
        s = start.internal()
        span = (
            rows if stepper.compile else 1
        )  # recorded points per segment (one compiled call where it records inside)
        calls = 0
        while s.step < steps:
            k = s.step
            if k == settle_step:
                cost_settle = flip(s.y[3][2]).clone()
            if control is not None and k > k0 and k % every == 0:
                action = control(k, k * dt)
                if action == "stop":
                    return finish(s, k, snapshot=False)
                if action == "snapshot" and on_snapshot is not None:
                    on_snapshot(finish(s, k, snapshot=True))
            # chunks up to the next recorded step each, none past metrics.settle_time's step or the run's end
            end = steps if k >= settle_step else min(steps, settle_step)
            recorded = k % every == 0
            if recorded:
                points = max(1, min(span, (end - k) // every))
                last = min(every, end - k - every * (points - 1))
            else:
                points, last = 1, min(every - k % every, end - k)
            began = time.perf_counter()
            try:
                s = stepper.segment(s, points, every, last, recorded, record.window(rows), sums)
            except (
                Stopped
            ):  # a stop while the segment compiled: the run ends before it, as stopped there
                return finish(s, k, snapshot=False)
            if recorded:
                for j in range(points):
                    record.wrote(k + j * every, (k + j * every) * dt)
                if diagnose.gram is not None:
                    diagnose.count += points
            calls += 1
            if (
                stepper.compile and calls > 1
            ):  # a segment of about SEGMENT_S seconds (the first one compiled)
                span = max(
                    1, min(rows, int(points * SEGMENT_S / max(time.perf_counter() - began, 1e-9)))
                )
        return finish(s, steps, snapshot=False)
