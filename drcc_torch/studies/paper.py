"""Reproduce the paper's simulation (Sec. IV) and study where its method breaks; writes DIR/REPORT.md and figures.

One function per section of the report: :func:`claims_section`, :func:`verdicts_section`,
:func:`errata_section`, :func:`sensitivity_section`, the statistics study
(:func:`~drcc_torch.studies.statistics.statistics_section`: Monte Carlo against the baselines, region of
attraction, uncertainty up to the failure point, model error, time step), :func:`theorem1_section`,
:func:`learning_section` and :func:`figures_section`, after :func:`header`; :func:`main` runs them in that
order. The sensitivity sweep is a Hydra multirun of ``python -m drcc_torch`` (= ``scripts/train.py``).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
import torch  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

import drcc_torch  # noqa: E402
from drcc_torch.models.cost import Cost  # noqa: E402
from drcc_torch.sim.experiment import Experiment  # noqa: E402
from drcc_torch.sim.rollout import Rollout  # noqa: E402
from drcc_torch.studies.analysis import (  # noqa: E402
    min_eigenvalue,
    settling_time,
    theorem1_rho,
    to_reported_order,
)
from drcc_torch.workflow.plots import (  # noqa: E402
    fig_consensus,
    fig_control,
    fig_tracking,
    fig_uncertainty_tracking,
    fig_weights,
)
from drcc_torch.workflow.style import (  # noqa: E402
    DIVERGED,
    bar_style,
    layout,
    panel_height,
    panels,
    save_figure,
    scale_axis,
    series_style,
    styled,
)
from drcc_torch.workflow.summary import collect, write_csv  # noqa: E402
from drcc_torch.studies.statistics import statistics_section  # noqa: E402
from drcc_torch.workflow.train import plot_units  # noqa: E402
from drcc_torch.workflow.usage import reproduce_parser  # noqa: E402

__all__ = [
    "Plan",
    "QUICK",
    "Figures",
    "PaperRuns",
    "run_paper",
    "draw_paper_figures",
    "header",
    "claims_section",
    "errata_section",
    "sensitivity_section",
    "theorem1_section",
    "learning_section",
    "figures_section",
    "verdict",
    "main",
]

# Sec. IV's converged weights as printed, i.e. in the order [E1², E1E2, E2²] that makes them PD (DESIGN §7.1)
REPORTED = np.array([[27.32, 5.73, 67.09], [48.94, 48.54, 55.55], [16.40, 47.03, 64.21]])
REPORTED_OURS = REPORTED[:, [0, 2, 1]]  # in our basis order [E1², E2², E1E2]
TRACKED = 0.3  # "tracks the leader": ‖x_i − x0‖ below this
STRAYED = 10.0  # the sweep's "unstable": further than this from the leader after the settle time


@dataclass(frozen=True)
class Plan:
    """Horizons and sizes of the study: the full one by default, :data:`QUICK` for tests."""

    quick: bool = False
    t_final: float = 30.0
    settle: float = 10.0
    sweep_weights: tuple[str, ...] = ("1", "5", "10", "30", "50", "100")
    sweep_alphas: tuple[str, ...] = ("0.1", "1", "10")
    sweep_seeds: tuple[str, ...] = ("0", "1")
    sweep_batch: int = 4
    sweep_t_final: float = 15.0

    @property
    def overrides(self) -> list[str]:
        """The horizon and settle time of the paper runs."""
        return [f"sim.t_final={self.t_final}", f"metrics.settle_time={self.settle}"]


QUICK = Plan(
    quick=True,
    t_final=4.0,
    settle=2.0,
    sweep_weights=("10", "100"),
    sweep_alphas=("1",),
    sweep_seeds=("0",),
    sweep_batch=2,
    sweep_t_final=4.0,
)


class Figures:
    """The study's figures, saved into ``out`` (:func:`~drcc_torch.workflow.style.save_figure`: PNG at 200 dpi and
    PDF) and listed by the report in the order drawn."""

    def __init__(self, out: Path) -> None:
        self.out = out
        self.names: list[str] = []

    def save(self, fig: Figure, name: str) -> None:
        self.names.append(save_figure(fig, self.out, name))


@dataclass
class PaperRuns:
    """The runs several sections read, and batch element 0 of the first two as numpy trajectories."""

    experiment: Experiment  # experiment=paper at the plan's horizon
    main: Rollout  # with the uncertainty d = 5 sin x1 cos x2
    nominal: Rollout  # uncertainty=none
    no_gamma: Rollout  # learning.include_gamma=false
    traj: dict[str, np.ndarray]  # of main
    nominal_traj: dict[str, np.ndarray]


# ---------------------------------------------------------------------------------------------- helpers
def compose(overrides: Sequence[str]) -> Experiment:
    """``drcc_torch.compose`` without logger or progress bar."""
    return drcc_torch.compose(["logger=none", "progress=false", *overrides])


def trajectory(rollout: Rollout, b: int = 0) -> dict[str, np.ndarray]:
    """Batch element ``b`` of a run's recorded arrays, time first."""
    keys = ("x", "x0", "error", "u", "params", "uncertainty", "bound")
    return {
        "t": rollout.t.cpu().numpy(),
        **{k: getattr(rollout, k)[:, b].cpu().numpy() for k in keys},
    }


