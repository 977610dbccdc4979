"""Statistics of ``experiment=paper_cooperative`` over many scenarios, the learned critics beside every baseline.

:func:`statistics_section` writes the reproduction's section from six studies, each one batched run of the
learned critics (per graph drawn, for :func:`graph_weights`) and one frozen batch per baseline (:func:`~drcc_torch.sim.baselines.run_baselines`, and the
frozen initial critic):

- :func:`monte_carlo`: random initial states, initial weights and leader phase in one batch; per controller
  the mean and the 95 % confidence interval (:func:`mean_ci`, Student's t) of the worst follower's tracking
  error after settling, the followers' total running cost and the peak input, and the paired differences
  learned − baseline;
- :func:`graph_weights`: the same with the graph's edge weights and pinning gain drawn too
  (:func:`graph_draw`), one batch per graph: :class:`~drcc_torch.models.topology.Topology` holds one graph
  for a batch (it declares no per-element constants);
- :func:`region_of_attraction`: the share of scenarios that converge (:func:`share_converged`) against the
  radius of the initial errors around the leader's start, over a horizon long enough for slow recoveries,
  and the median time they take;
- :func:`uncertainty_sensitivity`: the paper's uncertainty ``d = scale · 5 sin x1 cos x2`` from ``scale = 0``
  up to where most scenarios fail (:func:`failure_point`);
- :func:`model_error`: the plant's ``F`` and ``G`` (1) off the model that the policy (21), the extrapolation
  points, the feedforward and the baselines use by ±20 % (``ClosedLoop.plant``);
- :func:`time_step`: the learned weights at the end for halving steps, and the ratios of their successive
  differences (RK4: at least 16 per halving while the truncation error dominates).

Every scenario's metrics (:func:`scenario_metrics`): the worst follower's max ``‖x_i − x0‖`` after the settle
time, the followers' total running cost ``Σ_i ∫ r_i dt`` ((7), after the settle time) and the largest
``|u_i|``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch
from matplotlib.figure import Figure

import drcc_torch
from drcc_torch.models.leaders import LinearLeader
from drcc_torch.models.per_element import side_by_side
from drcc_torch.models.systems import SingleLinkArm
from drcc_torch.models.topology import Topology
from drcc_torch.sim.baselines import NAMES, run_baselines
from drcc_torch.sim.experiment import Experiment
from drcc_torch.sim.rollout import Rollout
from drcc_torch.workflow.style import COLORS, layout, panel_height, panels, scale_axis, series_style

__all__ = [
    "EXPERIMENT",
    "CONVERGED",
    "FAILED",
    "StatsPlan",
    "FULL",
    "QUICK",
    "mean_ci",
    "paired_ci",
    "share_converged",
    "failure_point",
    "scenario_metrics",
    "monte_carlo",
    "graph_draw",
    "graph_weights",
    "region_of_attraction",
    "uncertainty_sensitivity",
    "model_error",
    "time_step",
    "statistics_section",
]

#: the formulation studied: the one whose critics converge with no safeguard (docs/learning.md)
EXPERIMENT = "experiment=paper_cooperative"
#: a scenario converges when it does not diverge and its worst follower's max ‖x_i − x0‖ after settling is below
#: this (the reproduction's "tracks the leader")
CONVERGED = 0.3
#: a scenario fails when it diverges or its worst follower's max ‖x_i − x0‖ after settling exceeds this (1 rad:
#: far outside the tracking regime; an arm that slips a revolution is 2π off)
FAILED = 1.0
#: the controllers compared, in the order reported: the learned critics, the frozen initial critic, the baselines
CONTROLLERS = ("learned", "frozen initial", *NAMES)
#: the metrics compared: name, label, per-scenario reduction over the followers
METRICS = (
    ("tracking", "worst tracking after settling", "tracking_error_max_after_settle", np.max),
    ("cost", "total running cost", "running_cost", np.sum),
    ("peak", "peak \\|u_i\\|", "control_peak", np.max),
)


class Saves(Protocol):
    """Where the figures go (:class:`drcc_torch.studies.paper.Figures`)."""

    def save(self, fig: Figure, name: str) -> None: ...


@dataclass(frozen=True)
class StatsPlan:
    """Sizes and horizons of the statistics study: :data:`FULL` for the report, :data:`QUICK` for tests."""

    t_final: float = 30.0
    settle: float = 10.0
    dt: float = 0.01
    batch: int = 256  # the Monte Carlo scenarios, one batch
    init_spread: float = (
        1.0  # initial offsets from the leader's start, uniform in [−spread, spread]²
    )
    weight_range: tuple[float, float] = (
        0.5,
        2.0,
    )  # P11, P22 of the initial critics; 2·P12 in ±(low)
    graphs: int = 4  # graph-weight draws, one batch each
    per_graph: int = 64
    graph_range: tuple[float, float] = (
        0.5,
        2.0,
    )  # factors on the paper's edge weights and pinning gain
    radii: tuple[float, ...] = (0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0)
    per_radius: int = 16
    roa_t_final: float = 90.0  # long enough for a slow recovery to count: attraction, not speed
    roa_window: float = 30.0  # converged: within CONVERGED over the last roa_window seconds
    scales: tuple[float, ...] = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 12.0, 16.0, 32.0)
    per_scale: int = 16
    model_factors: tuple[float, ...] = (0.8, 1.0, 1.2)
    per_model: int = 8
    dts: tuple[float, ...] = (0.04, 0.02, 0.01, 0.005, 0.0025)
    dt_t_final: float = 30.0
    seed: int = 0

    @property
    def overrides(self) -> list[str]:
        return [
            EXPERIMENT,
            f"sim.t_final={self.t_final}",
            f"metrics.settle_time={self.settle}",
            f"sim.dt={self.dt}",
            "ablation.frozen=false",  # the frozen initial critic runs with the baselines, frozen
            "ablation.baselines=[]",
        ]


FULL = StatsPlan()
QUICK = StatsPlan(
    t_final=3.0,
    settle=1.5,
    dt=0.02,
    batch=16,
    graphs=2,
    per_graph=4,
    radii=(0.5, 4.0),
    per_radius=4,
    roa_t_final=4.0,
    roa_window=2.0,
    scales=(0.0, 8.0),
    per_scale=4,
    model_factors=(0.8, 1.2),
    per_model=2,
    dts=(0.02, 0.01, 0.005),
    dt_t_final=1.0,
)


# ---------------------------------------------------------------------------------------------- statistics
def mean_ci(values: np.ndarray | Sequence[float], level: float = 0.95) -> tuple[float, float]:
    """``(mean, half-width)`` of the ``level`` confidence interval of the mean: Student's t with ``n − 1``
    degrees of freedom, ``t_{(1+level)/2} · s/√n`` (``s`` the sample standard deviation); ``(nan, nan)`` for no
    values, half-width ``nan`` for one."""
    import scipy.stats

    v = np.asarray(values, dtype=float).ravel()
    if v.size == 0:
        return math.nan, math.nan
    if v.size == 1:
        return float(v[0]), math.nan
    t = float(scipy.stats.t.ppf(0.5 + level / 2, v.size - 1))
    return float(v.mean()), t * float(v.std(ddof=1)) / math.sqrt(v.size)


def paired_ci(
    a: np.ndarray, b: np.ndarray, keep: np.ndarray, level: float = 0.95
) -> tuple[float, float]:
    """:func:`mean_ci` of the paired differences ``a − b`` over the scenarios ``keep``."""
    return mean_ci((np.asarray(a) - np.asarray(b))[np.asarray(keep, dtype=bool)], level)


def share_converged(
    tracking: np.ndarray, diverged: np.ndarray, groups: np.ndarray, threshold: float = CONVERGED
) -> dict[float, float]:
    """Per value of ``groups`` (one per scenario, e.g. the initial error radius) the share of its scenarios that
    converge: not ``diverged`` and ``tracking`` (the worst follower's max error after settling) below
    ``threshold``; a non-finite error counts as not converged."""
    tracking, diverged, groups = (np.asarray(v).ravel() for v in (tracking, diverged, groups))
    ok = ~diverged.astype(bool) & np.isfinite(tracking) & (tracking < threshold)
    return {float(g): float(ok[groups == g].mean()) for g in np.unique(groups)}


def failure_point(levels: Sequence[float], failed_share: Sequence[float]) -> float:
    """The first of ``levels`` (increasing) at which more than half the scenarios failed; ``inf`` where none."""
    for level, share in zip(levels, failed_share):
        if share > 0.5:
            return float(level)
    return math.inf


# ---------------------------------------------------------------------------------------------- the runs
def scenario_metrics(rollout: Rollout) -> dict[str, np.ndarray]:
    """Per scenario (batch element): each of :data:`METRICS` reduced over the followers, ``diverged``, and
    ``settle``: the worst follower's time after which ``‖x_i − x0‖`` stays below :data:`CONVERGED` at the
    recorded points (``inf`` where it is above at the last one)."""
    out = {
        key: reduce(rollout.metrics[metric].cpu().numpy(), axis=-1)
        for key, _, metric, reduce in METRICS
    }
    out["diverged"] = rollout.diverged.cpu().numpy().astype(bool)
    t = rollout.t.cpu().numpy()
    err = np.linalg.norm((rollout.x - rollout.x0[:, :, None, :]).cpu().numpy(), axis=-1)
    above = ~(err < CONVERGED)  # (T, B, N); a non-finite error counts as above
    last = len(t) - 1 - np.argmax(above[::-1], axis=0)  # the last point above, where any
    settle = np.where(above.any(0), t[np.minimum(last + 1, len(t) - 1)], t[0])
    settle = np.where(above[-1], np.inf, settle)
    out["settle"] = settle.max(-1)
    return out


def _compose(overrides: Sequence[str]) -> Experiment:
    return drcc_torch.compose(["logger=none", "progress=false", *overrides])


def run_all(experiment: Experiment) -> dict[str, dict[str, np.ndarray]]:
    """``experiment`` learned, then its scenarios frozen at the initial critic and under every baseline:
    :func:`scenario_metrics` per controller of :data:`CONTROLLERS`."""
    learned = experiment.run()
    frozen = experiment.frozen().run()
    rollouts = {
        "learned": learned,
        "frozen initial": frozen,
        **run_baselines(experiment, learned, NAMES),
    }
    return {name: scenario_metrics(rollouts[name]) for name in CONTROLLERS}


def _generator(plan: StatsPlan, stream: int) -> torch.Generator:
    return torch.Generator().manual_seed(1000 * plan.seed + stream)


def _around_leader(experiment: Experiment, offsets: torch.Tensor) -> Experiment:
    """``experiment`` with the followers starting at the leader's start plus ``offsets`` ``(B, N, n)``."""
    x0 = experiment.field.leader_init(offsets.shape[0])
    leader = experiment.field.leader
    start = (
        x0 @ leader.C.T.to(x0)
        if isinstance(leader, LinearLeader)
        else leader.state(0.0).expand(offsets.shape[0], -1)
    )
    return experiment.with_initial_states(start[:, None, :] + offsets)


def _phases(experiment: Experiment, phases: torch.Tensor) -> Experiment:
    """``experiment`` (an exosystem leader) with batch element ``b``'s leader started at ``x0(phases[b])``."""
    leader = experiment.field.leader
    leaders = [
        LinearLeader(leader.S_rows, leader.exo_state(float(p)).tolist(), leader.C_rows)
        for p in phases
    ]
    field = experiment.field
    return experiment.replace(
        leader=side_by_side(leaders, [1] * len(leaders), field.dtype, field.device)
    )


def initial_weights(
    batch: int, agents: int, low: float, high: float, generator: torch.Generator
) -> torch.Tensor:
    """Random positive definite quadratic critics ``(B, N, 3)`` in the basis ``[E1², E2², E1E2]``:
    ``P11, P22 ~ U[low, high]``, ``2·P12 ~ U[−low, low]`` (so ``4 P11 P22 > (2 P12)²``)."""
    u = torch.rand(batch, agents, 3, generator=generator, dtype=torch.float64)
    diag = low + (high - low) * u[..., :2]
    return torch.cat((diag, low * (2 * u[..., 2:] - 1)), -1)


def _random_scenarios(
    plan: StatsPlan, batch: int, generator: torch.Generator, topology: Topology | None = None
) -> Experiment:
    """``batch`` scenarios: the leader's phase uniform over its period, the followers' initial offsets from the
    leader's start uniform in ``[−spread, spread]²``, the initial critics random (:func:`initial_weights`); on
    ``topology`` where given (else the paper's graph)."""
    exp = _compose([*plan.overrides, "leader=paper_exosystem", f"batch.size={batch}"])
    if topology is not None:
        exp = exp.replace(topology=topology)
    period = exp.field.leader.period
    exp = _phases(exp, torch.rand(batch, generator=generator, dtype=torch.float64) * period)
    N, n = exp.x_init.shape[1:]
    unit = torch.rand(batch, N, n, generator=generator, dtype=torch.float64)
    exp = _around_leader(exp, plan.init_spread * (2 * unit - 1))
    return exp.replace(params_init=initial_weights(batch, N, *plan.weight_range, generator))


def monte_carlo(plan: StatsPlan) -> tuple[dict[str, dict[str, np.ndarray]], Experiment]:
    """``plan.batch`` scenarios of :func:`_random_scenarios` in one batch on the paper's graph: learned and every
    controller of :data:`CONTROLLERS`."""
    exp = _random_scenarios(plan, plan.batch, _generator(plan, 1))
    return run_all(exp), exp


def graph_draw(topology: Topology, low: float, high: float, generator: torch.Generator) -> Topology:
    """``topology`` with every edge weight ``a_ij > 0`` and every pinning gain ``c_i > 0`` times its own factor
    ``~ U[low, high]``: the same edges, so every follower keeps its path from the leader."""
    a, c = topology.adjacency_np, topology.pinning_np
    factors = low + (high - low) * torch.rand(
        a.size + c.size, generator=generator, dtype=torch.float64
    )
    fa, fc = factors[: a.size].numpy().reshape(a.shape), factors[a.size :].numpy()
    return Topology((a * fa).tolist(), (c * fc).tolist())


def graph_weights(
    plan: StatsPlan,
) -> tuple[dict[str, dict[str, np.ndarray]], list[Topology], np.ndarray]:
    """The Monte Carlo with the graph weights drawn too: ``plan.graphs`` draws of :func:`graph_draw` (one batch
    of ``plan.per_graph`` scenarios of :func:`_random_scenarios` each: the topology holds one graph per batch),
    pooled per controller; the graphs drawn, and the graph's index per scenario."""
    gen = _generator(plan, 5)
    paper = _compose(plan.overrides).field.topology
    graphs = [graph_draw(paper, *plan.graph_range, gen) for _ in range(plan.graphs)]
    parts = [run_all(_random_scenarios(plan, plan.per_graph, gen, g)) for g in graphs]
    pooled = {
        name: {key: np.concatenate([p[name][key] for p in parts]) for key in parts[0][name]}
        for name in parts[0]
    }
    return pooled, graphs, np.repeat(np.arange(len(graphs)), plan.per_graph)


def region_of_attraction(plan: StatsPlan) -> tuple[dict[str, dict[str, np.ndarray]], np.ndarray]:
    """Initial errors of radius ``r`` around the leader's start (every follower its own random direction in the
    state plane), ``plan.per_radius`` scenarios per radius of ``plan.radii``, one batch of ``plan.roa_t_final``
    seconds whose metrics cover the last ``plan.roa_window`` seconds: every controller's
    :func:`scenario_metrics` (the share converged per radius: :func:`share_converged`), and the radius per
    scenario."""
    k = plan.per_radius
    radii = np.repeat(plan.radii, k)
    exp = _compose(
        [
            *plan.overrides,
            f"batch.size={radii.size}",
            f"sim.t_final={plan.roa_t_final}",
            f"metrics.settle_time={plan.roa_t_final - plan.roa_window}",
        ]
    )
    N, n = exp.x_init.shape[1:]
    angle = torch.rand(radii.size, N, generator=_generator(plan, 2), dtype=torch.float64)
    angle = 2 * math.pi * angle
    direction = torch.stack((torch.cos(angle), torch.sin(angle)), -1)
    exp = _around_leader(exp, torch.as_tensor(radii)[:, None, None] * direction)
    return run_all(exp), radii


def uncertainty_sensitivity(plan: StatsPlan) -> tuple[dict[str, dict[str, np.ndarray]], np.ndarray]:
    """The paper's uncertainty scaled by each of ``plan.scales`` (a per-element ``uncertainty.scale``),
    ``plan.per_scale`` scenarios per scale (initial offsets as in :func:`monte_carlo`), one batch; the scale
    per scenario."""
    scales = np.repeat(plan.scales, plan.per_scale)
    listed = "[" + ",".join(f"{s:g}" for s in scales) + "]"
    exp = _compose([*plan.overrides, f"batch.size={scales.size}", f"uncertainty.scale={listed}"])
    N, n = exp.x_init.shape[1:]
    offsets = 2 * torch.rand(scales.size, N, n, generator=_generator(plan, 3), dtype=torch.float64)
    exp = _around_leader(exp, plan.init_spread * (offsets - 1))
    return run_all(exp), scales


def model_error(plan: StatsPlan) -> tuple[dict[str, dict[str, np.ndarray]], list[tuple]]:
    """The plant's ``F`` (gravity and damping) and ``G`` (gain) scaled by each pair of ``plan.model_factors``
    while the model keeps the paper's, ``plan.per_model`` scenarios per pair, one batch; the pair
    ``(F factor, G factor)`` per scenario."""
    pairs = [(f, g) for f in plan.model_factors for g in plan.model_factors]
    k = plan.per_model
    exp = _compose([*plan.overrides, f"batch.size={len(pairs) * k}"])
    model = exp.field.system
    plants = [
        SingleLinkArm(
            gravity=f * model.gravity.item(),
            damping=f * model.damping.item(),
            gain=g * model.gain.item(),
        )
        for f, g in pairs
    ]
    plant = side_by_side(plants, [k] * len(pairs), exp.field.dtype, exp.field.device)
    N, n = exp.x_init.shape[1:]
    offsets = 2 * torch.rand(len(pairs) * k, N, n, generator=_generator(plan, 4))
    exp = _around_leader(exp.replace(plant=plant), plan.init_spread * (offsets.double() - 1))
    return run_all(exp), [p for p in pairs for _ in range(k)]


def time_step(plan: StatsPlan) -> list[tuple[float, np.ndarray, float, bool]]:
    """The preset's scenario (its initial states, weights 1) for each step of ``plan.dts``, ``plan.dt_t_final``
    seconds: per step the learned weights at the end ``(N, p)``, the worst tracking error after half the
    horizon and whether it diverged."""
    out = []
    for dt in plan.dts:
        exp = _compose(
            [
                *plan.overrides,
                f"sim.dt={dt}",
                f"sim.t_final={plan.dt_t_final}",
                f"metrics.settle_time={plan.dt_t_final / 2}",
            ]
        )
        r = exp.run()
        worst = float(r.metrics["tracking_error_max_after_settle"].max())
        out.append((dt, r.final_params[0].cpu().numpy(), worst, bool(r.diverged.any())))
    return out


# ---------------------------------------------------------------------------------------------- the section
def _num(v: float, digits: int = 3) -> str:
    if not np.isfinite(v):
        return "–" if math.isnan(v) else "∞"
    return f"{v:.{digits}g}"


def _pm(mean: float, half: float, digits: int = 3) -> str:
    """``mean ± half`` with the half-width to two significant digits and the mean to the same decimals."""
    if not np.isfinite(mean):
        return _num(mean)
    if not np.isfinite(half) or half == 0:
        return f"{_num(mean, digits + 1)} ± {_num(half)}"
    decimals = max(0, 1 - int(math.floor(math.log10(abs(half)))))
    return f"{mean:.{decimals}f} ± {half:.{decimals}f}"


def _kept(m: dict[str, np.ndarray]) -> np.ndarray:
    return ~m["diverged"] & np.isfinite(m["tracking"])


def _failed(m: dict[str, np.ndarray]) -> np.ndarray:
    """Per scenario: diverged, or the worst follower's max error after settling above :data:`FAILED`."""
    return m["diverged"] | ~np.isfinite(m["tracking"]) | (m["tracking"] > FAILED)


def _median(v: np.ndarray) -> str:
    return _num(float(np.median(v))) if v.size else "–"


def _worst_first(m: dict[str, np.ndarray]) -> np.ndarray:
    """The worst tracking error per scenario, ``inf`` where the run diverged (it tracks worst)."""
    return np.where(_kept(m), m["tracking"], math.inf)


def monte_carlo_lines(results: dict[str, dict[str, np.ndarray]]) -> list[str]:
    """The Monte Carlo tables. Per controller: the mean ± CI of each metric over the scenarios it did not fail
    (:func:`_failed`: a run that lost the leader is counted, not averaged), the median over those it did not
    diverge in, the failed and diverged counts. Then the paired differences learned − each controller over the
    scenarios neither failed (mean ± CI, relative to the controller's mean, median), and the share of all
    scenarios in which the learned critics track better (a diverged run tracks worst)."""
    labels = [label for _, label, _, _ in METRICS]
    md = [
        "| controller | "
        + " | ".join(f"{label}: mean ± 95 % CI | median" for label in labels)
        + f" | failed (diverged or > {FAILED:g}) | diverged |",
        "|---|" + "---|---|" * len(METRICS) + "---|---|",
    ]
    for name, m in results.items():
        ok, kept = ~_failed(m), _kept(m)
        cells = [f"{_pm(*mean_ci(m[key][ok]))} | {_median(m[key][kept])}" for key, *_ in METRICS]
        md.append(
            f"| {name} | {' | '.join(cells)} | {int((~ok).sum())} | {int((~kept).sum())} of "
            f"{kept.size} |"
        )
    learned = results["learned"]
    md += [
        "",
        "Paired differences, learned − controller, over the scenarios in which neither failed (negative: the "
        "learned critics lower; in brackets relative to the controller's mean), their median, and the share "
        "of all scenarios in which the learned critics track better (a diverged run tracks worst):",
        "",
        "| controller | "
        + " | ".join(f"Δ {label} | median Δ" for label in labels)
        + " | neither failed | learned tracks better |",
        "|---|" + "---|---|" * len(METRICS) + "---|---|",
    ]
    for name, m in results.items():
        if name == "learned":
            continue
        both = ~_failed(m) & ~_failed(learned)
        cells = []
        for key, *_ in METRICS:
            mean, half = paired_ci(learned[key], m[key], both)
            base = float(np.mean(m[key][both])) if both.any() else math.nan
            rel = f" ({100 * mean / base:+.1f} %)" if np.isfinite(base) and base else ""
            cells.append(f"{_pm(mean, half)}{rel} | {_median(learned[key][both] - m[key][both])}")
        better = float((_worst_first(learned) < _worst_first(m)).mean())
        md.append(f"| {name} | {' | '.join(cells)} | {int(both.sum())} | {better:.0%} |")
    return md


def _draw_monte_carlo(results: dict[str, dict[str, np.ndarray]], figures: Saves) -> None:
    fig, axes = panels(len(METRICS))
    names = list(results)
    for ax, (key, label, _, _) in zip(axes, METRICS):
        data = [m[key][_kept(m)] for m in results.values()]
        ax.boxplot(
            [d if d.size else np.array([np.nan]) for d in data],
            whis=(5, 95),
            showfliers=False,
            medianprops={"color": COLORS[1]},
        )
        ax.set_xticks(range(1, len(names) + 1), names, rotation=40, ha="right")
        ax.set_title(label.replace("\\", ""))
        drawn = [
            np.percentile(d, (5, 95)) for d in data if d.size
        ]  # the whiskers' ends: what is shown
        scale_axis(ax, np.concatenate(drawn) if drawn else np.array([]))
        ax.grid(alpha=0.3, axis="y", which="both")
    layout(fig, panel_height(fig.get_figwidth(), 2.2))
    figures.save(fig, "statistics_monte_carlo")


def _lines(
    ax, xs: Sequence[float], series: dict[str, Sequence[float]], semilog: bool = False
) -> None:
    """One line per controller in the project's series styles (every point marked)."""
    for k, (name, values) in enumerate(series.items()):
        (ax.semilogy if semilog else ax.plot)(
            xs, values, label=name, **series_style(k, len(series), len(xs))
        )


def _draw_roa(
    levels: Sequence[float],
    shares: dict[str, Sequence[float]],
    settle: dict[str, Sequence[float]],
    figures: Saves,
) -> None:
    fig, (left, right) = panels(2)
    _lines(left, levels, shares)
    _lines(right, levels, settle)
    left.set_ylabel(f"share converged (< {CONVERGED:g} at the end)")
    right.set_ylabel(f"median time to stay < {CONVERGED:g} [s]")
    for ax in (left, right):
        ax.set_xscale("log", base=2)
        ax.set_xticks(levels, [f"{v:g}" for v in levels])
        ax.set_xlabel("initial error radius r")
        ax.grid(alpha=0.3)
    layout(fig, panel_height(fig.get_figwidth(), 2.2), None, *left.get_legend_handles_labels())
    figures.save(fig, "statistics_roa")


def _intro(plan: StatsPlan) -> list[str]:
    return [
        "",
        "## Statistics over many scenarios",
        "",
        f"`{EXPERIMENT}` (the formulation whose critics converge with no safeguard: feedforward, no neighbour "
        "penalty, extrapolation at the points only, coupling gain 2), the paper's arms, graph and uncertainty; "
        f"{plan.t_final:g} s, RK4 with `sim.dt={plan.dt:g}`, metrics after {plan.settle:g} s. Each study is one "
        "batch of the learned critics, then the same scenarios frozen at the initial critic and under each "
        "baseline (`zld`, `care`, `learned_mean`, docs/learning.md). Per scenario: the worst follower's max "
        "‖x_i − x0‖ after settling, the followers' total running cost (7) after settling (of the feedback μ_i: "
        "the feedforward is not penalised), the largest \\|u_i\\| over the run. Means with 95 % confidence "
        "intervals (Student's t) over the scenarios a controller did not fail (failed: diverged, or the worst "
        f"error after settling above {FAILED:g}; counted apart, as a run that lost the leader would dominate a "
        "mean), medians over those it did not diverge in.",
    ]


def _monte_carlo_section(plan: StatsPlan, figures: Saves) -> list[str]:
    results, exp = monte_carlo(plan)
    low, high = plan.weight_range
    md = [
        "",
        f"### Monte Carlo over {plan.batch} scenarios",
        "",
        f"One batch of {plan.batch}: the leader (`leader=paper_exosystem`, (31)) started at a phase uniform "
        f"over its period ({exp.field.leader.period:.4g} s); every follower's initial state the leader's start "
        f"plus a uniform offset in [−{plan.init_spread:g}, {plan.init_spread:g}]²; every follower's initial "
        f"critic random, P11, P22 ~ U[{low:g}, {high:g}], 2·P12 ~ U[−{low:g}, {low:g}] (positive definite; "
        "the frozen initial critic is each scenario's own); the paper's graph (the graph weights vary in the "
        "next table).",
        "",
        *monte_carlo_lines(results),
    ]
    _draw_monte_carlo(results, figures)
    return md


def _graph_section(plan: StatsPlan) -> list[str]:
    results, graphs, which = graph_weights(plan)
    low, high = plan.graph_range
    degrees = np.array([g.degree_np + g.pinning_np for g in graphs])
    paper = _compose(plan.overrides).field.topology
    md = [
        "",
        f"### Monte Carlo with random graph weights ({plan.graphs} graphs × {plan.per_graph} scenarios)",
        "",
        "The topology holds one graph per batch (it declares no per-element constants), so the graph weights "
        f"vary between batches: {plan.graphs} draws of the paper's graph with every edge weight a_ij and the "
        f"pinning gain times its own factor ~ U[{low:g}, {high:g}] (the same edges; d_i + c_i from "
        f"{degrees.min():.2f} to {degrees.max():.2f}, the paper's "
        f"{', '.join(f'{v:g}' for v in paper.degree_np + paper.pinning_np)}), each one batch of "
        f"{plan.per_graph} scenarios drawn as above; the baselines' gains (`zld`'s coupling, `care`'s "
        "d_i + c_i) recomputed per graph. Pooled over the graphs:",
        "",
        *monte_carlo_lines(results),
        "",
        f"Failed scenarios per graph, of {plan.per_graph} each: "
        + "; ".join(
            f"{name} "
            + ", ".join(str(int(_failed(m)[which == k].sum())) for k in range(len(graphs)))
            for name, m in results.items()
        )
        + " (the graphs' d_i + c_i: "
        + "; ".join(", ".join(f"{v:.2f}" for v in d) for d in degrees)
        + ").",
    ]
    return md


def _reach(reach: float, levels: Sequence[float]) -> str:
    """The largest radius up to which every scenario converged: ``≥`` the largest tried where all did."""
    if not np.isfinite(reach):
        return "none"
    return f"≥ {_num(reach)}" if reach == levels[-1] else _num(reach)


def _roa_section(plan: StatsPlan, figures: Saves) -> list[str]:
    results, radii = region_of_attraction(plan)
    shares = {
        name: share_converged(m["tracking"], m["diverged"], radii) for name, m in results.items()
    }
    levels = sorted(set(radii.tolist()))
    start = plan.roa_t_final - plan.roa_window
    settle = {  # a time later than the window's start: not settled for the window, as not converged
        name: [
            float(np.median(np.where(m["settle"] <= start, m["settle"], np.inf)[radii == r]))
            for r in levels
        ]
        for name, m in results.items()
    }
    md = [
        "",
        "### Region of attraction",
        "",
        f"Every follower starts at distance r from the leader's start (phase 0) in a random direction of the "
        f"state plane, {plan.per_radius} scenarios per radius, one batch of {radii.size}, "
        f"{plan.roa_t_final:g} s. Converged: not diverged and the worst follower's max ‖x_i − x0‖ from "
        f"{start:g} s on below {CONVERGED:g} (a share of {plan.per_radius} scenarios has a standard error of up "
        f"to {50 / math.sqrt(plan.per_radius):.0f} points). The horizon is long so that a slow recovery "
        "counts as attraction; how slow, the second table says. The last column: the median of that error at "
        "the smallest radius (a controller whose steady error exceeds the threshold converges nowhere, "
        "whatever its region of attraction).",
        "",
        "| controller | "
        + " | ".join(f"r = {r:g}" for r in levels)
        + f" | largest r, all converged | median error at r = {levels[0]:g} |",
        "|---|" + "---|" * (len(levels) + 2),
    ]
    for name, share in shares.items():
        first_out = next((r for r in levels if share[r] < 1.0), math.inf)
        reach = max((r for r in levels if r < first_out), default=math.nan)
        m = results[name]
        near = m["tracking"][(radii == levels[0]) & _kept(m)]
        md.append(
            f"| {name} | "
            + " | ".join(f"{share[r]:.0%}" for r in levels)
            + f" | {_reach(reach, levels)} | {_median(near)} |"
        )
    md += [
        "",
        f"The median time after which the worst follower stays within {CONVERGED:g} of the leader (∞: not by "
        f"{start:g} s, or diverged), per radius:",
        "",
        "| controller | " + " | ".join(f"r = {r:g}" for r in levels) + " |",
        "|---|" + "---|" * len(levels),
        *[
            f"| {name} | "
            + " | ".join(f"{v:.3g} s" if np.isfinite(v) else "∞" for v in times)
            + " |"
            for name, times in settle.items()
        ],
    ]
    _draw_roa(
        levels, {name: [sh[r] for r in levels] for name, sh in shares.items()}, settle, figures
    )
    return md


def _draw_sensitivity(
    levels: Sequence[float],
    medians: dict[str, Sequence[float]],
    failed: dict[str, Sequence[float]],
    figures: Saves,
) -> None:
    fig, (left, right) = panels(2)
    xs = np.arange(len(levels))
    _lines(left, xs, medians, semilog=True)
    _lines(right, xs, failed)
    left.axhline(FAILED, color="k", ls="--", lw=0.8, label=f"failed above {FAILED:g}")
    for ax, ylabel in (
        (left, "median worst error after settling"),
        (right, f"share failed (diverged or > {FAILED:g})"),
    ):
        ax.set_xticks(xs, [f"{v:g}" for v in levels])
        ax.set_xlabel("uncertainty scale (× the paper's d)")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3, which="both")
    layout(fig, panel_height(fig.get_figwidth(), 2.2), None, *left.get_legend_handles_labels())
    figures.save(fig, "statistics_uncertainty")


