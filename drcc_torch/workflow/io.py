"""What a run leaves in its output folder (DESIGN §6): ``results.json``, the trajectory (``trajectory/``, one
``.npz`` chunk per write: :class:`TrajectoryChunks`), ``checkpoint.pt``, ``stats.json`` and ``status.json`` —
each written to a temporary name and renamed (a reader sees the old file or the new one, never half of one),
``status.json`` last. Readers refuse damaged files in one line
naming the file (:class:`RunFolderError`); checkpoints load with ``weights_only=True`` (tensors and plain
data only: a checkpoint cannot run code)."""

from __future__ import annotations

import json
import math
import os
import pickle
import re
import stat
import tempfile
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import orjson
import torch
from omegaconf import OmegaConf

from drcc_torch.errors import ConfigError
from drcc_torch.sim.experiment import Experiment
from drcc_torch.sim.recorder import ADDED_KEYS
from drcc_torch.sim.rollout import TRAJECTORY_KEYS, Rollout
from drcc_torch.sim.state import RunState, concat

__all__ = [
    "results_dict",
    "regular_file",
    "refuse_links",
    "SMALL_FILE_BYTES",
    "write_run",
    "read_checkpoint",
    "check_checkpoint",
    "check_fits",
    "read_trajectory",
    "TrajectoryChunks",
    "TRAJECTORY_DIR",
    "read_results",
    "read_status",
    "write_status",
    "write_json",
    "write_atomic",
    "RunFolderError",
    "CHECKPOINT_VERSION",
    "migrate",
    "read_yaml",
    "STATUSES",
]

#: 2: a learning law's gain is held as its factor ``L`` (``Γ = L Lᵀ``, :class:`~drcc_torch.models.learning.LeastSquares`);
#: the checkpoint format; earlier versions are read through :func:`migrate`
CHECKPOINT_VERSION = 3

#: ``status.json``'s ``status``: a run folder is ``running`` from the run's start (periodic checkpoints
#: included), then ``complete``, ``interrupted`` (SIGINT/SIGTERM: a checkpoint to resume from) or ``failed``
STATUSES = ("running", "complete", "interrupted", "failed")


class RunFolderError(ConfigError):
    """A run folder's file is missing, damaged or refused; the message names the file."""