def tracking(traj: dict[str, np.ndarray]) -> np.ndarray:
    """``‖x_i − x0‖``, ``(T, N)``."""
    return np.linalg.norm(traj["x"] - traj["x0"][:, None, :], axis=-1)


def settled_tracking(traj: dict[str, np.ndarray], settle: float) -> np.ndarray:
    """Each follower's max ``‖x_i − x0‖`` from ``settle`` on."""
    return tracking(traj)[traj["t"] >= settle].max(0)


def fmt(v: float, digits: int = 3) -> str:
    return "∞" if not np.isfinite(v) else f"{v:.{digits}g}"


def join(values: Sequence[float] | np.ndarray, form: Callable[[float], str] = fmt) -> str:
    """``values`` written by ``form``, comma separated."""
    return ", ".join(form(v) for v in values)


def cost_of(experiment: Experiment) -> Cost:
    """The cost weights the experiment was composed with (its ``cost`` config)."""
    spec = experiment.config["cost"]
    system = experiment.field.system
    return Cost.from_spec(
        spec["Q"], spec["R_self"], spec["R_neighbor"], system.state_dim, system.input_dim
    )


# ---------------------------------------------------------------------------------------------- the runs
def run_paper(plan: Plan) -> PaperRuns:
    """The paper experiment with and without the uncertainty, and without ``Γ_i`` in (22)."""
    experiment = compose(plan.overrides)
    main = experiment.run()
    nominal = compose([*plan.overrides, "uncertainty=none"]).run()
    no_gamma = compose([*plan.overrides, "learning.include_gamma=false"]).run()
    return PaperRuns(experiment, main, nominal, no_gamma, trajectory(main), trajectory(nominal))


def draw_paper_figures(runs: PaperRuns, figures: Figures) -> None:
    """Figs. 2–6 of the paper from our runs (Fig. 2 from the nominal plant)."""
    tr, trn = runs.traj, runs.nominal_traj
    basis = runs.experiment.field.critic.basis_names()
    nominal_title = "Trajectories tracking, nominal plant (Fig. 2)"
    figures.save(
        fig_tracking(trn["t"], trn["x"], trn["x0"], nominal_title, plot_units(runs.experiment)[0]),
        "fig2_tracking",
    )
    state_units, input_units = plot_units(runs.experiment)
    figures.save(
        fig_consensus(
            tr["t"], tr["error"], "Local neighbourhood consensus errors (Fig. 3)", state_units
        ),
        "fig3_consensus_errors",
    )
    figures.save(
        fig_weights(
            tr["t"],
            tr["params"],
            basis,
            "Critic weights, the paper's learning law (Fig. 4)",
            reference=REPORTED_OURS,
            reference_label="converged weights reported in Sec. IV",
        ),
        "fig4_critic_weights",
    )
    figures.save(
        fig_control(tr["t"], tr["u"], "Control inputs (Fig. 5)", input_units), "fig5_control_inputs"
    )
    title = "Trajectories tracking with matched uncertainties (Fig. 6)"
    figures.save(
        fig_tracking(tr["t"], tr["x"], tr["x0"], title, state_units), "fig6_tracking_uncertainty"
    )
    figures.save(
        fig_uncertainty_tracking(
            tr["t"],
            tr["x"],
            tr["x0"],
            tr["uncertainty"],
            tr.get("bound"),
            "Tracking error, and the matched uncertainty over its bound (Fig. 6)",
        ),
        "fig6b_tracking_error_uncertainty",
    )


