"""An experiment: the built components, their initial conditions and the run settings, in plain objects."""

from __future__ import annotations

from collections.abc import Callable, Sequence
import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from drcc_torch.models.learning import Frozen
from drcc_torch.sim.field import ClosedLoop, Signals
from drcc_torch.errors import ConfigError
from drcc_torch.sim.integrators import Integrator
from drcc_torch.checks import is_number
from drcc_torch.sim.rollout import Control, Rollout, SimSettings, simulate
from drcc_torch.sim.state import RunState, take

__all__ = ["Experiment", "initial_states", "evaluates"]


def evaluates(field_: ClosedLoop, start: RunState, dt: float) -> bool:
    """Whether ``field_`` evaluates at ``start`` (a shape error: a component's constants do not fit its batch)."""
    try:
        with torch.no_grad():
            field_(start.step * dt, start.internal().y)
    except RuntimeError:
        return False
    return True


def initial_states(
    spec: Any, batch_size: int, num_agents: int, state_dim: int, generator: torch.Generator
) -> torch.Tensor:
    """Reads ``init.state`` into ``(B, N, n)`` float64.

    ``spec`` is an explicit ``(N, n)`` list (every element starts there), a ``(B, N, n)`` list, or a range:
    a mapping ``{low, high}`` (scalars or length-``n`` lists) or a flat pair ``[low, high]`` (handy on the
    command line, where a list cannot be overridden by a mapping) — a uniform draw per element and follower.
    """
    key = "init.state"
    if spec is None:
        raise ConfigError(
            key, "is not set: give an (N, n) list of initial states or a range [low, high]"
        )
    if isinstance(spec, (list, tuple)) and len(spec) == 2 and all(is_number(v) for v in spec):
        spec = {"low": spec[0], "high": spec[1]}
    if isinstance(spec, dict):
        if set(spec) != {"low", "high"}:
            raise ConfigError(
                key, f"a range needs exactly the keys low and high, got {sorted(spec)}"
            )
        try:
            low = torch.as_tensor(np.asarray(spec["low"], dtype=np.float64)).expand(state_dim)
            high = torch.as_tensor(np.asarray(spec["high"], dtype=np.float64)).expand(state_dim)
        except (TypeError, ValueError, RuntimeError):
            raise ConfigError(
                key, f"low and high must be numbers or lists of {state_dim} numbers, got {spec}"
            ) from None
        if not bool((high >= low).all()):
            raise ConfigError(key, f"needs high >= low, got low={spec['low']}, high={spec['high']}")
        r = torch.rand(batch_size, num_agents, state_dim, generator=generator, dtype=torch.float64)
        return low + (high - low) * r
    try:
        arr = np.asarray(spec, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(
            key, f"expected a (N, n) list of numbers or {{low, high}}, got {spec!r}"
        ) from None
    if arr.shape == (num_agents, state_dim):
        arr = np.broadcast_to(arr, (batch_size, num_agents, state_dim))
    if arr.shape != (batch_size, num_agents, state_dim):
        raise ConfigError(
            key,
            f"must have shape ({num_agents}, {state_dim}) or ({batch_size}, {num_agents}, {state_dim}), got {arr.shape}",
        )
    if not np.all(np.isfinite(arr)):
        raise ConfigError(key, "entries must be finite")
    return torch.as_tensor(arr.copy())


@dataclass
class Experiment:
    """Everything one run needs. ``run()`` always starts again from the initial conditions.

    Attributes:
        field: the closed-loop vector field (DESIGN §3).
        x_init: follower initial states ``(B, N, n)``; params_init: critic parameters ``(B, N, p)``.
        config: the resolved configuration it was built from (saved with the results), if any.
    """

    field: ClosedLoop
    x_init: torch.Tensor
    params_init: torch.Tensor
    integrator: Integrator
    settings: SimSettings
    config: dict = field(default_factory=dict)

    @property
    def batch_size(self) -> int:
        return int(self.x_init.shape[0])

    def initial_state(self) -> tuple[torch.Tensor, ...]:
        """``(x, θ, z, q, h)`` at ``t = 0`` (``h``: the learning law's own state, e.g. the gain ``Γ_i(0)``)."""
        f = self.field
        kw = {"dtype": f.dtype, "device": f.device}
        B, N = self.x_init.shape[:2]
        params = self.params_init.to(**kw).clone()
        law = f.learning
        return (
            self.x_init.to(**kw).clone(),
            params,
            f.leader_init(B),
            torch.zeros(B, N, 3, **kw),
            law.init_state(params) if law.learns else (),
        )

    def start_state(self) -> RunState:
        """The public :class:`~drcc_torch.sim.state.RunState` at step 0: :meth:`initial_state` with the
        safeguard counts where the law has safeguards."""
        return RunState.initial(self.initial_state(), self.field.learning.safeguarded)

    def run(
        self,
        on_log: Callable[[int, float, tuple[torch.Tensor, ...], Signals], None] | None = None,
        start: RunState | None = None,
        history: dict[str, torch.Tensor] | None = None,
        control: Control | None = None,
        on_snapshot: Callable[[Rollout], None] | None = None,
    ) -> Rollout:
        """Runs to ``settings.t_final`` from the initial conditions, or from ``start`` (a checkpoint).

        With ``settings.frozen_ablation`` (and a law that learns), every batch element runs a second time
        in the same batch with its critic frozen at its initial parameters; the result's ``frozen`` holds
        those runs — as a second run instead where a component's per-element constants cannot be repeated
        for the doubled batch (undeclared per-element constants: :meth:`ClosedLoop.tiled`) — (``start`` then has ``2B`` elements: a checkpoint of such a run, learned half first; a
        ``start`` of ``B`` elements continues without the ablation). ``on_log`` sees the learned half; ``history``: the
        checkpoint's ``Rollout.history`` when ``start`` continues a run (of ``start``'s batch size).
        ``control`` and ``on_snapshot``: :func:`~drcc_torch.sim.rollout.simulate`'s (snapshots are not taken
        where the ablation runs as a second run; a stop ends both at the same time)."""
        B, law = self.batch_size, self.field.learning
        if start is None:
            start = self.start_state()
            if self.settings.frozen_ablation and law.learns:
                start = start.cat(start)
        if start.batch_size == B:
            return simulate(
                self.field,
                start,
                self.integrator,
                self.settings,
                on_log=on_log,
                history=history,
                control=control,
                on_snapshot=on_snapshot,
            )
        if start.batch_size != 2 * B or not law.learns:
            raise ValueError(
                f"Experiment.run: a start of {start.batch_size} elements for a batch of {B}"
            )
        field_ = self.field.tiled(2).replace(learn_mask=torch.cat((torch.ones(B), torch.zeros(B))))
        if evaluates(field_, start, self.settings.dt):
            log = (
                None
                if on_log is None
                else (lambda k, t, y, sig: on_log(k, t, *take((y, sig), slice(0, B))))
            )
            snap = None if on_snapshot is None else (lambda r: on_snapshot(r.split(B)))
            return simulate(
                field_,
                start,
                self.integrator,
                self.settings,
                on_log=log,
                history=history,
                control=control,
                on_snapshot=snap,
            ).split(B)
        # a component's per-element constants do not stretch to the doubled batch (not declared): two runs
        halves = [take(start, part) for part in (slice(0, B), slice(B, 2 * B))]
        hist = [take(history, part) for part in (slice(0, B), slice(B, 2 * B))]
        stop_only = (
            None if control is None else (lambda k, t: "stop" if control(k, t) == "stop" else None)
        )
        rollout = simulate(
            self.field,
            halves[0],
            self.integrator,
            self.settings,
            on_log=on_log,
            history=hist[0],
            control=stop_only,
        )
        frozen = self.frozen()
        settings = self.settings
        if rollout.stats["stopped"]:  # the frozen half ends where the learned one stopped
            settings = dataclasses.replace(settings, t_final=rollout.final.step * settings.dt)
        rollout.frozen = simulate(
            frozen.field, halves[1], self.integrator, settings, history=hist[1]
        )
        return rollout

    def replace(self, **changes: Any) -> "Experiment":
        """A copy with some attributes replaced: ``x_init``, ``params_init``, ``integrator``, ``settings``,
        ``config``; a run setting of :class:`~drcc_torch.sim.rollout.SimSettings` (``t_final``, ``dt``,
        ``log_every``, ``settle_time``, …: ``exp.replace(t_final=60)``); or a component or setting of the
        field (``system``, ``topology``, ``leader``, ``critic``, ``cost``, ``learning``, ``uncertainty``,
        ``excitation``, ``regressor``, ``sparse``, ``plant``: a real plant that differs from the model
        ``system``), which builds a new field. The original is unchanged; a horizon and step that are not
        positive, or whose ratio is not a whole number of steps, are refused
        (:class:`~drcc_torch.errors.ConfigError`)."""
        own = {f.name for f in dataclasses.fields(self)}
        run = {f.name for f in dataclasses.fields(SimSettings)}
        timing = {k: changes.pop(k) for k in list(changes) if k in run and k not in own}
        parts = {k: changes.pop(k) for k in list(changes) if k not in own}
        field_ = self.field.replace(**parts) if parts else self.field
        if timing:
            changes["settings"] = _timed(changes.get("settings", self.settings), timing)
        return dataclasses.replace(self, **{"field": field_, **changes})

    def with_initial_states(self, x_init: torch.Tensor | Sequence) -> "Experiment":
        """A copy that starts from other follower states (``(B, N, n)``), keeping everything else."""
        x = torch.as_tensor(x_init, dtype=torch.float64)
        return self.replace(
            x_init=x,
            params_init=self.params_init[:1]
            .expand(x.shape[0], *self.params_init.shape[1:])
            .clone(),
        )

    def frozen(self, params: torch.Tensor | None = None) -> "Experiment":
        """The same experiment with learning off (:class:`~drcc_torch.models.learning.Frozen`), the critic held
        at ``params`` (``(N, p)`` for every batch element; default: the initial parameters)."""
        init = (
            self.params_init
            if params is None
            else params.to(self.params_init).expand_as(self.params_init).clone()
        )
        return self.replace(learning=Frozen.like(self.field.learning), params_init=init)


def _timed(settings: SimSettings, changes: dict[str, Any]) -> SimSettings:
    """``settings`` with run settings replaced, the horizon and step checked as the ``sim`` config is."""
    out = dataclasses.replace(settings, **changes)
    for key in ("t_final", "dt"):
        value = getattr(out, key)
        if not is_number(value) or not 0 < value < float("inf"):
            raise ConfigError(key, f"must be a positive finite number, got {value!r}")
    steps = out.t_final / out.dt
    if out.dt > out.t_final or abs(steps - round(steps)) > 1e-9 * steps:
        raise ConfigError(
            "dt",
            f"must divide t_final ({out.t_final:g}) into a whole number of steps, got {out.dt:g}",
        )
    return out