def _sensitivity_section(plan: StatsPlan, figures: Saves) -> list[str]:
    results, scales = uncertainty_sensitivity(plan)
    levels = list(plan.scales)
    md = [
        "",
        "### Sensitivity to the uncertainty",
        "",
        f"`uncertainty.scale` per element (d = scale · 5 sin x1 cos x2), {plan.per_scale} scenarios per scale, "
        f"one batch of {scales.size}. Failed: diverged or the worst follower's max ‖x_i − x0‖ after "
        f"{plan.settle:g} s above {FAILED:g}. The failure point: the first scale at which more than half "
        "the scenarios failed. Cells: median worst error of the scenarios that did not diverge (failed share; "
        "diverged count where any). Read the cells with the point: where the error grows in proportion to the "
        "scale, the point marks only where it crosses the threshold; a jump marks a loss of tracking.",
        "",
        "| controller | " + " | ".join(f"{s:g}×" for s in levels) + " | failure point |",
        "|---|" + "---|" * (len(levels) + 1),
    ]
    medians, failed = {}, {}
    for name, m in results.items():
        bad, ok = _failed(m), _kept(m)
        medians[name] = [
            float(np.median(m["tracking"][(scales == s) & ok]))
            if ((scales == s) & ok).any()
            else math.nan
            for s in levels
        ]
        failed[name] = [float(bad[scales == s].mean()) for s in levels]
        diverged = [int(((scales == s) & ~ok).sum()) for s in levels]
        point = failure_point(levels, failed[name])
        cells = [
            f"{_num(a)} ({b:.0%}{f', {d} div.' if d else ''})"
            for a, b, d in zip(medians[name], failed[name], diverged)
        ]
        reach = _num(point) + "×" if np.isfinite(point) else f"none up to {levels[-1]:g}×"
        md.append(f"| {name} | {' | '.join(cells)} | {reach} |")
    _draw_sensitivity(levels, medians, failed, figures)
    return md