# ---------------------------------------------------------------------------------------------- sections
def header(plan: Plan, out: Path) -> list[str]:
    """The report's title and what it was run with."""
    return [
        "# Reproduction of the paper's simulation (Sec. IV)",
        "",
        f"Written by `python scripts/reproduce_paper.py --out {out}{' --quick' if plan.quick else ''}`; every number below comes",
        "from that run. Defaults of `experiment=paper` (docs/defaults.md): initial weights 100, α = 1, RK4 with",
        f"dt = 0.005, horizon {plan.t_final:g} s, uncertainty `d = 5 sin x1 cos x2` on unless said otherwise.",
    ]


def verdict(learned: bool, frozen: bool) -> str:
    """A claim's verdict from whether the learned run and the frozen initial critic satisfy it."""
    if not learned:
        return "not reproduced"
    return "reproduced only by the initial weights" if frozen else "reproduced"


def claims_section(runs: PaperRuns, plan: Plan) -> list[str]:
    """Sec. IV's claims against the run — and against the same run with the critic frozen at its initial
    weights (the ablation), which decides whether learning reproduces a claim: tracking, consensus,
    converged weights and their definiteness."""
    tr, settle = runs.traj, plan.settle
    fz = trajectory(runs.main.frozen)
    after = tr["t"] >= settle
    w_final = runs.main.final_params[0].cpu().numpy()
    lam = min_eigenvalue(w_final)
    settled = {k: settling_time(v["t"], tracking(v), TRACKED) for k, v in (("l", tr), ("f", fz))}
    error = {k: settled_tracking(v, settle) for k, v in (("l", tr), ("f", fz))}
    consensus = {
        k: np.linalg.norm(v["error"], axis=-1)[after].max(0) for k, v in (("l", tr), ("f", fz))
    }
    md = [
        "",
        "## Claims of Section IV",
        "",
        "Each claim against our run and against the same run with the critic frozen at its initial weights",
        f"(`init.weights` {runs.experiment.params_init[0, 0, 0].item():g}, the frozen-critic ablation of every run): a claim the frozen",
        "critic meets as well is reproduced by the initial weights, not by learning.",
        "",
        "| claim | paper | measured (follower 1, 2, 3) | frozen initial critic | verdict |",
        "|---|---|---|---|---|",
        f"| followers track the leader within 10 s | Fig. 2 | time after which ‖x_i − x0‖ < {TRACKED} for good: "
        f"{join(settled['l'])} s | {join(settled['f'])} s | "
        f"{verdict(bool((settled['l'] <= 10).all()), bool((settled['f'] <= 10).all()))} |",
        f"| tracking error after {settle:g} s | small | max ‖x_i − x0‖: {join(error['l'])} | {join(error['f'])} | "
        f"{verdict(bool((error['l'] < TRACKED).all()), bool((error['f'] < TRACKED).all()))} |",
        f"| consensus errors converge to a small region after {settle:g} s | Fig. 3 | max ‖E_i‖: "
        f"{join(consensus['l'])} | {join(consensus['f'])} | "
        f"{verdict(bool((consensus['l'] < TRACKED).all()), bool((consensus['f'] < TRACKED).all()))} |",
    ]
    two = "{:.2f}".format
    md += [
        f"| W{i + 1}c converges to | [{join(REPORTED[i], two)}] | [{join(to_reported_order(w_final[i]), two)}] "
        f"(same order [E1², E1E2, E2²]) | [{join(to_reported_order(runs.experiment.params_init[0, i].cpu().numpy()), two)}] | "
        f"{verdict(bool(np.abs(to_reported_order(w_final[i]) - REPORTED[i]).max() < 0.1 * np.abs(REPORTED[i]).max()), False)} |"
        for i in range(3)
    ]
    travel = runs.main.metrics["weight_travel"][0].cpu().numpy()
    md += [
        "",
        f"The weights travel {join(travel)} from their initial {runs.experiment.params_init[0, 0, 0].item():g} over the run. "
        "Why learning cannot do more here: with a moving leader the paper's cost does not vanish at consensus "
        "(each arm needs |u| ≈ 40 to follow the leader), so its integral — the value the critic approximates — is "
        "infinite and no converged W*_ic exists; (23) slows down because Φ_i → 0 as the errors settle, not because "
        "it solves the HJB equation (docs/learning.md, and the learning section below).",
    ]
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
    return md + [
        f"| {i + 1} | {lam[i]:.3f} | {min_eigenvalue(REPORTED_OURS[i]):.3f} |" for i in range(3)
    ]


