"""The table ``train.py`` prints at the end: learned weights beside the known optimum, tracking errors."""

from __future__ import annotations

from collections.abc import Sequence

import torch

from drcc_torch.sim.rollout import Rollout

__all__ = ["summary_table"]


def _fmt(values: Sequence[float], limit: int = 8) -> str:
    shown = ", ".join(f"{v:8.4f}" for v in values[:limit])
    return "[" + shown + (f", … ({len(values)} in all)" if len(values) > limit else "") + "]"


def summary_table(
    rollout: Rollout,
    basis: Sequence[str] | None = None,
    optimum: Sequence[float] | None = None,
    max_rows: int = 8,
) -> str:
    """One row per follower of batch element 0 (and the batch statistics when ``B > 1``)."""
    lines = []
    if basis:
        lines.append("basis: " + ", ".join(basis))
    w = rollout.final_params[0].cpu()
    wide = min(w.shape[-1], 8) + (2 if w.shape[-1] > 8 else 0)
    track = rollout.metrics["tracking_error_final"].cpu()
    settle = rollout.metrics["tracking_error_max_after_settle"].cpu()
    head = f"{'agent':>5}  {'learned weights':<{max(20, 10 * wide)}}"
    if optimum is not None:
        head += f"  {'optimum':<{max(10, 10 * len(optimum))}}  {'max|err|':>9}"
    head += f"  {'‖x_i−x0‖ final':>15}  {'max after settle':>16}"
    frozen = (
        None
        if rollout.frozen is None
        else rollout.frozen.metrics["tracking_error_max_after_settle"].cpu()
    )
    if frozen is not None:
        head += f"  {'frozen critic':>13}"
    lines.append(head)
    for i in range(min(w.shape[0], max_rows)):
        row = f"{i + 1:>5}  {_fmt(w[i].tolist()):<{max(20, 10 * wide)}}"
        if optimum is not None:
            err = (w[i] - torch.as_tensor(optimum, dtype=w.dtype)).abs().max().item()
            row += f"  {_fmt(optimum):<{max(10, 10 * len(optimum))}}  {err:9.2e}"
        row += f"  {track[0, i].item():15.4e}  {settle[0, i].item():16.4e}"
        if frozen is not None:
            row += f"  {frozen[0, i].item():13.4e}"
        lines.append(row)
    if rollout.batch_size > 1:
        ok = ~rollout.diverged.cpu()
        t = track[ok]
        lines.append(
            f"batch of {rollout.batch_size}: {int((~ok).sum())} diverged; final tracking error over the rest: "
            f"mean {t.mean().item() if t.numel() else float('nan'):.3e}, max {t.max().item() if t.numel() else float('nan'):.3e}"
        )
    if frozen is not None:
        learned_worst, frozen_worst = settle.max().item(), frozen.max().item()
        lines.append(
            f"frozen-critic ablation (the same scenarios, critic held at its initial parameters): worst max after "
            f"settle {frozen_worst:.4e} frozen vs {learned_worst:.4e} learned ({frozen_worst / max(learned_worst, 1e-300):.2f}x)"
        )
    lines += comparison(rollout)
    return "\n".join(lines)


#: what :func:`comparison` reports for each controller: (metric, heading), each the worst over the batch
#: elements and followers
COMPARED = (
    ("tracking_error_max_after_settle", "max |x_i−x0| after settle"),
    ("running_cost", "running cost"),
    ("control_peak", "peak |u_i|"),
)


def comparison(rollout: Rollout) -> list[str]:
    """The learned critic beside the frozen initial one and the baselines (``Rollout.baselines``), the
    worst of each :data:`COMPARED` metric; no lines where the run has neither."""
    rows = {"learned": rollout.metrics}
    if rollout.frozen is not None:
        rows["frozen initial"] = rollout.frozen.metrics
    rows.update({name: part.metrics for name, part in rollout.baselines.items()})
    if len(rows) == 1:
        return []

    def worst(metrics: dict, key: str) -> float:
        v = metrics.get(key)
        if v is None or not bool(
            (~v.isnan()).any()
        ):  # none, or none with a value (nan: before settling)
            return float("nan")
        return float(v.double().nan_to_num(nan=float("-inf")).max())

    out = [
        "the same scenarios, worst over elements and followers (baselines: docs/learning.md, "
        '"Baselines"):',
        f"  {'controller':<16}" + "".join(f"  {head:>26}" for _, head in COMPARED),
    ]
    for name, metrics in rows.items():
        out.append(f"  {name:<16}" + "".join(f"  {worst(metrics, k):26.4e}" for k, _ in COMPARED))
    return out
