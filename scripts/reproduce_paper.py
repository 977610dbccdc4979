"""Reproduce the paper's simulation (Sec. IV) and study where its method breaks; writes DIR/REPORT.md and figures.

    python scripts/reproduce_paper.py --out reports/paper          # the full study (about 10 minutes, 2 cores)
    python scripts/reproduce_paper.py --out /tmp/quick --quick     # short horizons and batches, for tests

Every number in REPORT.md is written by this script.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

import drcc_torch  # noqa: E402
from drcc_torch.studies.analysis import lqr_gain, min_eigenvalue, settling_time, theorem1_rho, to_reported_order  # noqa: E402
from drcc_torch.workflow.train import frozen_rollout  # noqa: E402
from drcc_torch.workflow.plots import fig_consensus, fig_control, fig_tracking, fig_uncertainty_tracking, fig_weights  # noqa: E402
from drcc_torch.workflow.summary import collect, write_csv  # noqa: E402
from drcc_torch.models.uncertainty import PaperUncertainty, RandomSinusoidalUncertainty  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
# Sec. IV's converged weights as printed, i.e. in the order [E1², E1E2, E2²] that makes them PD (DESIGN §7.1)
REPORTED = np.array([[27.32, 5.73, 67.09], [48.94, 48.54, 55.55], [16.40, 47.03, 64.21]])
REPORTED_OURS = REPORTED[:, [0, 2, 1]]  # in our basis order [E1², E2², E1E2]


def run(overrides: list[str]):
    exp = drcc_torch.compose(["logger=none", "progress=false", *overrides])
    return exp, exp.run()


def np_traj(r, b: int = 0) -> dict[str, np.ndarray]:
    return {k: v[:, b].numpy() if k != "t" else v.numpy() for k, v in r.trajectory().items()}


def tracking(tr: dict) -> np.ndarray:
    return np.linalg.norm(tr["x"] - tr["x0"][:, None, :], axis=-1)


def fmt(v: float, digits: int = 3) -> str:
    return "∞" if not np.isfinite(v) else f"{v:.{digits}g}"


def save(fig, out: Path, name: str, files: list[str]) -> None:
    fig.savefig(out / f"{name}.png", dpi=110)
    plt.close(fig)
    files.append(f"{name}.png")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--quick", action="store_true", help="short horizons and small batches (for tests)")
    args = ap.parse_args()
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    t_start = time.perf_counter()
    T = 4.0 if args.quick else 30.0
    settle = 2.0 if args.quick else 10.0
    robust_T = 3.0 if args.quick else 20.0
    robust_B = 16 if args.quick else 256
    base = [f"sim.t_final={T}", f"metrics.settle_time={settle}"]
    figs: list[str] = []
    md: list[str] = []

    # -- 1. the paper experiment, with and without the uncertainty ---------------------------------
    exp, main_run = run(base)
    _, nominal = run(base + ["uncertainty=none"])
    tr, trn = np_traj(main_run), np_traj(nominal)
    basis = exp.field.critic.basis_names()
    save(fig_tracking(trn["t"], trn["x"], trn["x0"], "Trajectories tracking, nominal plant (Fig. 2)"), out, "fig2_tracking", figs)
    save(fig_consensus(tr["t"], tr["error"]), out, "fig3_consensus_errors", figs)
    save(fig_weights(tr["t"], tr["params"], basis), out, "fig4_critic_weights", figs)
    save(fig_control(tr["t"], tr["u"]), out, "fig5_control_inputs", figs)
    fu = fig_tracking(tr["t"], tr["x"], tr["x0"], "Trajectories tracking with matched uncertainties (Fig. 6)")
    save(fu, out, "fig6_tracking_uncertainty", figs)
    save(fig_uncertainty_tracking(tr["t"], tr["x"], tr["x0"], tr["uncertainty"]), out, "fig6b_tracking_error_uncertainty", figs)

    # -- 2. claims of Sec. IV ------------------------------------------------------------------------
    te, t = tracking(tr), tr["t"]
    after = t >= settle
    ce = np.linalg.norm(tr["error"], axis=-1)
    settle_t = settling_time(t, te, 0.3)
    w_final = main_run.final_params[0].numpy()
    lam = min_eigenvalue(w_final)
    md += [
        "# Reproduction of the paper's simulation (Sec. IV)",
        "",
        f"Written by `python scripts/reproduce_paper.py --out {out}{' --quick' if args.quick else ''}`; every number below comes",
        "from that run. Defaults of `experiment=paper` (docs/defaults.md): initial weights 100, α = 1, RK4 with",
        f"dt = 0.005, horizon {T:g} s, uncertainty `d = 5 sin x1 cos x2` on unless said otherwise.",
        "",
        "## Claims of Section IV",
        "",
        "| claim | paper | measured (follower 1, 2, 3) |",
        "|---|---|---|",
        f"| followers track the leader within 10 s | Fig. 2 | time after which ‖x_i − x0‖ < 0.3 for good: "
        f"{', '.join(fmt(v) for v in settle_t)} s |",
        f"| tracking error after {settle:g} s | small | max ‖x_i − x0‖: {', '.join(fmt(v) for v in te[after].max(0))} |",
        f"| consensus errors converge to a small region after {settle:g} s | Fig. 3 | max ‖E_i‖: "
        f"{', '.join(fmt(v) for v in ce[after].max(0))} |",
    ]
    for i in range(3):
        ours = to_reported_order(w_final[i])
        md.append(
            f"| W{i + 1}c converges to | [{', '.join(f'{v:.2f}' for v in REPORTED[i])}] | "
            f"[{', '.join(f'{v:.2f}' for v in ours)}] (same order [E1², E1E2, E2²]) |"
        )
    md += [
        "",
        "Basis order (DESIGN §7.1): the text gives σ = [E1², E2², E1E2]; read that way the reported W1c = "
        f"[27.32, 5.73, 67.09] has λ_min(P) = {min_eigenvalue(REPORTED[0]):.2f} < 0 (indefinite), read as "
        f"[E1², E1E2, E2²] λ_min(P) = {min_eigenvalue(REPORTED_OURS[0]):.2f}. We keep the text's order and "
        "reorder for the comparison above.",
        "",
        "| follower | λ_min(P) of the learned V̂_i (positive definite if > 0) | λ_min of the reported W_ic (PD reading) |",
        "|---|---|---|",
    ]
    md += [f"| {i + 1} | {lam[i]:.3f} | {min_eigenvalue(REPORTED_OURS[i]):.3f} |" for i in range(3)]

    # -- 3. errata ---------------------------------------------------------------------------------------
    _, literal = run(base + ["leader=paper_literal"])
    exp_ng, no_gamma = run(base + ["learning.include_gamma=false"])
    tl, tg = np_traj(literal), np_traj(no_gamma)
    viol = main_run.metrics["bound_violation_rate"][0].numpy()
    excess = main_run.metrics["bound_excess_max"][0].numpy()
    unc_norm = tr["uncertainty"]
    x_norm = np.linalg.norm(tr["x"], axis=-1)
    viol5 = (unc_norm > 5 * x_norm).mean(0)
    md += [
        "",
        "## Errata (DESIGN §7): what we chose and what it changes",
        "",
        "| item | choice | alternative | measured effect (max ‖x_i − x0‖ after settle, followers 1–3) |",
        "|---|---|---|---|",
        f"| leader (31), §7.2 | consistent `x0,2 = ẋ0,1` | printed sign (`leader=paper_literal`) | "
        f"{', '.join(fmt(v) for v in te[after].max(0))} vs {', '.join(fmt(v) for v in tracking(tl)[after].max(0))} |",
        f"| Γ_i in (22), §7.4 | included | dropped (`learning.include_gamma=false`) | "
        f"{', '.join(fmt(v) for v in te[after].max(0))} vs {', '.join(fmt(v) for v in tracking(tg)[after].max(0))}; "
        f"final weights differ by up to {np.abs(no_gamma.final_params[0].numpy() - w_final).max():.3g} |",
        "| Q, §7.3 | 10 I_2 | 10 I_4 (printed) does not fit a 2-D error | – |",
        "| arm (30), §7.6 | state-space form, −4.905 sin x1 | printed +4.9 sin q | not run: the paper simulates the state-space form |",
        f"| Assumption 1, §7.7 | bound ‖x‖ as printed | 5‖x‖ | share of steps with ‖Π_i‖ > ‖x_i‖: "
        f"{', '.join(f'{v:.1%}' for v in viol)}; largest excess {', '.join(f'{v:.2f}' for v in excess)}; "
        f"with 5‖x‖: {', '.join(f'{v:.1%}' for v in viol5)} |",
        "| graph, §7.8 | directed, d = (0.2, 1.0, 0.8) | – | – |",
    ]

    # -- 4. sensitivity sweep (a Hydra multirun) ---------------------------------------------------------
    sweep_dir = out / "sweep"
    scales = ["1", "5", "10", "30", "50", "100"] if not args.quick else ["10", "100"]
    reported = "[" + ",".join("[" + ",".join(f"{v}" for v in row) + "]" for row in REPORTED_OURS) + "]"
    alphas = ["0.1", "1", "10"] if not args.quick else ["1"]
    sweep_B = 4 if not args.quick else 2
    sweep_T = 15.0 if not args.quick else T
    seeds = ["0", "1"] if not args.quick else ["0"]
    cmd = [
        sys.executable, str(ROOT / "scripts" / "train.py"), "-m", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2",
        f"hydra.sweep.dir={sweep_dir}", f"init.weights={','.join(scales + [reported])}", f"learning.alpha={','.join(alphas)}",
        f"batch.size={sweep_B}", "init.state=[-1,1]", f"seed={','.join(seeds)}", "logger=none", "progress=false",
        f"sim.t_final={sweep_T}", f"metrics.settle_time={settle}",
    ]
    subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=ROOT)
    rows = collect(sweep_dir)
    write_csv(rows, sweep_dir / "summary.csv")
    pooled: dict[tuple[str, str], list] = {}
    for r in rows:  # pool the seeds of each (initial weights, alpha)
        kv = dict(o.split("=", 1) for o in r["overrides"].split())
        w = "reported" if kv["init.weights"].startswith("[") else kv["init.weights"]
        res = json.loads((sweep_dir / r["job"] / "results.json").read_text())
        div = np.asarray(res["diverged"])
        settle_err = np.asarray(res["metrics"]["tracking_error_max_after_settle"]).max(-1)
        pooled.setdefault((w, kv["learning.alpha"]), []).append((div, settle_err))
    table: dict[tuple[str, str], tuple[float, float, float]] = {}
    for key, parts in pooled.items():
        div = np.concatenate([p[0] for p in parts])
        settle_err = np.concatenate([p[1] for p in parts])
        ok = (~div) & (settle_err < 10.0)  # stable: not diverged and still near the leader
        tracked = (ok & (settle_err < 0.3)).mean()
        table[key] = (float(ok.mean()), float(np.median(settle_err[ok])) if ok.any() else np.nan, float(tracked))
    labels = scales + ["reported"]
    md += [
        "",
        "## Sensitivity of law (23): initial weights × learning rate",
        "",
        f"A Hydra multirun (`{sweep_dir.name}/`, `summary.csv` there) of {len(labels) * len(alphas) * len(seeds)} jobs of {sweep_T:g} s:",
        f"initial weights × α × seeds {', '.join(seeds)}, each job a batch of {sweep_B} random initial states in [-1, 1]² drawn",
        f"from its seed ({sweep_B * len(seeds)} runs per cell). *stable*: share of runs that neither diverged nor strayed more than 10",
        "from the leader after the settle time; *error*: median over the stable runs of the worst follower's max",
        "tracking error after the settle time (∞: no stable run); *< 0.3*: share of all runs that stayed within 0.3",
        "of the leader.",
        "",
        "| init.weights | " + " | ".join(f"α = {a}: stable, error, < 0.3" for a in alphas) + " |",
        "|---|" + "---|" * len(alphas),
    ]
    for w in labels:
        cells = [f"{table[(w, a)][0]:.0%}, {fmt(table[(w, a)][1])}, {table[(w, a)][2]:.0%}" for a in alphas if (w, a) in table]
        md.append(f"| {w if w != 'reported' else 'reported W1–W3'} | " + " | ".join(cells) + " |")
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
    xs = np.arange(len(labels))
    for a in alphas:
        ax[0].plot(xs, [table[(w, a)][0] for w in labels], "o-", label=f"α = {a}")
        ax[1].semilogy(xs, [table[(w, a)][1] for w in labels], "o-", label=f"α = {a}")
    for axis, title in zip(ax, ("share of stable runs", "median max tracking error after settle (stable runs)")):
        axis.set_xticks(xs, labels, rotation=30)
        axis.set_xlabel("initial weights")
        axis.set_title(title)
        axis.grid(alpha=0.3)
        axis.legend()
    fig.tight_layout()
    save(fig, out, "sensitivity", figs)

    # -- 5. robustness of the frozen controllers -------------------------------------------------------
    A = np.array([[0.0, 1.0], [-4.905, -0.2]])
    Bm = np.array([[0.0], [0.1]])
    K, P = lqr_gain(A, Bm, 10 * np.eye(2), 0.01 * np.eye(1))
    lc = exp.field.topology.degree_np + exp.field.topology.pinning_np
    lqr_params = torch.tensor(np.stack([[P[0, 0], P[1, 1], 2 * P[0, 1]] for _ in range(3)]) / lc[:, None])
    controllers = {
        "learned (Γ in (22))": main_run.final_params[0],
        "learned nominal (include_gamma=false)": no_gamma.final_params[0],
        f"static u_i = −K E_i, LQR K = [{K[0, 0]:.1f}, {K[0, 1]:.1f}]": lqr_params,
    }
    scales_u = [0.0, 0.5, 1.0, 1.5, 2.0]
    rob = {}
    rob_over = [f"sim.t_final={robust_T}", f"metrics.settle_time={min(settle, robust_T / 2)}", "init.state=[-1,1]", "seed=1"]
    for name, params in controllers.items():
        e1 = drcc_torch.compose(["logger=none", *rob_over, f"batch.size={robust_B * len(scales_u)}"]).replace(
            uncertainty=PaperUncertainty(scale=np.repeat(scales_u, robust_B).tolist()))
        r1 = frozen_rollout(e1, params)
        e2 = drcc_torch.compose(["logger=none", *rob_over, f"batch.size={robust_B}"]).replace(
            uncertainty=RandomSinusoidalUncertainty(robust_B, 3, seed=2))
        r2 = frozen_rollout(e2, params)
        m1 = r1.metrics["tracking_error_max_after_settle"].numpy().max(-1).reshape(len(scales_u), robust_B)
        d1 = r1.diverged.numpy().reshape(len(scales_u), robust_B)
        m2 = r2.metrics["tracking_error_max_after_settle"].numpy().max(-1)
        rob[name] = [(m1[k], d1[k]) for k in range(len(scales_u))] + [(m2, r2.diverged.numpy())]
    conds = [f"{s:g}× paper" for s in scales_u] + ["random sinusoidal ≤ ‖x‖"]
    md += [
        "",
        "## Robustness of the frozen controllers",
        "",
        f"Each controller held fixed (learning off), {robust_B} random initial states in [-1, 1]² per condition, "
        f"{robust_T:g} s; the worst follower's max ‖x_i − x0‖ after {min(settle, robust_T / 2):g} s: mean / p95 / max "
        "(diverged runs counted apart).",
        "",
        "| uncertainty | " + " | ".join(controllers) + " |",
        "|---|" + "---|" * len(controllers),
    ]
    for k, cond in enumerate(conds):
        cells = []
        for name in controllers:
            m, d = rob[name][k]
            ok = m[~d]
            cells.append(f"{ok.mean():.3f} / {np.percentile(ok, 95):.3f} / {ok.max():.3f}" + (f" ({d.sum()} div.)" if d.any() else "") if ok.size else "all diverged")
        md.append(f"| {cond} | " + " | ".join(cells) + " |")
    fig, ax = plt.subplots(figsize=(7, 3.8))
    for name in controllers:
        ax.plot(range(len(conds)), [np.percentile(rob[name][k][0][~rob[name][k][1]], 95) for k in range(len(conds))], "o-", label=name)
    ax.set_xticks(range(len(conds)), conds, rotation=20)
    ax.set_ylabel("p95 max tracking error after settle")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save(fig, out, "robustness", figs)

    # -- 6. Theorem 1 monitor ------------------------------------------------------------------------
    rho = theorem1_rho(tr["error"], tr["params"], q_min=float(torch.linalg.eigvalsh(exp.field.cost.Q).min()))
    md += [
        "",
        "## Theorem 1 monitor",
        "",
        "The smallest ϱ for which condition (11), ϱ² λ_min(Q) ‖E_i‖² ≥ ‖∇V̂_i(E_i)‖², holds for the learned",
        "V̂_i along the run (Theorem 1 needs ϱ < 1):",
        "",
        "| follower | max ϱ over the run | max ϱ after settle | median ϱ |",
        "|---|---|---|---|",
    ]
    md += [f"| {i + 1} | {np.nanmax(rho[:, i]):.2f} | {np.nanmax(rho[after, i]):.2f} | {np.nanmedian(rho[:, i]):.2f} |" for i in range(3)]
    md += [
        "",
        "With λ_min(Q) = 10 and ∇V̂ = 2PE, (11) asks for ‖2P‖ ≤ √10 ϱ, i.e. weights of order 1; the weights",
        "needed to track the leader (and those the paper reports) are of order 10–100, so the condition of",
        "Theorem 1 does not hold for them: the theorem does not cover the paper's own simulation.",
    ]
    fig, ax = plt.subplots(figsize=(7, 3.2))
    for i in range(3):
        ax.semilogy(t, rho[:, i], lw=1, label=f"follower {i + 1}")
    ax.axhline(1.0, color="k", ls="--", lw=1, label="ϱ = 1")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("smallest ϱ in (11)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save(fig, out, "theorem1_rho", figs)

    took = time.perf_counter() - t_start
    md += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figs]
    md += ["", f"The script took {took:.0f} s on this machine ({torch.get_num_threads()} torch thread per process, 2 joblib workers).", ""]
    (out / "REPORT.md").write_text("\n".join(md))
    print("\n".join(md))


if __name__ == "__main__":
    main()