def _atomic(path: Path, write: Callable[[Path], None]) -> None:
    """``write(tmp)`` to a fresh temporary file beside ``path``, flushed to disk, then renamed onto ``path``.

    The temporary file is made by ``tempfile.mkstemp`` (a random name, created exclusively), so a link planted
    under a predictable name is never followed; ``path`` itself, or the folder it is written into, being a
    symbolic link is refused (:func:`refuse_links`): a run folder someone hands you cannot redirect a write
    elsewhere."""
    refuse_links(path)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        write(tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def refuse_links(path: Path) -> None:
    """A :class:`RunFolderError` where ``path`` or its folder is a symbolic link (a write there would land
    wherever the link points)."""
    for p in (path, path.parent):
        if p.is_symlink():
            raise RunFolderError(str(p), "is a symbolic link: refused (a write would follow it)")


#: the most bytes read from a run folder's small files (``results.json``, ``status.json``): a file
#: larger, or one that is not a regular file (a link to ``/dev/zero``, a FIFO), is refused before reading
SMALL_FILE_BYTES = 256 << 20


def regular_file(path: Path, limit: int | None = None) -> Path:
    """``path`` if it is a regular file (not a link, a device or a FIFO) of at most ``limit`` bytes; else a
    :class:`RunFolderError` (``FileNotFoundError`` where it is missing)."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        raise
    except OSError as exc:
        raise RunFolderError(str(path), f"unreadable ({exc.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        raise RunFolderError(str(path), "not a regular file: refused")
    if limit is not None and st.st_size > limit:
        raise RunFolderError(str(path), f"{st.st_size} bytes, more than the {limit} read: refused")
    return path


def write_atomic(path: str | Path, write: Callable[[Path], None]) -> None:
    """``write(tmp)`` a file to a temporary name beside ``path``, then renamed onto it (figures, tables)."""
    _atomic(Path(path), write)


#: JSON files up to this size are written indented (for a person), larger ones (the results of large batches)
#: compact
INDENTED_JSON_BYTES = 1 << 20


def write_json(path: str | Path, data: object) -> None:
    """Strict JSON, written atomically: non-finite numbers as ``null``, numpy arrays as nested lists. By orjson,
    which writes a large batch's results (millions of numbers, at every periodic checkpoint) an order of
    magnitude faster than the standard library."""
    text = orjson.dumps(data, option=orjson.OPT_SERIALIZE_NUMPY)
    if len(text) <= INDENTED_JSON_BYTES:
        text = orjson.dumps(data, option=orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_INDENT_2)
    _atomic(Path(path), lambda tmp: tmp.write_bytes(text))


def write_status(
    out_dir: str | Path,
    status: str,
    reason: str | None = None,
    t: float | None = None,
    t_final: float | None = None,
) -> None:
    """``status.json``: ``{"status", "reason", "t" (simulated time reached), "t_final", "pid"}`` (``pid``: the
    process that wrote it, the one to signal while the run is ``running``)."""
    if status not in STATUSES:
        raise ValueError(f"status must be one of {STATUSES}, got {status!r}")
    write_json(
        Path(out_dir) / "status.json",
        {"status": status, "reason": reason, "t": t, "t_final": t_final, "pid": os.getpid()},
    )


def read_status(run_dir: str | Path) -> dict | None:
    """``status.json`` of a run folder, ``None`` where there is none (folders of earlier versions)."""
    path = Path(run_dir) / "status.json"
    if not os.path.lexists(path):
        return None
    regular_file(path, SMALL_FILE_BYTES)
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError, RecursionError) as exc:  # RecursionError: JSON nested too deep
        raise RunFolderError(str(path), f"unreadable ({exc})") from None
    if not isinstance(data, dict) or data.get("status") not in STATUSES:
        raise RunFolderError(
            str(path), f"not a drcc_torch status file (status must be one of {STATUSES})"
        )
    return data


def _plain(t: torch.Tensor) -> np.ndarray:
    """A tensor as :func:`write_json` takes it: a C-contiguous numpy array."""
    return np.ascontiguousarray(t.detach().cpu().numpy())


def results_dict(rollout: Rollout) -> dict:
    """The content of ``results.json``: deterministic for a fixed config and seed (no timings)."""
    return {
        "batch_size": rollout.batch_size,
        "num_agents": rollout.num_agents,
        "t_final": float(rollout.t[-1]),
        "critic_params": _plain(rollout.final_params),
        "diverged": _plain(rollout.diverged),
        "diverged_at": _plain(rollout.diverged_at),
        "metrics": {k: _plain(v) for k, v in rollout.metrics.items()},
        **(
            {}
            if rollout.frozen is None
            else {"metrics_frozen": {k: _plain(v) for k, v in rollout.frozen.metrics.items()}}
        ),
        # the same scenarios under controllers that need no learning (drcc_torch.sim.baselines)
        **(
            {
                "metrics_baseline": {
                    name: {k: _plain(v) for k, v in part.metrics.items()}
                    for name, part in rollout.baselines.items()
                }
            }
            if rollout.baselines
            else {}
        ),
    }


def write_run(
    out_dir: str | Path,
    experiment: Experiment,
    rollout: Rollout,
    chunks: "TrajectoryChunks | None" = None,
    status: str = "complete",
    reason: str | None = None,
) -> dict[str, Path]:
    """Writes DESIGN §6's files (and ``stats.json``, the timings) to ``out_dir``, each atomically, then
    ``status.json`` (``status``, ``reason``, the time reached); returns their paths.

    Args:
        chunks: the folder's trajectory writer, which adds the points recorded since its last write (a run's
            periodic checkpoints and its end share one); ``None``: a new one, the folder's trajectory this
            rollout's.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        name: out / f
        for name, f in (
            ("results", "results.json"),
            ("trajectory", TRAJECTORY_DIR),
            ("checkpoint", "checkpoint.pt"),
            ("stats", "stats.json"),
            ("status", "status.json"),
        )
    }
    write_json(paths["results"], results_dict(rollout))
    write_json(paths["stats"], rollout.stats)
    start = (int(rollout.final.step) - int(rollout.stats["steps"])) * experiment.settings.dt
    (TrajectoryChunks(out) if chunks is None else chunks).write(rollout.trajectory(), start)
    critic = experiment.field.critic
    checkpoint = {
        "version": CHECKPOINT_VERSION,
        "config": experiment.config,
        "critic_class": f"{type(critic).__module__}.{type(critic).__qualname__}",
        "critic_state": dict(critic.state_dict()),
        "params": rollout.final_params.cpu(),
        # a module critic's learned networks, one state dict per follower with the batch first (tensors only)
        **(
            {"critic_modules": critic.follower_state_dicts(rollout.final_params.cpu())}
            if hasattr(critic, "follower_state_dicts")
            else {}
        ),
        "state": rollout.final_state.cpu(),
        "t": float(rollout.t[-1]),
        "dt": experiment.settings.dt,
        "run_state": rollout.final.to("cpu").to_dict(),
        # the frozen-critic ablation's elements, to continue them with the run (ablation.frozen)
        "history": {k: v.cpu() for k, v in rollout.history.items()},
        **(
            {}
            if rollout.frozen is None
            else {
                "frozen_run_state": rollout.frozen.final.to("cpu").to_dict(),
                "frozen_history": {k: v.cpu() for k, v in rollout.frozen.history.items()},
            }
        ),
    }
    _atomic(paths["checkpoint"], lambda tmp: torch.save(checkpoint, tmp))
    write_status(
        out,
        status,
        reason,
        t=float(rollout.t[-1]),
        t_final=experiment.settings.num_steps * experiment.settings.dt,
    )
    return paths


