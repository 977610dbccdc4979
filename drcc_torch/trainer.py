"""The online learning run: plant and critics advanced together, recorded, measured (DESIGN §3, §6).

``simulate`` integrates the joint state with one fixed-step scheme, records the trajectory every
``log_every`` steps into preallocated buffers, accumulates the metrics of DESIGN §6, and freezes any
batch element whose state becomes non-finite or exceeds ``divergence_bound`` (flagging it) instead of
stopping the batch.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import torch

from drcc_torch.dynamics import ClosedLoop, Signals
from drcc_torch.errors import ConfigError
from drcc_torch.integrators import Integrator

__all__ = ["Rollout", "SimSettings", "simulate"]


@dataclass
class SimSettings:
    """Plain run settings (the ``sim`` and ``metrics`` config groups)."""

    t_final: float = 20.0
    dt: float = 5e-3
    log_every: int = 10
    divergence_bound: float = 1e6
    settle_time: float = 10.0

    def __post_init__(self) -> None:
        for key, value in (("sim.t_final", self.t_final), ("sim.dt", self.dt)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ConfigError(key, f"must be a finite number, got {value!r}")
            if value <= 0:
                raise ConfigError(key, f"must be positive, got {value!r}")
        if self.dt > self.t_final:
            raise ConfigError("sim.dt", f"must not exceed sim.t_final ({self.t_final}), got {self.dt}")
        if isinstance(self.log_every, bool) or not isinstance(self.log_every, int) or self.log_every < 1:
            raise ConfigError("sim.log_every", f"must be a positive integer, got {self.log_every!r}")
        b = self.divergence_bound
        if isinstance(b, bool) or not isinstance(b, (int, float)) or not b > 0:
            raise ConfigError("sim.divergence_bound", f"must be a positive number, got {b!r}")
        s = self.settle_time
        if isinstance(s, bool) or not isinstance(s, (int, float)) or not math.isfinite(s) or s < 0:
            raise ConfigError("metrics.settle_time", f"must be a non-negative number, got {s!r}")

    @property
    def num_steps(self) -> int:
        return max(1, int(round(self.t_final / self.dt)))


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
    final_state: torch.Tensor
    final_params: torch.Tensor
    diverged: torch.Tensor
    diverged_at: torch.Tensor
    metrics: dict[str, torch.Tensor]
    stats: dict[str, float] = field(default_factory=dict)

    @property
    def batch_size(self) -> int:
        return int(self.final_state.shape[0])

    @property
    def num_agents(self) -> int:
        return int(self.final_state.shape[1])

    def trajectory(self) -> dict[str, torch.Tensor]:
        """The recorded arrays of ``trajectory.npz``."""
        return {k: getattr(self, k) for k in ("t", "x", "x0", "error", "u", "params", "residual")}


def _element_ok(y: tuple[torch.Tensor, ...], bound: float) -> torch.Tensor:
    """Per batch element: every state and parameter entry finite with ``|·| ≤ bound`` (∞-norm).

    NaN fails the comparison, so one reduction per tensor catches non-finite values too.
    """
    ok = y[0].abs().flatten(1).amax(1) <= bound
    return ok & (y[1].abs().flatten(1).amax(1) <= bound)


def simulate(
    field_: ClosedLoop,
    y0: tuple[torch.Tensor, ...],
    integrator: Integrator,
    settings: SimSettings,
    t0: float = 0.0,
    on_log: Callable[[int, float, Signals, torch.Tensor], None] | None = None,
) -> Rollout:
    """Runs the closed loop from ``y0 = (x, θ, z, q)`` at ``t0`` to ``t0 + num_steps·dt``.

    Args:
        on_log: called at every recorded step with ``(index, t, signals, worst consensus error)``.
    """
    steps, dt, every = settings.num_steps, float(settings.dt), settings.log_every
    x, params = y0[0], y0[1]
    B = x.shape[0]
    num_logs = steps // every + 1 + (1 if steps % every else 0)
    kw = {"dtype": x.dtype, "device": x.device}
    t_buf = torch.empty(num_logs, **kw)
    buf = {
        "x": x.new_empty(num_logs, *x.shape),
        "x0": x.new_empty(num_logs, B, field_.state_dim),
        "error": x.new_empty(num_logs, *x.shape),
        "u": x.new_empty(num_logs, B, field_.num_agents, field_.input_dim),
        "params": x.new_empty(num_logs, *params.shape),
        "residual": x.new_empty(num_logs, B, field_.num_agents),
    }
    track_max = x.new_zeros(B, field_.num_agents)
    violations = x.new_zeros(B, field_.num_agents)
    excess_max = x.new_zeros(B, field_.num_agents)
    active = torch.ones(B, dtype=torch.bool, device=x.device)
    diverged_at = torch.full((B,), math.nan, **kw)
    log_i = 0
    frozen = False

    def record(k: int, t: float, y: tuple[torch.Tensor, ...], s: Signals) -> None:
        nonlocal log_i
        t_buf[log_i] = t
        for name, value in (("x", y[0]), ("x0", s.x0), ("error", s.error), ("u", s.u), ("params", y[1]), ("residual", s.residual)):
            buf[name][log_i] = value
        if on_log is not None:
            on_log(log_i, t, s, torch.linalg.vector_norm(s.error, dim=-1).amax())
        log_i += 1

    y = tuple(v.clone() for v in y0)
    evals0 = field_.evaluations
    wall0 = time.perf_counter()
    with torch.no_grad():
        for k in range(steps):
            t = t0 + k * dt
            y_new, s = integrator.step(field_, torch.tensor(t, **kw), y, dt)
            if k % every == 0:
                record(k, t, y, s)
            if t >= settings.settle_time - 1e-12:
                track_max = torch.maximum(track_max, torch.linalg.vector_norm(y[0] - s.x0[:, None, :], dim=-1))
            violations += (s.uncertainty > s.bound).to(x.dtype)
            excess_max = torch.maximum(excess_max, s.uncertainty - s.bound)
            ok = _element_ok(y_new, settings.divergence_bound) & active
            newly = active & ~ok
            if bool(newly.any()):
                diverged_at[newly] = t + dt
                active = ok
                frozen = True
            if frozen:  # keep a diverged element at its last good state
                y_new = tuple(
                    torch.where(active.view(-1, *([1] * (vn.ndim - 1))), vn, vo) for vn, vo in zip(y_new, y)
                )
            y = y_new
        t_end = t0 + steps * dt
        _, s = field_(torch.tensor(t_end, **kw), y)
        record(steps, t_end, y, s)
        if t_end >= settings.settle_time - 1e-12:
            track_max = torch.maximum(track_max, torch.linalg.vector_norm(y[0] - s.x0[:, None, :], dim=-1))
    wall = time.perf_counter() - wall0

    tracking_final = torch.linalg.vector_norm(y[0] - s.x0[:, None, :], dim=-1)
    metrics = {
        "tracking_error_final": tracking_final,
        "consensus_error_final": torch.linalg.vector_norm(s.error, dim=-1),
        "tracking_error_max_after_settle": track_max,
        "iae": y[3][..., 0],
        "control_energy": y[3][..., 1],
        "hjb_residual_final": s.residual,
        "bound_violation_rate": violations / steps,
        "bound_excess_max": excess_max,
    }
    return Rollout(
        t=t_buf[:log_i],
        **{name: b[:log_i] for name, b in buf.items()},
        final_state=y[0],
        final_params=y[1],
        diverged=~active,
        diverged_at=diverged_at,
        metrics=metrics,
        stats={
            "steps": steps,
            "evaluations": field_.evaluations - evals0,
            "wall_time_s": wall,
            "agent_steps_per_s": B * field_.num_agents * steps / max(wall, 1e-12),
        },
    )