def _model_error_section(plan: StatsPlan) -> list[str]:
    results, pairs = model_error(plan)
    levels = sorted(set(pairs), key=lambda p: (p[0], p[1]))
    tags = np.array([f"{f:g},{g:g}" for f, g in pairs])
    md = [
        "",
        "### Model error in F and G",
        "",
        "The real plant (1) differs from the model that the policy (21), the residual at the extrapolation "
        "points, the feedforward and the baselines' linearisation use (`ClosedLoop.plant`): the plant's "
        "gravity and damping (F) and its input gain (G) scaled by the factors below, the model the paper's. "
        f"{plan.per_model} scenarios per pair (initial offsets as in the Monte Carlo, phase 0), one batch of "
        f"{len(pairs)}. Cells: the median worst error after settling of the scenarios that did not diverge "
        f"(failed: diverged or above {FAILED:g}, where any).",
        "",
        "| plant F ×, G × | " + " | ".join(results) + " |",
        "|---|" + "---|" * len(results),
    ]
    for f, g in levels:
        sel = tags == f"{f:g},{g:g}"
        cells = []
        for m in results.values():
            ok = sel & _kept(m)
            bad = int((sel & _failed(m)).sum())
            cell = _median(m["tracking"][ok]) if ok.any() else "all diverged"
            cells.append(
                cell + (f" ({bad} of {int(sel.sum())} failed)" if bad and ok.any() else "")
            )
        md.append(f"| {f:g}, {g:g} | {' | '.join(cells)} |")
    return md


