"""TensorBoard logging of a run: per-follower scalars while it runs, figures and hparams at the end.

Tags (cleanrl-style groups): ``consensus/agent{i}`` (‖E_i‖), ``tracking/agent{i}`` (‖x_i − x0‖),
``critic/agent{i}/{basis}`` (every weight; ``/norm`` for critics of more than 32), ``control/agent{i}`` (``u_i``; ``/u{j}`` when ``m > 1``),
``hjb/agent{i}`` (residual (22)). With ``B > 1`` each tag gets a ``/mean`` over the batch plus
``/b{k}`` for the first ``max_elements`` elements. The global step is the simulated time in milliseconds
(:func:`time_step`), so runs with different ``sim.dt`` share one axis; figures and the ``final/*`` scalars
sit at the run's last step.
"""

from __future__ import annotations

import re

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import torch
from tensorboard.compat.proto.summary_pb2 import Summary
from tensorboard.plugins.scalar import metadata as scalar_metadata
from torch.utils.tensorboard import SummaryWriter
from torch.utils.tensorboard.summary import hparams as hparams_summary

from drcc_torch.sim.field import Signals
from drcc_torch.errors import ConfigError

if TYPE_CHECKING:
    from drcc_torch.sim.rollout import Rollout

__all__ = [
    "Logger",
    "TensorBoardLogger",
    "NullLogger",
    "FigureWriter",
    "MAX_WEIGHTS",
    "followers_layout",
]

MAX_WEIGHTS = (
    32  # critics with more parameters log ``critic/agent{i}/norm`` instead of every weight
)


class Logger:
    """What a run calls on its logger (the ``logger`` group's ``_target_`` builds a subclass): scalars at each
    recorded point, the figures and hparams at the end. Every method does nothing here."""

    def __call__(self, step: int, t: float, y: tuple, signals: Signals) -> None:
        return None

    def figures(self, images: dict, t: float) -> None:
        return None

    def hparams(self, hparams: dict, metrics: dict) -> None:
        return None

    def compared(self, rollout: "Rollout") -> None:
        return None

    def close(self) -> None:
        return None


class NullLogger(Logger):
    """``logger=none``: does nothing; takes the run-time arguments of :class:`TensorBoardLogger` (the
    ``_partial_`` logger group's call) and ignores them."""

    def __init__(
        self,
        log_dir: str | Path | None = None,
        basis: Sequence[str] | None = None,
        t_final: float = float("inf"),
    ) -> None:
        return None


def _add_images(writer: SummaryWriter, images: dict, t: float) -> None:
    """``images`` (``name ->`` :class:`~drcc_torch.workflow.plots.Drawn`) as ``figures/NAME`` at time ``t``."""
    for name, drawn in images.items():
        (height, width), png = drawn.size, drawn.png
        image = Summary.Image(height=height, width=width, colorspace=4, encoded_image_string=png)
        writer._get_file_writer().add_summary(
            Summary(value=[Summary.Value(tag=f"figures/{name}", image=image)]), time_step(t)
        )


class FigureWriter:
    """A run's figures added to the TensorBoard events of its folder after the run (an event file of their own
    beside the run's, which TensorBoard reads as one run): :mod:`~drcc_torch.workflow.draw`."""

    def __init__(self, log_dir: str | Path) -> None:
        self.writer = SummaryWriter(log_dir=str(log_dir))

    def figures(self, images: dict, t: float) -> None:
        _add_images(self.writer, images, t)

    def __enter__(self) -> "FigureWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.writer.close()


def time_step(t: float) -> int:
    """TensorBoard's global step of simulated time ``t``: milliseconds (recorded points closer than 1 ms,
    e.g. ``sim.dt=1e-4 sim.log_every=1``, share a step)."""
    return int(round(1000.0 * t))


#: the CUSTOM SCALARS tab's charts, each with every follower's curve: (title, the tags' group, what follows
#: ``agent{i}``); with ``B > 1`` the curves are the batch means
_FOLLOWER_CHARTS = (
    ("tracking error ‖x_i − x_0‖", "tracking", ""),
    ("consensus error ‖E_i‖ (3)", "consensus", ""),
    ("control u_i (21)", "control", "(/u[0-9]+)?"),
    ("HJB residual e_i (22)", "hjb", ""),
)


