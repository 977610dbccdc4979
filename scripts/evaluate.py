"""Evaluate a learned policy frozen (learning off) on a new batch and report mean, p95 and max of each metric.

    python scripts/evaluate.py run_dir=outputs/DATE/TIME batch.size=256 init.state=[-1,1] uncertainty.scale=2

The run's own overrides are applied first, then these; the critic parameters are the run's final ones
(of batch element `element=K`, default 0) for every new element. Writes `evaluation.json` to the run folder
(or to `out=FILE`).
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, os.getcwd())

from drcc_torch.workflow.api import compose_config, run_overrides  # noqa: E402
from drcc_torch.workflow.train import fail, frozen_rollout  # noqa: E402
from drcc_torch.workflow.config import apply_runtime, build_experiment  # noqa: E402
from drcc_torch.errors import ConfigError  # noqa: E402
from drcc_torch.workflow.io import read_checkpoint  # noqa: E402


def statistics(metrics: dict, diverged: np.ndarray) -> dict[str, dict[str, float]]:
    """Mean, 95th percentile and max of each metric over all (element, follower) pairs."""
    out = {}
    for key, value in metrics.items():
        v = np.asarray(value.cpu() if hasattr(value, "cpu") else value, dtype=float).ravel()
        out[key] = {"mean": float(v.mean()), "p95": float(np.percentile(v, 95)), "max": float(v.max())}
    out["diverged"] = {"count": int(diverged.sum()), "of": int(diverged.size)}
    return out


def main(argv: list[str]) -> None:
    opts = {a.split("=", 1)[0]: a.split("=", 1)[1] for a in argv if a.split("=", 1)[0] in ("run_dir", "element", "out")}
    overrides = [a for a in argv if a.split("=", 1)[0] not in opts]
    if "run_dir" not in opts:
        print("usage: evaluate.py run_dir=DIR [element=K] [out=FILE] [overrides...]", file=sys.stderr)
        sys.exit(2)
    run_dir = Path(opts["run_dir"])
    try:
        try:
            ckpt = read_checkpoint(run_dir)
        except FileNotFoundError as exc:
            raise ConfigError("run_dir", str(exc)) from None
        previous, dirs = run_overrides(run_dir)
        cfg = compose_config(previous + ["logger=none", "progress=false"] + overrides, dirs)
        apply_runtime(cfg)
        experiment = build_experiment(cfg)
        element = int(opts.get("element", 0))
        params = ckpt["params"]
        if not 0 <= element < params.shape[0]:
            raise ConfigError("element", f"the run has {params.shape[0]} elements, got {element}")
        if params.shape[1:] != experiment.params_init.shape[1:]:
            raise ConfigError("run_dir", f"learned parameters {tuple(params.shape[1:])} do not fit this config")
    except ConfigError as exc:
        fail(exc)
    rollout = frozen_rollout(experiment, params[element])
    stats = statistics(rollout.metrics, rollout.diverged.cpu().numpy())
    B, N = rollout.batch_size, rollout.num_agents
    print(f"frozen policy of {run_dir} (element {element}) on {B} elements x {N} followers, t_final = {float(rollout.t[-1]):g} s")
    print(f"{'metric':<34} {'mean':>12} {'p95':>12} {'max':>12}")
    for key, s in stats.items():
        if key != "diverged":
            print(f"{key:<34} {s['mean']:12.4e} {s['p95']:12.4e} {s['max']:12.4e}")
    print(f"diverged: {stats['diverged']['count']} of {B}")
    out = Path(opts.get("out", run_dir / "evaluation.json"))
    out.write_text(json.dumps({"run_dir": str(run_dir), "element": element, "overrides": overrides, "statistics": stats}, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    main(sys.argv[1:])