#: a checkpoint's zip members may declare at most this many bytes in all, or this many times the file's size
#: where that is more, and its tensors hold at most as many: ``torch.load`` inflates deflated members and
#: builds views of any size on one storage, so a small file could ask for gigabytes
CHECKPOINT_FLOOR_BYTES, CHECKPOINT_EXPANSION = 1 << 30, 64


def _refuse_inflated(
    path: Path, what: str, declared: int, size: int, floor: int, expansion: int
) -> None:
    """A :class:`RunFolderError` where ``declared`` bytes (``what``: its arrays declare, …) exceed
    ``max(floor, expansion × size)``, ``size`` the bytes on disk."""
    limit = max(floor, expansion * size)
    if declared > limit:
        raise RunFolderError(
            str(path), f"{what} {declared} bytes, more than the {limit} read: refused"
        )


def read_checkpoint(run_dir: str | Path) -> dict:
    """Loads ``checkpoint.pt`` of a run folder (CPU tensors) with ``weights_only=True``: tensors and plain
    data only, so a crafted checkpoint cannot run code; refused naming the file where its zip members declare
    far more bytes than it holds (:data:`CHECKPOINT_EXPANSION`), or where its entries are not of the types a
    checkpoint's are (:func:`check_checkpoint`, the first half of the checkpoint's schema; the second,
    :func:`check_fits`, compares its shapes with the experiment it continues)."""
    path = Path(run_dir) / "checkpoint.pt"
    if not os.path.lexists(path):
        raise FileNotFoundError(f"{run_dir}: no checkpoint.pt (is this a drcc_torch run folder?)")
    regular_file(path)
    try:
        size = path.stat().st_size
        declared = 0  # not a zip: torch.load's legacy format, whose storages the file itself holds
        if zipfile.is_zipfile(path):
            with zipfile.ZipFile(path) as archive:
                declared = sum(info.file_size for info in archive.infolist())
        _refuse_inflated(
            path,
            "its members declare",
            declared,
            size,
            CHECKPOINT_FLOOR_BYTES,
            CHECKPOINT_EXPANSION,
        )
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except RunFolderError:
        raise
    except pickle.UnpicklingError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise RunFolderError(
            str(path), f"refused: holds more than tensors and plain data ({first[:160]})"
        ) from None
    except OSError as exc:
        raise RunFolderError(
            str(path), f"unreadable ({exc.strerror or type(exc).__name__})"
        ) from None
    except (RuntimeError, EOFError, ValueError, zipfile.BadZipFile) as exc:
        raise RunFolderError(
            str(path), f"damaged or not a checkpoint ({type(exc).__name__})"
        ) from None
    _refuse_inflated(
        path,
        "its tensors hold",
        _tensor_bytes(ckpt),
        size,
        CHECKPOINT_FLOOR_BYTES,
        CHECKPOINT_EXPANSION,
    )
    check_checkpoint(ckpt, path)
    return ckpt


def _tensor_bytes(value: object) -> int:
    """The bytes of every tensor in ``value`` (nested dicts, lists, tuples; each container once, so a
    container that holds itself ends the walk), views counted at their own size."""
    total, stack, seen = 0, [value], set()
    while stack:
        v = stack.pop()
        if torch.is_tensor(v):
            total += v.numel() * v.element_size()
        elif isinstance(v, (dict, list, tuple, set, frozenset)) and id(v) not in seen:
            seen.add(id(v))
            stack.extend(v.values() if isinstance(v, dict) else v)
    return total


# ------------------------------------------------------------------------------------- checkpoint schema
# What a checkpoint holds (write_run), checked in two halves used by every reader: check_checkpoint, the types
# (in read_checkpoint, before anything reads an entry), then check_fits, the shapes against the built
# experiment. Each refusal is a RunFolderError naming the file and the entry (``run_state.y[1]``).

#: a run state's joint state ``y`` (``x, θ, z, q``, then the law's state ``h``): each part's axes, batch first
_JOINT_AXES = (3, 3, 2, 3)
#: a run state's other tensors: (kind, axes), batch first (``clipped`` is empty, one axis, without safeguards)
_STATE_TENSORS = {
    "track_max": ("float", (2,)),
    "violations": ("float", (2,)),
    "excess_max": ("float", (2,)),
    "active": ("bool", (1,)),
    "diverged_at": ("float", (1,)),
    "clipped": ("float", (1, 2)),
}
#: a run's history (``Rollout.history``): each tensor's shape after the batch, in the critic's ``N`` and ``p``
#: (``gram_count``: one integer); entries of other names are not read
_HISTORY_SHAPES = {
    "origin": ("N", "p"),
    "control_peak": ("N",),
    "cost_settle": ("N",),
    "gram": ("N", "p", "p"),
    "min_eig": ("N",),
    "gram_count": None,
}
#: a checkpoint's config may nest at most this deep (reading it walks it recursively)
CONFIG_DEPTH = 64