def errata_section(runs: PaperRuns, plan: Plan) -> list[str]:
    """DESIGN §7's choices and what the alternatives change (runs the printed leader (31))."""
    tr, settle = runs.traj, plan.settle
    literal_run = compose([*plan.overrides, "leader=paper_literal"]).run()
    literal = trajectory(literal_run)
    literal_eig = literal_run.metrics["value_min_eig"][0].cpu().numpy()
    ours = join(settled_tracking(tr, settle))
    metrics = runs.main.metrics
    viol = metrics["bound_violation_rate"][0].cpu().numpy()
    excess = metrics["bound_excess_max"][0].cpu().numpy()
    viol5 = (tr["uncertainty"] > 5 * np.linalg.norm(tr["x"], axis=-1)).mean(0)
    weight_change = np.abs(
        runs.no_gamma.final_params[0].cpu().numpy() - runs.main.final_params[0].cpu().numpy()
    ).max()
    pct = "{:.1%}".format
    return [
        "",
        "## Errata (DESIGN §7): what we chose and what it changes",
        "",
        "| item | choice | alternative | measured effect (max ‖x_i − x0‖ after settle, followers 1–3) |",
        "|---|---|---|---|",
        f"| leader (31), §7.2 | consistent `x0,2 = ẋ0,1` | printed sign (`leader=paper_literal`) | "
        f"{ours} vs {join(settled_tracking(literal, settle))}: the learned critic turns indefinite, smallest "
        f"eigenvalue of P(θ_i) over the run {join(literal_eig)} (`value_min_eig`), and the policy drives the arm away |",
        f"| Γ_i in (22), §7.4 | included | dropped (`learning.include_gamma=false`) | "
        f"{ours} vs {join(settled_tracking(trajectory(runs.no_gamma), settle))}; "
        f"final weights differ by up to {weight_change:.3g} |",
        "| Q, §7.3 | 10 I_2 | 10 I_4 (printed) does not fit a 2-D error | – |",
        "| arm (30), §7.6 | state-space form, −4.905 sin x1 | printed +4.9 sin q | not run: the paper simulates the state-space form |",
        f"| Assumption 1, §7.7 | bound ‖x‖ as printed | 5‖x‖ | share of steps with ‖Π_i‖ > ‖x_i‖: "
        f"{join(viol, pct)}; largest excess {join(excess, '{:.2f}'.format)}; with 5‖x‖: {join(viol5, pct)} |",
        "| graph, §7.8 | directed, d = (0.2, 1.0, 0.8) | – | – |",
    ]


def run_sweep(plan: Plan, sweep_dir: Path) -> list[dict]:
    """The Hydra multirun initial weights × α × seeds (``python -m drcc_torch -m``); its summary rows."""
    reported = (
        "[" + ",".join("[" + ",".join(f"{v}" for v in row) + "]" for row in REPORTED_OURS) + "]"
    )
    cmd = [
        sys.executable,
        "-m",
        "drcc_torch",
        "-m",
        "hydra/launcher=batched",  # one batched program (equal to 1e-12)
        f"hydra.sweep.dir={sweep_dir.resolve()}",
        f"init.weights={','.join([*plan.sweep_weights, reported])}",
        f"learning.alpha={','.join(plan.sweep_alphas)}",
        f"batch.size={plan.sweep_batch}",
        "init.state=[-1,1]",
        f"seed={','.join(plan.sweep_seeds)}",
        "logger=none",
        "progress=false",
        f"sim.t_final={plan.sweep_t_final}",
        f"metrics.settle_time={plan.settle}",
        "overwrite=true",  # a study run again writes over its sweep
    ]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    rows = collect(sweep_dir)
    write_csv(rows, sweep_dir / "summary.csv")
    bad = [r for r in rows if r["status"] != "complete"]
    if bad:
        raise RuntimeError(
            f"the sweep in {sweep_dir} has jobs that did not complete: "
            + "; ".join(f"{r['job']}: {r['status']} ({r['reason']})" for r in bad)
        )
    return rows


