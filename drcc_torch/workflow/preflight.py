"""Preflight: the memory a run will hold, estimated from its sizes before anything big is allocated.

:func:`drcc_torch.workflow.config.build_experiment` compares :func:`run_bytes` with
:func:`available_bytes` before it draws the initial states, so that a batch far too large for the machine
ends in one line naming the key behind it (``batch.size`` or ``sim.log_every``) instead of a ``MemoryError`` (or the OOM killer) minutes later.

The estimate counts what grows with the batch and the horizon and lives for the whole run; it leaves out
what is fixed in size (the components, the compiled code) and short-lived temporaries, so it is a little
below the true peak: it refuses only runs that cannot fit.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from pathlib import Path

import torch

from drcc_torch.errors import ConfigError

__all__ = [
    "RunSize",
    "Footprint",
    "run_bytes",
    "recorded_points",
    "available_bytes",
    "require_memory",
    "STATE_COPIES",
    "TRAJECTORY_COPIES",
    "POINT_COPIES",
]

#: the state and parameters are held twice: the initial conditions and the running state
STATE_COPIES = 2
#: the trajectory is held twice at the end of a run: the recorder's buffers and their public copy
TRAJECTORY_COPIES = 2
#: the extrapolation points' tiled state and parameters, a few tensors of that size per evaluation
POINT_COPIES = 3


@dataclass(frozen=True)
class RunSize:
    """The sizes that set a run's memory.

    Attributes:
        batch: ``B`` (``batch.size``); agents: ``N``; state_dim: ``n``; input_dim: ``m``; num_params: ``p``;
        recorded: the number of recorded points (:func:`recorded_points`); points: the learning law's
        extrapolation points ``M`` (0: none); gain: whether the law integrates a ``p × p`` gain matrix per
        follower (least squares); ablation: whether the frozen-critic ablation doubles the batch;
        itemsize: bytes per value (8 for float64, 4 for float32).
    """

    batch: int
    agents: int
    state_dim: int
    input_dim: int
    num_params: int
    recorded: int
    points: int = 0
    gain: bool = False
    ablation: bool = False
    itemsize: int = 8


@dataclass(frozen=True)
class Footprint:
    """Bytes by part (:func:`run_bytes`) and their ``total``."""

    states: int
    gain: int
    trajectory: int
    points: int

    @property
    def total(self) -> int:
        return self.states + self.gain + self.trajectory + self.points


def recorded_points(steps: int, log_every: int) -> int:
    """The number of points a run of ``steps`` integrator steps records: every ``log_every``-th step from
    step 0 and the last one (:func:`drcc_torch.sim.rollout.simulate`)."""
    return math.ceil(steps / log_every) + 1


def run_bytes(size: RunSize) -> Footprint:
    """The bytes a run of ``size`` holds, by part, with ``B' = 2B`` under the ablation (else ``B``):

    - states: ``STATE_COPIES · B'·N·(n + p)``;
    - gain: ``STATE_COPIES · B'·N·p²`` for a law with a gain matrix, else 0;
    - trajectory: ``TRAJECTORY_COPIES · T · (B'·N·(2n + m + p + 2) + B'·n)`` for ``T`` recorded points
      (per point: ``x``, ``error``, ``u``, ``params``, ``residual``, ``uncertainty`` and the leader's ``x0``);
    - points: ``POINT_COPIES · (M + 1)·B'·N·(n + p)`` for ``M`` extrapolation points, else 0;

    each count of values times ``size.itemsize``.
    """
    b = size.batch * (2 if size.ablation else 1)
    N, n, m, p = size.agents, size.state_dim, size.input_dim, size.num_params
    per_point = b * N * (2 * n + m + p + 2) + b * n
    values = Footprint(
        states=STATE_COPIES * b * N * (n + p),
        gain=STATE_COPIES * b * N * p * p if size.gain else 0,
        trajectory=TRAJECTORY_COPIES * size.recorded * per_point,
        points=POINT_COPIES * (size.points + 1) * b * N * (n + p) if size.points else 0,
    )
    k = size.itemsize
    return Footprint(values.states * k, values.gain * k, values.trajectory * k, values.points * k)


def _meminfo_available(path: Path = Path("/proc/meminfo")) -> int | None:
    """``MemAvailable`` of ``/proc/meminfo`` in bytes (Linux), else ``None``."""
    try:
        for line in path.read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def available_bytes(device: torch.device) -> int | None:
    """The memory a run on ``device`` can still take, in bytes; ``None`` where it is not known (the check
    is then skipped). CPU: ``MemAvailable`` (Linux; free plus reclaimable cache), else the free pages of
    ``os.sysconf``; CUDA: the device's free memory; other devices: unknown."""
    if device.type == "cuda":
        try:
            return int(torch.cuda.mem_get_info(device)[0])
        except (RuntimeError, AssertionError):
            return None
    if device.type != "cpu":
        return None
    available = _meminfo_available()
    if available is not None:
        return available
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES"))
    except (AttributeError, ValueError, OSError):
        return None


def _gb(count: int) -> str:
    return f"{count / 1e9:.3g} GB"


def require_memory(size: RunSize, device: torch.device, available: int | None = None) -> Footprint:
    """The run's :class:`Footprint`; a :class:`ConfigError` where its total exceeds ``available`` (default:
    :func:`available_bytes` of ``device``; no check where that is unknown), naming the key to change:
    ``batch.size`` (with the largest batch that fits) where one scenario fits, else ``sim.log_every``, since
    then the horizon's recorded points (``sim.t_final / (sim.dt · sim.log_every)``) are too many for any batch."""
    need = run_bytes(size)
    have = available_bytes(device) if available is None else available
    if have is not None and need.total > have:
        where = "the machine" if device.type == "cpu" else f"device {device}"
        parts = [
            f"{_gb(need.states)} of states"
            + (" with the ablation's copies" if size.ablation else ""),
            f"{_gb(need.trajectory)} for the trajectory's {size.recorded} recorded points",
            *([f"{_gb(need.gain)} of gain matrices"] if need.gain else []),
            *([f"{_gb(need.points)} at the extrapolation points"] if need.points else []),
        ]
        one = run_bytes(dataclasses.replace(size, batch=1)).total
        said = f"the run needs about {_gb(need.total)} ({', '.join(parts)}) and {where} has {_gb(have)} available"
        if one > have:
            raise ConfigError(
                "sim.log_every",
                f"{said}; even one scenario needs {_gb(one)}: raise sim.log_every (fewer recorded "
                "points) or lower sim.t_final",
            )
        raise ConfigError(
            "batch.size", f"{said}; lower batch.size (now {size.batch}, at most {have // one} fit)"
        )
    return need