def _kind(t: torch.Tensor) -> str:
    return (
        "bool"
        if t.dtype == torch.bool
        else "float"
        if t.is_floating_point()
        else "integer"
        if not t.is_complex()
        else "complex"
    )


class _Schema:
    """The checks of one checkpoint file's entries, each refusal naming the file and the entry."""

    def __init__(self, path: str | Path) -> None:
        self.path = str(path)

    def refuse(self, key: str, why: str) -> RunFolderError:
        return RunFolderError(self.path, f"{key}: {why}")

    def dict_(self, key: str, value: object) -> dict:
        if not isinstance(value, dict):
            raise self.refuse(key, f"must be a dict, got {type(value).__name__}")
        return value

    def tensor(
        self, key: str, value: object, kind: str | None = None, axes: tuple[int, ...] | None = None
    ) -> torch.Tensor:
        """``value``: a dense tensor of ``kind`` (``float``, ``bool``, ``integer``; ``None``: any real one)
        with one of ``axes`` axes."""
        if not torch.is_tensor(value):
            raise self.refuse(key, f"must be a tensor, got {type(value).__name__}")
        if value.layout != torch.strided:
            raise self.refuse(key, f"must be a dense tensor, got {value.layout}")
        if _kind(value) != (kind or _kind(value)) or _kind(value) == "complex":
            raise self.refuse(key, f"must be a {kind or 'real'} tensor, got {value.dtype}")
        if axes is not None and value.ndim not in axes:
            want = " or ".join(map(str, axes))
            raise self.refuse(key, f"must have {want} axes, got shape {tuple(value.shape)}")
        return value

    def tensors(self, key: str, value: object) -> dict:
        """``value``: a dict of tensors by name."""
        for k, v in self.dict_(key, value).items():
            self.tensor(f"{key}[{k!r}]", v)
        return value

    def sequence(self, key: str, value: object, lengths: tuple[int, ...] | None = None) -> list:
        if not isinstance(value, (list, tuple)):
            raise self.refuse(key, f"must be a list, got {type(value).__name__}")
        if lengths is not None and len(value) not in lengths:
            want = " or ".join(map(str, lengths))
            raise self.refuse(key, f"must hold {want} entries, got {len(value)}")
        return list(value)

    def state(self, key: str, value: object, version: int) -> None:
        """A run state as :meth:`~drcc_torch.sim.state.RunState.to_dict` writes it, or as an earlier
        ``version`` did (:func:`migrate`: ``y`` without the law's state, no ``clipped``, Adam's ``opt``)."""
        d = self.dict_(key, value)
        current = version == CHECKPOINT_VERSION
        for k in ("step", "y", *(k for k in _STATE_TENSORS if current or k != "clipped")):
            if k not in d:
                raise self.refuse(key, f"no {k}")
        step = d["step"]
        if isinstance(step, bool) or not isinstance(step, int) or step < 0:
            raise self.refuse(f"{key}.step", f"must be a whole number >= 0, got {step!r}")
        y = self.sequence(f"{key}.y", d["y"], (5,) if current else (4, 5))
        for i, axes in enumerate(_JOINT_AXES):
            self.tensor(f"{key}.y[{i}]", y[i], "float", (axes,))
        if len(y) == 5:
            for i, h in enumerate(self.sequence(f"{key}.y[4]", y[4])):
                self.tensor(f"{key}.y[4][{i}]", h, None, tuple(range(1, 9)))
        for k, (kind, axes) in _STATE_TENSORS.items():
            if k in d:
                self.tensor(f"{key}.{k}", d[k], kind, axes)
        if "opt" in d and not current:  # version 2: Adam's (m, v, count), the count one number
            opt = self.sequence(f"{key}.opt", d["opt"], (0, 3))
            for i, v in enumerate(opt):
                self.tensor(f"{key}.opt[{i}]", v, "float", (0,) if i == 2 else tuple(range(1, 9)))
        for i in (
            0,
            1,
        ):  # a run's states and weights stay finite (a diverged element is frozen at its last finite state)
            if not bool(torch.isfinite(y[i]).all()):
                raise self.refuse(
                    f"{key}.y[{i}]",
                    "holds non-finite numbers (a run's states and weights stay finite): damaged",
                )

    def fits(self, key: str, value: torch.Tensor, shape: tuple[int, ...], what: str) -> None:
        """``value`` of ``shape`` (``what``: where the shape comes from)."""
        if tuple(value.shape) != tuple(shape):
            raise self.refuse(key, f"shape {tuple(value.shape)} does not fit {what} {tuple(shape)}")