def pool_sweep(
    rows: list[dict], sweep_dir: Path
) -> dict[tuple[str, str], tuple[float, float, float]]:
    """Per (initial weights, α), the seeds pooled: share stable, median settled error of the stable runs,
    share tracked."""
    pooled: dict[tuple[str, str], list[tuple[np.ndarray, np.ndarray]]] = {}
    for r in rows:
        kv = dict(o.split("=", 1) for o in r["overrides"].split())
        w = "reported" if kv["init.weights"].startswith("[") else kv["init.weights"]
        res = json.loads((sweep_dir / r["job"] / "results.json").read_text())
        settle_err = np.asarray(res["metrics"]["tracking_error_max_after_settle"], dtype=float).max(
            -1
        )  # null: nan
        pooled.setdefault((w, kv["learning.alpha"]), []).append(
            (np.asarray(res["diverged"]), settle_err)
        )
    table = {}
    for key, parts in pooled.items():
        div = np.concatenate([p[0] for p in parts])
        settle_err = np.concatenate([p[1] for p in parts])
        ok = (~div) & (settle_err < STRAYED)
        median = float(np.median(settle_err[ok])) if ok.any() else np.nan
        table[key] = (float(ok.mean()), median, float((ok & (settle_err < TRACKED)).mean()))
    return table


def draw_sensitivity(
    table: dict[tuple[str, str], tuple[float, float, float]],
    labels: list[str],
    alphas: Sequence[str],
    figures: Figures,
) -> None:
    """Share of stable runs and their median error per initial weights (categories: grouped bars, one per α)."""
    fig, ax = panels(2)
    xs = np.arange(len(labels))
    width = 0.8 / len(alphas)
    for k, a in enumerate(alphas):
        at = xs + (k - (len(alphas) - 1) / 2) * width
        ax[0].bar(at, [table[(w, a)][0] for w in labels], width, label=f"α = {a}", **bar_style(k))
        ax[1].bar(at, [table[(w, a)][1] for w in labels], width, label=f"α = {a}", **bar_style(k))
    scale_axis(ax[1], np.array([table[(w, a)][1] for w in labels for a in alphas]))
    for axis, title in zip(
        ax, ("share of stable runs", "median max tracking error after settle (stable runs)")
    ):
        axis.set_xticks(xs, labels, rotation=30)
        axis.set_xlabel("initial weights")
        axis.set_title(title)
        axis.grid(alpha=0.3, axis="y")
    handles, names = ax[0].get_legend_handles_labels()
    layout(
        fig, panel_height(fig.get_figwidth(), 2.2), None, handles if len(alphas) > 1 else (), names
    )
    figures.save(fig, "sensitivity")


def sensitivity_section(plan: Plan, out: Path, figures: Figures) -> list[str]:
    """Law (23)'s sensitivity to the initial weights and the learning rate, from a Hydra multirun."""
    sweep_dir = out / "sweep"
    table = pool_sweep(run_sweep(plan, sweep_dir), sweep_dir)
    labels, alphas, seeds = [*plan.sweep_weights, "reported"], plan.sweep_alphas, plan.sweep_seeds
    md = [
        "",
        "## Sensitivity of law (23): initial weights × learning rate",
        "",
        f"A Hydra multirun (`{sweep_dir.name}/`, `summary.csv` there) of {len(labels) * len(alphas) * len(seeds)} jobs "
        f"of {plan.sweep_t_final:g} s:",
        f"initial weights × α × seeds {', '.join(seeds)}, each job a batch of {plan.sweep_batch} random initial states "
        "in [-1, 1]² drawn",
        f"from its seed ({plan.sweep_batch * len(seeds)} runs per cell). *stable*: share of runs that neither diverged "
        f"nor strayed more than {STRAYED:g}",
        "from the leader after the settle time; *error*: median over the stable runs of the worst follower's max",
        f"tracking error after the settle time (∞: no stable run); *< {TRACKED}*: share of all runs that stayed within "
        f"{TRACKED}",
        "of the leader.",
        "",
        "| init.weights | "
        + " | ".join(f"α = {a}: stable, error, < {TRACKED}" for a in alphas)
        + " |",
        "|---|" + "---|" * len(alphas),
    ]
    for w in labels:
        cells = [table[(w, a)] for a in alphas if (w, a) in table]
        text = [f"{stable:.0%}, {fmt(error)}, {tracked:.0%}" for stable, error, tracked in cells]
        md.append(f"| {w if w != 'reported' else 'reported W1–W3'} | " + " | ".join(text) + " |")
    draw_sensitivity(table, labels, alphas, figures)
    return md


