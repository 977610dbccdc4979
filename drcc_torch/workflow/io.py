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


def read_checkpoint(run_dir: str | Path) -> dict:
    """Loads ``checkpoint.pt`` of a run folder (CPU tensors) with ``weights_only=True``: tensors and plain
    data only, so a crafted checkpoint cannot run code; anything else is refused naming the file."""
    path = Path(run_dir) / "checkpoint.pt"
    if not os.path.lexists(path):
        raise FileNotFoundError(f"{run_dir}: no checkpoint.pt (is this a drcc_torch run folder?)")
    regular_file(path)
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise RunFolderError(
            str(path), f"refused: holds more than tensors and plain data ({first[:160]})"
        ) from None
    except (RuntimeError, EOFError, OSError, ValueError, zipfile.BadZipFile) as exc:
        raise RunFolderError(
            str(path), f"damaged or not a checkpoint ({type(exc).__name__})"
        ) from None
    missing = [
        k
        for k in ("config", "params", "run_state", "dt")
        if not isinstance(ckpt, dict) or k not in ckpt
    ]
    if missing:
        raise RunFolderError(str(path), f"not a drcc_torch checkpoint (no {', '.join(missing)})")
    return ckpt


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
    A checkpoint of an earlier version is read through :func:`migrate`."""
    ckpt = migrate(ckpt)
    state = RunState.from_dict(ckpt["run_state"], device=device, dtype=dtype)
    history = ckpt.get("history")
    if "frozen_run_state" in ckpt:
        frozen = RunState.from_dict(ckpt["frozen_run_state"], device=device, dtype=dtype)
        state = state.cat(frozen)
        history = concat(history, ckpt["frozen_history"])
    return state, history


def migrate(ckpt: dict) -> dict:
    """A checkpoint of any earlier version as :data:`CHECKPOINT_VERSION` writes it (a shallow copy; the one
    place that knows the old formats):

    - before versions: a joint state of four parts (before laws had a state of their own: ``h = ()``), the
      integrals ``q`` without the running cost (it starts at 0), no safeguard counts (none);
    - version 1 held least squares' gain ``Γ`` itself: it becomes the factor ``U`` of ``Γ = UᵀU`` that
      version 2 integrates, refused where ``Γ`` is no longer positive definite;
    - version 2 held a discrete law's state (Adam's moments) beside the joint state, its update count one
      number: it becomes ``h``, the count one per element and follower.
    """
    version = ckpt.get("version", 1)
    if version == CHECKPOINT_VERSION:
        return ckpt
    out = dict(ckpt)
    for key in ("run_state", "frozen_run_state"):
        if key in out:
            out[key] = _migrated_state(dict(out[key]), version)
    out["version"] = CHECKPOINT_VERSION
    return out


def _migrated_state(d: dict, version: int) -> dict:
    y = list(d["y"])
    if len(y) == 4:
        y.append([])
    if y[3].shape[-1] == 2:
        y[3] = torch.cat((y[3], torch.zeros_like(y[3][..., :1])), -1)
    d.setdefault("clipped", d["track_max"].new_zeros(0))
    law = list(y[4])
    if version < 2 and law:
        gain = law[0]
        factor, info = torch.linalg.cholesky_ex(0.5 * (gain + gain.mT), upper=True)
        if bool((info != 0).any()):
            raise RunFolderError(
                "checkpoint.pt",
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