def check_checkpoint(ckpt: object, path: str | Path = "checkpoint.pt") -> None:
    """The types of a checkpoint's entries (the first half of its schema, before anything reads one): a
    :class:`RunFolderError` naming ``path`` and the entry. ``version`` at most :data:`CHECKPOINT_VERSION`,
    ``config`` a dict nested at most :data:`CONFIG_DEPTH` deep, ``params`` a floating ``(B, N, p)`` tensor,
    ``dt`` a positive finite number, ``run_state`` (and ``frozen_run_state``) a run state of finite states
    and weights, the histories and ``critic_state`` dicts of tensors."""
    s = _Schema(path)
    if not isinstance(ckpt, dict):
        raise s.refuse("checkpoint", f"must be a dict, got {type(ckpt).__name__}")
    missing = [k for k in ("config", "params", "run_state", "dt") if k not in ckpt]
    if missing:
        raise RunFolderError(str(path), f"not a drcc_torch checkpoint (no {', '.join(missing)})")
    version = ckpt.get("version", 1)
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise s.refuse("version", f"must be a whole number >= 1, got {version!r}")
    if version > CHECKPOINT_VERSION:
        raise s.refuse(
            "version",
            f"{version} is newer than this drcc_torch reads ({CHECKPOINT_VERSION}): update drcc_torch",
        )
    s.dict_("config", ckpt["config"])
    stack = [(ckpt["config"], 1)]
    while stack:
        node, depth = stack.pop()
        if depth > CONFIG_DEPTH:
            raise s.refuse("config", f"nested more than {CONFIG_DEPTH} deep")
        children = (
            node.values() if isinstance(node, dict) else node if isinstance(node, list) else ()
        )
        stack.extend((c, depth + 1) for c in children if isinstance(c, (dict, list)))
    s.tensor("params", ckpt["params"], "float", (3,))
    dt = ckpt["dt"]
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not math.isfinite(dt) or dt <= 0:
        raise s.refuse("dt", f"must be a positive finite number, got {dt!r}")
    s.state("run_state", ckpt["run_state"], version)
    if "frozen_run_state" in ckpt:
        s.state("frozen_run_state", ckpt["frozen_run_state"], version)
    for key in ("history", "frozen_history"):
        if ckpt.get(key) is not None:
            s.tensors(key, ckpt[key])
    if "critic_state" in ckpt:
        s.tensors("critic_state", ckpt["critic_state"])


def check_fits(ckpt: dict, experiment: Experiment, path: str | Path = "checkpoint.pt") -> None:
    """The shapes of a checkpoint's entries (read by :func:`read_checkpoint`) against the experiment it is
    read with (the second half of its schema): ``params`` of the critic's ``(N, p)``, every tensor of the run
    states ``(B, …)`` as the experiment's start (the law's state included), the histories' tensors, the
    ablation's ``frozen_run_state`` of the same ``B``, ``critic_state`` the critic's entries; a
    :class:`RunFolderError` naming ``path`` and the entry. ``B`` is the checkpoint's own: a run of another
    batch size (``resume=``) is the caller's to refuse."""
    s = _Schema(path)
    params = ckpt["params"]
    N, p = experiment.params_init.shape[1:]
    if tuple(params.shape[1:]) != (N, p):
        raise s.refuse(
            "params",
            f"{tuple(params.shape)} do not fit its critic ((B, N, p) with N, p = {(N, p)})",
        )
    B = int(params.shape[0])
    ckpt = migrate(ckpt, path)
    start = experiment.start_state()
    law = type(experiment.field.learning).__name__
    for key in ("run_state", "frozen_run_state"):
        if key not in ckpt:
            continue
        d = ckpt[key]
        y, y0 = d["y"], start.y
        if int(y[0].shape[0]) != B:
            raise s.refuse(key, f"holds {int(y[0].shape[0])} batch elements, params {B}")
        for i in range(4):
            s.fits(f"{key}.y[{i}]", y[i], (B, *y0[i].shape[1:]), "the experiment's")
        if len(y[4]) != len(y0[4]):
            raise s.refuse(
                f"{key}.y[4]", f"holds {len(y[4])} tensors, the state of {law} {len(y0[4])}"
            )
        for i, (h, h0) in enumerate(zip(y[4], y0[4])):
            s.fits(f"{key}.y[4][{i}]", h, (B, *h0.shape[1:]), f"the state of {law}")
            if _kind(h) != _kind(h0):
                raise s.refuse(f"{key}.y[4][{i}]", f"must be a {_kind(h0)} tensor, got {h.dtype}")
        for k in _STATE_TENSORS:
            if k == "clipped" and d[k].shape == (0,):  # no safeguard counts
                continue
            s.fits(f"{key}.{k}", d[k], (B, *getattr(start, k).shape[1:]), "the experiment's")
    sizes = {"N": N, "p": p}
    histories = [k for k in ("history", "frozen_history") if ckpt.get(k) is not None]
    for key in histories:
        for k, v in ckpt[key].items():
            if k not in _HISTORY_SHAPES:
                continue
            shape = _HISTORY_SHAPES[k]
            if shape is None:
                s.tensor(f"{key}[{k!r}]", v, "integer", (0,))
            else:
                s.tensor(f"{key}[{k!r}]", v, "float")
                s.fits(f"{key}[{k!r}]", v, (B, *(sizes[a] for a in shape)), "the experiment's")
        if "gram" in ckpt[key] and "gram_count" not in ckpt[key]:
            raise s.refuse(key, "holds gram but no gram_count")
    if "frozen_run_state" in ckpt and ckpt.get("history") is not None:
        if ckpt.get("frozen_history") is None or set(ckpt["frozen_history"]) != set(
            ckpt["history"]
        ):
            raise s.refuse("frozen_history", "must hold the entries of history")
    own = experiment.field.critic.state_dict()
    for k, v in ckpt.get("critic_state", {}).items():
        if k not in own:
            raise s.refuse(
                "critic_state",
                f"holds {k!r}, which {type(experiment.field.critic).__name__} has not",
            )
        s.fits(f"critic_state[{k!r}]", v, tuple(own[k].shape), "the critic's")