def followers_layout(basis: Sequence[str] | None = None) -> dict[str, dict[str, list]]:
    """TensorBoard's custom-scalars layout (``SummaryWriter.add_custom_scalars``): one chart per quantity with all
    followers in it (the SCALARS tab has one chart per follower), the critic's weights one chart per basis
    function (or the norm, for a network). Tags are regular expressions: ``tracking/agent[0-9]+(/mean)?$``."""
    charts = {
        title: ["Multiline", [f"^{group}/agent[0-9]+{tail}(/mean)?$"]]
        for title, group, tail in _FOLLOWER_CHARTS
    }
    if basis and len(basis) <= MAX_WEIGHTS:
        for name in basis:
            charts[f"critic weight {name}"] = [
                "Multiline",
                [f"^critic/agent[0-9]+/{re.escape(name)}(/mean)?$"],
            ]
    else:  # a network's parameter norm per follower (or its weights w1, w2, …, where it has few)
        charts["critic parameters"] = ["Multiline", ["^critic/agent[0-9]+/(norm|w[0-9]+)(/mean)?$"]]
    return {
        "followers side by side": charts,
        "learned vs frozen vs baselines": {
            "worst tracking error max_i ‖x_i − x_0‖ (batch mean)": [
                "Multiline",
                ["^compare/tracking/"],
            ]
        },
    }


#: what each group of tags shows, as TensorBoard's tag descriptions (the step axis is simulated time in ms)
DESCRIPTIONS = {
    "consensus": "‖E_i‖, follower i's local neighbourhood consensus error (3), in the system's state units",
    "tracking": "‖x_i − x_0‖, follower i's distance to the leader, in the system's state units",
    "critic": "a weight of follower i's critic V̂_i (18), named by its basis function (a network: its norm)",
    "control": "u_i (21), follower i's control as the plant receives it, in the system's input units",
    "hjb": "e_i (22), follower i's Hamiltonian residual",
    "compare": "the worst follower's ‖x_i − x_0‖, mean over the batch: the learned critic, the frozen initial "
    "critic and each baseline on the same scenarios",
}
#: appended to every description
STEP_NOTE = " — step = simulated time in milliseconds."


def _value(tag: str, value: float, described: bool) -> Summary.Value:
    """A scalar ``Summary.Value``; ``described``: with its group's description (the tag's first event)."""
    if not described:
        return Summary.Value(tag=tag, simple_value=value)
    meta = scalar_metadata.create_summary_metadata(
        display_name=tag, description=DESCRIPTIONS[tag.split("/", 1)[0]] + STEP_NOTE
    )
    return Summary.Value(tag=tag, simple_value=value, metadata=meta)