def theorem1_section(runs: PaperRuns, plan: Plan, figures: Figures) -> list[str]:
    """The smallest ϱ of condition (11) along the run, against Theorem 1's ϱ < 1."""
    tr = runs.traj
    q_min = float(np.linalg.eigvalsh(cost_of(runs.experiment).Q.numpy()).min())
    rho = theorem1_rho(tr["error"], tr["params"], q_min=q_min)
    after = tr["t"] >= plan.settle
    md = [
        "",
        "## Theorem 1 monitor",
        "",
        "The smallest ϱ for which condition (11), ϱ² λ_min(Q) ‖E_i‖² ≥ ‖∇V̂_i(E_i)‖², holds for the learned",
        "V̂_i along the run (Theorem 1 needs ϱ < 1):",
        "",
        "| follower | max ϱ over the run | max ϱ after settle | median ϱ |",
        "|---|---|---|---|",
    ]
    md += [
        f"| {i + 1} | {np.nanmax(rho[:, i]):.2f} | {np.nanmax(rho[after, i]):.2f} | {np.nanmedian(rho[:, i]):.2f} |"
        for i in range(rho.shape[1])
    ]
    md += [
        "",
        f"With λ_min(Q) = {q_min:g} and ∇V̂ = 2PE, (11) asks for ‖2P‖ ≤ √{q_min:g} ϱ, i.e. weights of order 1; the weights",
        "needed to track the leader (and those the paper reports) are of order 10–100, so the condition of",
        "Theorem 1 does not hold for them: the theorem does not cover the paper's own simulation.",
    ]
    fig, (ax,) = panels(1)
    for i in range(rho.shape[1]):
        ax.semilogy(
            tr["t"],
            rho[:, i],
            lw=1,
            label=f"follower {i + 1}",
            **series_style(i, rho.shape[1], len(tr["t"])),
        )
    ax.axhline(1.0, color="k", ls="--", lw=1, label="ϱ = 1")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("smallest ϱ in (11)")
    ax.grid(alpha=0.3, which="both")
    layout(fig, panel_height(fig.get_figwidth(), 2.2), None, *ax.get_legend_handles_labels())
    figures.save(fig, "theorem1_rho")
    return md


def verdicts_section(runs: PaperRuns, plan: Plan) -> list[str]:
    """One verdict per theorem, condition and assumption of the paper, each with the number it rests on (the
    main run, batch element 0)."""
    tr, m = runs.traj, runs.main.metrics
    q_min = float(np.linalg.eigvalsh(cost_of(runs.experiment).Q.numpy()).min())
    rho = theorem1_rho(tr["error"], tr["params"], q_min=q_min)
    after = tr["t"] >= plan.settle
    consensus = np.linalg.norm(tr["error"], axis=-1)[after]  # (T, N)
    late = tr["t"] >= tr["t"][-1] - 0.25 * (tr["t"][-1] - plan.settle)
    late_consensus = np.linalg.norm(tr["error"], axis=-1)[late].max(0)
    pi = tr["uncertainty"][after]
    violations = m["bound_violation_rate"][0].cpu().numpy()
    excess = m["bound_excess_max"][0].cpu().numpy()
    rho_max = np.nanmax(rho)
    return [
        "",
        "## Verdicts per theorem",
        "",
        "| statement | what it needs or says | measured (main run) | verdict |",
        "|---|---|---|---|",
        f"| Assumption 1: ‖Π_i(x_i)‖ ≤ Π̄_i(x_i) | the uncertainty within its bound at every step | "
        f"share of steps violated {join(violations)}, largest excess {join(excess)} | "
        f"{'holds' if (violations == 0).all() else 'fails with the printed bound Π̄ = ‖x‖ (DESIGN §7.7; uncertainty.bound_scale=5 satisfies it)'} |",
        f"| condition (11): ϱ² λ_min(Q) ‖E_i‖² ≥ ‖∇V̂_i‖² with ϱ < 1 | ‖2P‖ ≤ √λ_min(Q) ϱ | smallest ϱ that "
        f"holds, over the run: {rho_max:.2f} | {'holds' if rho_max < 1 else 'fails'} |",
        f"| Theorem 1: the consensus errors converge (asymptotically, under (11)) | ‖E_i‖ → 0 | max ‖E_i‖ over "
        f"the last quarter after {plan.settle:g} s: {join(late_consensus)}; ‖Π_i‖ there: mean "
        f"{float(np.mean(pi)):.2f}, max {float(np.max(pi)):.2f} | "
        f"{'its conclusion does not hold here, nor does its condition (11): the theorem does not cover this run' if rho_max >= 1 else 'condition holds; compare the errors'} |",
        f"| uniform ultimate boundedness (what holds instead) | ‖E_i‖ bounded after a finite time | "
        f"max ‖E_i‖ after {plan.settle:g} s: {join(consensus.max(0))}, bounded through the end | "
        f"{'holds on this run' if np.isfinite(consensus).all() and not bool(runs.main.diverged.any()) else 'fails'} |",
        "",
        "The persistent uncertainty at consensus (Π_i evaluated along the leader's path does not vanish) keeps the "
        "errors from converging to zero; what the paper's simulation shows is an ultimate bound, not the "
        "asymptotic conclusion of Theorem 1, whose condition (11) its own weights violate.",
    ]