#: module paths of drcc_torch 0.1's flat layout, for the ``_target_`` of configs saved in older run folders
_MOVED = {
    "systems": "models.systems",
    "leaders": "models.leaders",
    "uncertainty": "models.uncertainty",
    "cost": "models.cost",
    "excitation": "models.excitation",
    "learning": "models.learning",
    "critics": "models.critics",
    "graph": "models.topology",
}
_INTEGRATORS = {
    "rk4": "drcc_torch.sim.integrators.RK4",
    "euler": "drcc_torch.sim.integrators.Euler",
}


def upgrade_config(config: dict) -> dict:
    """A run folder's saved config in today's terms: ``_target_`` paths of the flat package layout moved to
    their subpackages, and ``integrator: {name: rk4}`` as a ``_target_`` (what runs of earlier versions
    saved), so that ``load_run`` and ``resume=`` still read them. Other configs come back unchanged."""

    def upgrade(node: object) -> object:
        if isinstance(node, list):
            return [upgrade(v) for v in node]
        if not isinstance(node, dict):
            return node
        out = {k: upgrade(v) for k, v in node.items()}
        target = out.get("_target_")
        if isinstance(target, str) and target.startswith("drcc_torch."):
            head, _, tail = target[len("drcc_torch.") :].partition(".")
            if head in _MOVED:
                out["_target_"] = f"drcc_torch.{_MOVED[head]}.{tail}"
        return out

    config = upgrade(config)
    integrator = config.get("integrator")
    if (
        isinstance(integrator, dict)
        and "_target_" not in integrator
        and integrator.get("name") in _INTEGRATORS
    ):
        config["integrator"] = {"_target_": _INTEGRATORS[integrator["name"]]}
    return config


#: a trajectory's arrays may declare at most this many bytes in all, or this many times the files' size where
#: that is more: deflate packs at most about 1000 bytes into one, so a small file can ask for gigabytes
TRAJECTORY_FLOOR_BYTES, TRAJECTORY_EXPANSION = 1 << 30, 256

#: the folder of a run's trajectory chunks (``000000.npz``, ``000001.npz``, … in time order); a folder written
#: before chunks holds one ``trajectory.npz``, read as the first chunk
TRAJECTORY_DIR = "trajectory"
_CHUNK = re.compile(r"[0-9]{6,}\.npz")


def _declared_bytes(path: Path) -> int:
    """The bytes the arrays of the ``.npz`` at ``path`` declare in their headers (nothing else is read)."""
    total = 0
    with zipfile.ZipFile(path) as archive:
        for info in archive.infolist():
            with archive.open(info) as member:
                fmt = np.lib.format
                version = fmt.read_magic(member)
                read = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
                shape, _, dtype = read(member)
            total += int(np.prod(shape, dtype=np.float64)) * np.dtype(dtype).itemsize
    return total


def _chunk_folder(out: Path) -> Path | None:
    """``out/trajectory`` if it exists (refused where it is a link or not a folder), else ``None``."""
    folder = out / TRAJECTORY_DIR
    if not os.path.lexists(folder):
        return None
    if folder.is_symlink() or not folder.is_dir():
        raise RunFolderError(str(folder), "not a folder (a link?): refused")
    return folder


def _chunks(out: Path) -> list[Path]:
    """The trajectory's chunk files of the folder ``out`` in time order (a folder of an earlier version: its
    ``trajectory.npz``, first)."""
    legacy = out / "trajectory.npz"
    found = [legacy] if os.path.lexists(legacy) else []
    folder = _chunk_folder(out)
    if folder is not None:
        names = [n for n in os.listdir(folder) if _CHUNK.fullmatch(n)]
        found += [folder / n for n in sorted(names, key=lambda n: int(n[:-4]))]
    return found


def _first_time(path: Path) -> float | None:
    """The first recorded time of a chunk (its ``t`` only is read), ``None`` where it holds no point."""
    with np.load(path, allow_pickle=False) as f:
        t = f["t"]
    return float(t[0]) if t.size else None