class TensorBoardLogger(Logger):
    """Writes to ``log_dir``; call it as the run's ``on_log`` callback.

    Args:
        log_dir: the event-file folder (the run folder: TensorBoard names the run after it).
        basis: names of the critic's parameters (``critic/agent{i}/{name}``); ``None`` gives ``w{k}``.
        max_elements: single batch elements logged besides the batch mean when ``B > 1``.
        every: log every ``every``-th recorded point (1: each ``sim.log_every`` steps) and the last one.
        t_final: the run's end time, whose point is always logged.
    """

    def __init__(
        self,
        log_dir: str | Path,
        basis: Sequence[str] | None = None,
        max_elements: int = 4,
        every: int = 1,
        t_final: float = float("inf"),
    ) -> None:
        if isinstance(max_elements, bool) or not isinstance(max_elements, int) or max_elements < 0:
            raise ConfigError(
                "max_elements", f"must be a non-negative integer, got {max_elements!r}"
            )
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise ConfigError("every", f"must be a positive integer, got {every!r}")
        self.writer = SummaryWriter(log_dir=str(log_dir))
        self.basis = list(basis) if basis else None
        self.max_elements = max_elements
        self.every = every
        self.t_final = t_final
        self._calls = 0
        self._described = False
        self.writer.add_custom_scalars(followers_layout(self.basis))

    def _columns(self, B: int) -> list[str]:
        if B == 1:
            return [""]
        return ["/mean"] + [f"/b{k}" for k in range(min(B, self.max_elements))]

    def __call__(self, step: int, t: float, y: tuple, signals: Signals) -> None:
        self._calls += 1
        if (
            self._calls - 1
        ) % self.every and t < self.t_final - 1e-9:  # the last point is always logged
            return
        x, params = y[0], y[1]
        B, N = x.shape[:2]
        first, self._described = not self._described, True
        at = time_step(t)
        groups = {
            "consensus": torch.linalg.vector_norm(signals.error, dim=-1)[..., None],
            "tracking": torch.linalg.vector_norm(x - signals.x0[:, None, :], dim=-1)[..., None],
            # every weight of a small critic; a network's parameter norm (hundreds of weights would swamp the log)
            "critic": params
            if params.shape[-1] <= MAX_WEIGHTS
            else torch.linalg.vector_norm(params, dim=-1, keepdim=True),
            "control": signals.u,
            "hjb": signals.residual[..., None],
        }
        cols = self._columns(B)
        k = len(cols) - 1 if B > 1 else 0
        values = []  # one event per recorded point with all its scalars (what add_scalar writes one event each for)
        for group, v in groups.items():  # v: (B, N, c)
            rows = v if B == 1 else torch.cat((v.mean(0, keepdim=True), v[:k]), 0)
            c = v.shape[-1]
            for col, per_col in zip(cols, rows.cpu().tolist()):
                for i in range(N):
                    for j in range(c):
                        tag = f"{group}/agent{i + 1}{self._suffix(group, j, c)}{col}"
                        values.append(_value(tag, per_col[i][j], first))
        self.writer._get_file_writer().add_summary(Summary(value=values), at)

    def _suffix(self, group: str, j: int, c: int) -> str:
        if group == "critic" and c == 1 and (not self.basis or len(self.basis) != 1):
            return "/norm"
        if group == "critic":
            return "/" + (self.basis[j] if self.basis and len(self.basis) == c else f"w{j + 1}")
        if group == "control" and c > 1:
            return f"/u{j + 1}"
        return ""

    def figures(self, images: dict, t: float) -> None:
        """The run's figures (``name ->`` :class:`~drcc_torch.workflow.plots.Drawn`: its PNG, as the run folder's)
        at simulated time ``t`` (its end)."""
        _add_images(self.writer, images, t)

    def hparams(self, hparams: dict, metrics: dict) -> None:
        """Writes the HPARAMS entry into this run's own event file (not a sub-run, unlike ``add_hparams``)."""
        clean = {
            k: (v if isinstance(v, (int, float, str, bool)) else str(v)) for k, v in hparams.items()
        }
        exp, ssi, sei = hparams_summary(clean, metrics)
        fw = self.writer._get_file_writer()
        for summary in (exp, ssi, sei):
            fw.add_summary(summary)
        last = time_step(self.t_final) if self.t_final < float("inf") else 0
        for k, v in metrics.items():  # at the run's last step, beside its time series
            self.writer.add_scalar(k, v, last)

    def compared(self, rollout: "Rollout") -> None:
        """The worst follower's tracking error over time (mean over the batch) of the learned run, its frozen
        initial critic and each baseline (``compare/tracking/<name>``): one chart in CUSTOM SCALARS, at the
        points the run's own scalars are logged at (every ``every``-th and the last), one event per point."""
        parts = {"learned": rollout, "frozen initial": rollout.frozen, **rollout.baselines}
        parts = {name: part for name, part in parts.items() if part is not None}
        if len(parts) < 2:
            return
        events: dict[int, list] = {}  # time step -> the controllers' values there
        for name, part in parts.items():
            count = part.t.shape[0]
            kept = [k for k in range(count) if k % self.every == 0 or k == count - 1]
            index = torch.tensor(kept, dtype=torch.long, device=part.x.device)
            x, x0 = part.x.index_select(0, index), part.x0.index_select(0, index)
            worst = torch.linalg.vector_norm(x - x0[:, :, None, :], dim=-1).amax(-1)
            curve = worst.double().nan_to_num(nan=float("inf")).mean(-1).tolist()
            tag = f"compare/tracking/{name.replace(' ', '_')}"
            for j, (t, v) in enumerate(zip(part.t[index.cpu()].tolist(), curve)):
                events.setdefault(time_step(t), []).append(_value(tag, v, j == 0))
        fw = self.writer._get_file_writer()
        for step, values in events.items():
            fw.add_summary(Summary(value=values), step)

    def close(self) -> None:
        self.writer.flush()
        self.writer.close()