#: the learning section's variants on the paper's arms: (label, figure label, overrides)
LEARNING_VARIANTS = (
    ("paper, (23) (the main run)", "paper\n(23)", None),
    ("paper, extrapolation", "paper\nextrapolation", ["learning=extrapolation"]),
    (
        "feedforward, (23), weights 1",
        "feedforward\n(23)",
        ["cost.feedforward=known", "init.weights=1"],
    ),
    (
        "feedforward, extrapolation, no safeguards",
        "feedforward\nextrapolation",
        ["experiment=paper_feedforward", "learning.projection=null", "learning.weight_bound=null"],
    ),
    (
        "`experiment=paper_feedforward` (safeguards on)",
        "feedforward\nextrapolation\n+ safeguards",
        ["experiment=paper_feedforward"],
    ),
    (
        "`experiment=paper_cooperative` (no R_ij, points only, coupling gain 2, no safeguards)",
        "cooperative\nno safeguards",
        ["experiment=paper_cooperative"],
    ),
)


def learning_section(runs: PaperRuns, plan: Plan, figures: Figures) -> list[str]:
    """Laws × formulations on the paper's arms, each learned run beside its frozen initial critic."""
    rows, bars = [], []
    for label, short, overrides in LEARNING_VARIANTS:
        rollout = runs.main if overrides is None else compose([*overrides, *plan.overrides]).run()
        m, f = rollout.metrics, rollout.metrics_frozen
        learned = (
            float("inf")
            if bool(rollout.diverged.any())
            else float(m["tracking_error_max_after_settle"].max())
        )
        frozen = float(f["tracking_error_max_after_settle"].max())
        bars.append((short, learned, frozen))
        cost = "diverged" if not np.isfinite(learned) else fmt(float(m["running_cost"].mean()))
        rows.append(
            f"| {label} | {'diverged' if not np.isfinite(learned) else fmt(learned)} | {fmt(frozen)} | "
            f"{fmt(float(m['value_min_eig'].min()))} | {fmt(float(m['safeguard_rate'].max()), 2)} | "
            f"{cost} / {fmt(float(f['running_cost'].mean()))} |"
        )
    fig, (ax,) = panels(1)
    x = np.arange(len(bars))
    cap = 10.0 * max(b[2] for b in bars)  # diverged runs drawn at the top, marked
    for k, (name, idx) in enumerate((("learned", 1), ("frozen initial critic", 2))):
        values = [min(b[idx], cap) for b in bars]
        ax.bar(x + (k - 0.5) * 0.38, values, 0.38, label=name, **bar_style(k))
    for i, b in enumerate(bars):
        if not np.isfinite(b[1]):
            ax.plot(i - 0.19, cap, ls="none", **{**DIVERGED, "color": "k"})
    if any(not np.isfinite(b[1]) for b in bars):
        ax.plot([], [], ls="none", label="diverged", **{**DIVERGED, "color": "k"})
    ax.set_yscale("log")
    ax.set_xticks(x, [b[0] for b in bars], rotation=30, ha="right")
    ax.set_ylabel(f"worst max ‖x_i − x0‖ after {plan.settle:g} s")
    layout(fig, panel_height(fig.get_figwidth(), 2.2), None, *ax.get_legend_handles_labels())
    figures.save(fig, "learning_variants")
    return [
        "",
        "## Learning laws and formulations on the paper's arms",
        "",
        "The paper's arms, graph, uncertainty and cost; each learned run beside the same scenario with the critic",
        "frozen at its initial weights (run in the same batch). The feedforward formulation "
        "(`cost.feedforward=known`) penalises only the learned feedback, so its control cost vanishes at "
        "consensus; the residual's robust term Γ_i (a bound in the absolute state) does not (docs/learning.md). "
        "`value_min_eig`: the smallest eigenvalue of P(θ_i) over the run (negative: V̂_i "
        "indefinite); `safeguard_rate`: share of steps at which the projection or the weight bound acted.",
        "",
        "| variant | worst tracking error, learned | frozen | min value_min_eig | max safeguard_rate | running cost learned / frozen |",
        "|---|---|---|---|---|---|",
        *rows,
        "",
        "On the paper's cost learning improves on the frozen critic only with the safeguards acting at almost every "
        "step; without them every law diverges (the neighbours' control penalty makes each critic of E_i alone grow; "
        "docs/learning.md). `experiment=paper_cooperative` drops that penalty, fits the residual at the "
        "extrapolation points only and applies a coupling gain of 2: its critics converge with no safeguard and "
        "track better than the frozen initial critic at a running cost no larger, but critics frozen at each "
        "follower's own Riccati gain of the linearised arm track better still (the baselines every run reports, "
        "docs/learning.md). Network critics on the arms were not run for this report.",
    ]