def read_trajectory(run_dir: str | Path) -> dict[str, np.ndarray]:
    """The trajectory of a run folder, its chunks joined in time order, every key of :data:`TRAJECTORY_KEYS`
    present, or refused naming the file.

    Where chunks overlap in time (a run continued from a checkpoint records its point again; a kill between a
    chunk's rename and the checkpoint's leaves points past the checkpoint, which the continued run records
    again), the later chunk's points are kept: ``t`` increases strictly."""
    out = Path(run_dir)
    paths = _chunks(out)
    if not paths:
        raise RunFolderError(str(out / TRAJECTORY_DIR), "missing")
    pieces, declared, size = [], 0, 0
    for path in paths:
        try:
            regular_file(path)
            declared += _declared_bytes(path)
            size += path.stat().st_size
            limit = max(TRAJECTORY_FLOOR_BYTES, TRAJECTORY_EXPANSION * size)
            if declared > limit:
                raise RunFolderError(
                    str(path),
                    f"its arrays declare {declared} bytes, more than the {limit} read: refused",
                )
            with np.load(path, allow_pickle=False) as f:
                piece = {k: f[k] for k in f.files}
        except RunFolderError:
            raise
        except FileNotFoundError:
            raise RunFolderError(str(path), "missing") from None
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
            raise RunFolderError(str(path), f"damaged ({type(exc).__name__})") from None
        missing = [k for k in TRAJECTORY_KEYS if k not in piece and k not in ADDED_KEYS]
        if missing:
            raise RunFolderError(str(path), f"incomplete: no {', '.join(missing)}")
        for k in ADDED_KEYS:  # a run written before the key existed: not recorded
            piece.setdefault(k, np.full_like(piece["residual"], np.nan))
        if piece["t"].ndim != 1 or any(len(piece[k]) != len(piece["t"]) for k in TRAJECTORY_KEYS):
            raise RunFolderError(str(path), "damaged (its arrays' lengths differ)")
        pieces.append(piece)
    kept, later = [], math.inf
    for piece in reversed(pieces):  # each chunk's points before the next chunk's first
        t = piece["t"]
        keep = t < later - 1e-9 * max(1.0, abs(later)) if math.isfinite(later) else slice(None)
        kept.append({k: piece[k][keep] for k in TRAJECTORY_KEYS})
        if t.size:
            later = min(later, float(t[0]))
    kept.reverse()
    try:
        return {k: np.concatenate([p[k] for p in kept]) for k in TRAJECTORY_KEYS}
    except ValueError:
        raise RunFolderError(
            str(out / TRAJECTORY_DIR), "damaged (its chunks' shapes differ)"
        ) from None


class TrajectoryChunks:
    """Writes one run's trajectory into its folder as chunks, each recorded point once: a write adds the points
    recorded since the last one as the next ``trajectory/NNNNNN.npz`` (atomically), so a periodic checkpoint
    costs what it adds, not the whole trajectory again (DESIGN §6).

    Args:
        out_dir: the run folder. previous: the trajectory of the run this one continues (``resume=``), written
            first into a folder that does not hold it. in_place: the folder is the one continued
            (``resume=auto``): its chunks before the resume time stay, later ones (a kill between a chunk's
            rename and the checkpoint's) go.
    """

    def __init__(self, out_dir: str | Path, previous: dict | None = None, in_place: bool = False):
        self.out, self.previous, self.in_place = Path(out_dir), previous, in_place
        self.rows: int | None = None  # this run's rows on disk; None: nothing written yet
        self.index = 0

    def write(self, trajectory: dict[str, torch.Tensor], start: float) -> None:
        """Adds the rows of ``trajectory`` (this run's recorded arrays, time first, from the resume time
        ``start``) that are not written yet."""
        if self.rows is None:
            self._begin(start)
            self.rows = 0
        n = int(trajectory["t"].shape[0])
        if n > self.rows:
            self._save({k: v[self.rows :].cpu().numpy() for k, v in trajectory.items()})
        self.rows = max(self.rows, n)

    def _begin(self, start: float) -> None:
        """The folder's trajectory before this run's first point: the continued folder's chunks before
        ``start``, else none but ``previous``'s points before ``start``."""
        legacy = self.out / "trajectory.npz"
        existing = [p for p in _chunks(self.out) if p != legacy]
        if self.in_place:
            for path in existing:
                first = _first_time(path)
                if first is not None and first >= start - 1e-9 * max(1.0, abs(start)):
                    path.unlink()
                else:
                    self.index = int(path.name[:-4]) + 1
            return
        for path in existing + ([legacy] if os.path.lexists(legacy) else []):
            refuse_links(path)
            path.unlink()
        if self.previous is not None:
            keep = self.previous["t"] < start - 1e-9 * max(1.0, abs(start))
            self._save({k: self.previous[k][keep] for k in TRAJECTORY_KEYS})

    def _save(self, arrays: dict[str, np.ndarray]) -> None:
        folder = _chunk_folder(self.out)
        if folder is None:
            folder = self.out / TRAJECTORY_DIR
            folder.mkdir()
        path = folder / f"{self.index:06d}.npz"

        def save(tmp: Path) -> None:
            with open(tmp, "wb") as f:
                np.savez(f, **arrays)

        _atomic(path, save)
        self.index += 1