def _time_step_section(plan: StatsPlan) -> list[str]:
    runs = time_step(plan)
    md = [
        "",
        "### Time-step convergence",
        "",
        f"The preset's scenario (its initial states, weights 1), {plan.dt_t_final:g} s, for each step: the "
        "largest difference of the learned weights at the end from those of the next halved step, relative to "
        "the largest weight, and the ratio of successive differences (RK4 is of order 4: 16 per halving "
        "once the truncation error dominates, until rounding does).",
        "",
        "| dt | max \\|θ(dt) − θ(dt/2)\\| / max \\|θ\\| | ratio to the next | worst error after "
        f"{plan.dt_t_final / 2:g} s | diverged |",
        "|---|---|---|---|---|",
    ]
    diffs = [float(np.abs(a[1] - b[1]).max() / np.abs(b[1]).max()) for a, b in zip(runs, runs[1:])]
    for k, (dt, _, worst, div) in enumerate(runs):
        diff = _num(diffs[k]) if k < len(diffs) else "–"
        ratio = _num(diffs[k] / diffs[k + 1]) if k + 1 < len(diffs) and diffs[k + 1] > 0 else "–"
        mark = " (the studies')" if dt == plan.dt else ""
        md.append(
            f"| {dt:g}{mark} | {diff} | {ratio} | {_num(worst, 5)} | {'yes' if div else 'no'} |"
        )
    return md


def statistics_section(plan: object, figures: Saves) -> list[str]:
    """The reproduction's statistics section (markdown lines): :data:`QUICK` where ``plan.quick`` (the
    reproduction's plan), else :data:`FULL`; with how long it took."""
    stats = QUICK if getattr(plan, "quick", False) else FULL
    start = time.perf_counter()
    md = _intro(stats)
    parts: list[Callable[[], list[str]]] = [
        lambda: _monte_carlo_section(stats, figures),
        lambda: _graph_section(stats),
        lambda: _roa_section(stats, figures),
        lambda: _sensitivity_section(stats, figures),
        lambda: _model_error_section(stats),
        lambda: _time_step_section(stats),
    ]
    for part in parts:
        md += part()
    return md + ["", f"The statistics section took {time.perf_counter() - start:.0f} s."]