def figures_section(figures: Figures, took: float) -> list[str]:
    """The figures in the order drawn, and how long the study took."""
    threads = torch.get_num_threads()
    return [
        "",
        "## Figures",
        "",
        *[f"![{f}]({f})" for f in figures.names],
        "",
        f"The script took {took:.0f} s on this machine ({threads} torch thread per process; the sweep as one batched "
        "program, `hydra/launcher=batched`). Every figure is also in this folder as a PDF.",
        "",
    ]


class Stages:
    """The reproduction's progress: one line per stage on stderr, as it ends — its name, what it made (the
    report's lines, figures) and how long it took — so a run of minutes is never silent."""

    def __init__(self, total: int, figures: Figures) -> None:
        self.total, self.figures, self.done = total, figures, 0
        self.start = time.perf_counter()

    def run(self, name: str, make: Callable[[], list[str] | None]) -> list[str]:
        """``make()``'s report lines (none: ``[]``), with the stage's line printed when it ends."""
        began, drawn = time.perf_counter(), len(self.figures.names)
        lines = make() or []
        self.done += 1
        made = [f"{len(lines)} report lines"] if lines else []
        if (n := len(self.figures.names) - drawn) > 0:
            made.append(f"{n} figure{'s' if n > 1 else ''}")
        print(
            f"[{self.done}/{self.total}] {name}: {', '.join(made) or 'done'} in "
            f"{time.perf_counter() - began:.1f} s ({time.perf_counter() - self.start:.0f} s so far)",
            file=sys.stderr,
            flush=True,
        )
        return lines


def main(argv: list[str] | None = None) -> None:
    """Runs the study and writes ``--out``/REPORT.md with its figures (``--quick``: short horizons), a line per
    stage on stderr and, at the end, what it wrote."""
    args = reproduce_parser().parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    start = time.perf_counter()
    plan = QUICK if args.quick else Plan()
    figures = Figures(args.out)
    stages = Stages(10, figures)
    runs: list[PaperRuns] = []
    stages.run(
        "the paper's runs (nominal, uncertain, frozen)", lambda: runs.append(run_paper(plan))
    )
    with styled():  # every figure of the report in the project's style (workflow/style.py)
        stages.run("Figs. 2-6", lambda: draw_paper_figures(runs[0], figures))
        md = header(plan, args.out)
        md += stages.run("claims of Sec. IV", lambda: claims_section(runs[0], plan))
        md += stages.run("verdicts per theorem", lambda: verdicts_section(runs[0], plan))
        md += stages.run("errata", lambda: errata_section(runs[0], plan))
        md += stages.run(
            "sensitivity sweep (a Hydra multirun)",
            lambda: sensitivity_section(plan, args.out, figures),
        )
        md += stages.run("statistics study", lambda: statistics_section(plan, figures))
        md += stages.run(
            "Theorem 1's condition (11)", lambda: theorem1_section(runs[0], plan, figures)
        )
        md += stages.run("laws × formulations", lambda: learning_section(runs[0], plan, figures))
    md += stages.run("figure list", lambda: figures_section(figures, time.perf_counter() - start))
    text = "\n".join(md)
    (args.out / "REPORT.md").write_text(text)
    print(
        f"wrote {args.out / 'REPORT.md'} ({len(text.splitlines())} lines) and {len(figures.names)} figures "
        f"(PNG and PDF) to {args.out} in {time.perf_counter() - start:.0f} s"
    )