def read_yaml(path: str | Path) -> object:
    """A run folder's YAML file (``.hydra/*.yaml``) as plain data, or a :class:`RunFolderError` naming it: a file
    that is not a regular one of at most :data:`SMALL_FILE_BYTES`, or one that does not parse (a Python tag such
    as ``!!python/object`` included: OmegaConf's safe loader refuses it)."""
    path = Path(path)
    regular_file(path, SMALL_FILE_BYTES)
    try:
        return OmegaConf.to_container(OmegaConf.load(path), resolve=False)
    except Exception as exc:  # noqa: BLE001 -- yaml's and OmegaConf's errors, unreadable bytes
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise RunFolderError(str(path), f"unreadable YAML ({first[:160]})") from None


def read_results(run_dir: str | Path) -> dict:
    """``results.json`` of a run folder (``null`` where a number was not finite), or refused naming the file."""
    path = Path(run_dir) / "results.json"
    try:
        regular_file(path, SMALL_FILE_BYTES)
        data = json.loads(path.read_text())
    except RunFolderError:
        raise
    except FileNotFoundError:
        raise RunFolderError(str(path), "missing") from None
    except (OSError, ValueError, RecursionError) as exc:  # RecursionError: JSON nested too deep
        raise RunFolderError(str(path), f"damaged ({exc})") from None
    if not isinstance(data, dict) or "metrics" not in data:
        raise RunFolderError(str(path), "not a drcc_torch results file (no metrics)")
    return data


def run_state_from_checkpoint(
    ckpt: dict, device: torch.device | str, dtype: torch.dtype
) -> tuple[RunState, dict[str, torch.Tensor] | None]:
    """The state to continue from and the run's history (``Rollout.history``; ``None`` in checkpoints
    older than it): the run's elements, followed by the frozen-critic ablation's where the checkpoint has them.
    A checkpoint of an earlier version is read through :func:`migrate`; ``ckpt`` is one that
    :func:`read_checkpoint` read and :func:`check_fits` found to fit the experiment."""
    ckpt = migrate(ckpt)
    state = RunState.from_dict(ckpt["run_state"], device=device, dtype=dtype)
    history = ckpt.get("history")
    if "frozen_run_state" in ckpt:
        frozen = RunState.from_dict(ckpt["frozen_run_state"], device=device, dtype=dtype)
        state = state.cat(frozen)
        history = concat(history, ckpt.get("frozen_history"))
    return state, history


def migrate(ckpt: dict, path: str | Path = "checkpoint.pt") -> dict:
    """A checkpoint of any earlier version as :data:`CHECKPOINT_VERSION` writes it (a shallow copy; the one
    place that knows the old formats):

    - before versions: a joint state of four parts (before laws had a state of their own: ``h = ()``), the
      integrals ``q`` without the running cost (it starts at 0), no safeguard counts (none);
    - version 1 held least squares' gain ``Γ`` itself: it becomes the factor ``U`` of ``Γ = UᵀU`` that
      version 2 integrates, refused where ``Γ`` is no longer positive definite;
    - version 2 held a discrete law's state (Adam's moments) beside the joint state, its update count one
      number: it becomes ``h``, the count one per element and follower.

    ``path``: the file its refusals name."""
    version = ckpt.get("version", 1)
    if version == CHECKPOINT_VERSION:
        return ckpt
    out = dict(ckpt)
    for key in ("run_state", "frozen_run_state"):
        if key in out:
            out[key] = _migrated_state(dict(out[key]), version, f"{path}: {key}")
    out["version"] = CHECKPOINT_VERSION
    return out


def _migrated_state(d: dict, version: int, where: str) -> dict:
    y = list(d["y"])
    if len(y) == 4:
        y.append([])
    if y[3].shape[-1] == 2:
        y[3] = torch.cat((y[3], torch.zeros_like(y[3][..., :1])), -1)
    d.setdefault("clipped", d["track_max"].new_zeros(0))
    law = list(y[4])
    if version < 2 and law:
        gain = law[0]
        if gain.ndim < 2 or gain.shape[-1] != gain.shape[-2]:
            raise RunFolderError(
                where, f"its learning law's gain {tuple(gain.shape)} is not square: damaged"
            )
        factor, info = torch.linalg.cholesky_ex(0.5 * (gain + gain.mT), upper=True)
        if bool((info != 0).any()):
            raise RunFolderError(
                where,
                "its learning law's gain is not positive definite (saved by a version "
                "that integrated the gain itself, which could lose it): start a new run",
            )
        law[0] = factor
    opt = list(d.pop("opt", ()))
    if opt:  # Adam's (m, v, count): the count (0-d) one per element and follower, (B, N, 1)
        m, v, count = opt
        law = [m, v, count.expand(*m.shape[:-1], 1).clone()]
    y[4] = law
    d["y"] = y
    return d
