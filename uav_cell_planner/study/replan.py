"""What replanning buys with moving UEs (issue 9 item 4): three strategies, evaluated against the true motion.

For every random layout (``random_layout(seed)``) and UE speed, every UE moves at that speed in its own
random direction (``random_ue_velocities(seed, K, speed)``: the same directions for every speed, so the
speeds are paired), reflected at the area edges (doc/model.md, "Moving UEs"). The strategies:

- ``once``: plan at t = 0 on the initial layout (the UEs frozen where they start) and fly it;
- ``replan``: the same first plan, then every ``k`` seconds (t = k, 2k, ... < T) a replan of the
  remainder (:meth:`~uav_cell_planner.core.Planner.replan`, switch at the first step boundary after
  t + margin) on the layout *as it is at t*, frozen; a refused remainder keeps the flying plan;
- ``predicted``: plan at t = 0 against the predicted motion (the time-varying rewards C_j(s)); here
  the prediction is the true motion (constant velocity with reflections), so it is the informed bound
  of what knowing the motion is worth.

Each flown trajectory (the raw DP legs ``none`` or the Bezier curve ``bezier``, joined across replans)
is evaluated at ``t_i = i delta`` against the UEs where they truly are at ``t_i``: per-UE capacity and
outage as doc/model.md defines them. One task = one layout x every speed and replan period x both
smoothings, run on the study's engines (:mod:`.engine`).
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from ..core import (DEFAULT_MISSION, InfeasibleRemainderError, Layout, Mission, Planner, ScenarioError,
                    Trajectory, joined_trajectory, random_layout, random_ue_velocities)
from ..core.evaluation import MovingNetwork, rates_moving
from ..core.objectives import OBJECTIVES, check_objective
from .stats import mean_ci

#: The compared strategies, in table order.
STRATEGIES = ("once", "replan", "predicted")
#: Readable labels of the strategies.
STRATEGY_LABELS = {
    "once": "plan once at t = 0 (initial layout)",
    "replan": "replan every k s (current layout)",
    "predicted": "plan against the predicted motion",
}
#: Smoothings flown.
SMOOTHINGS = ("none", "bezier")
#: Seed of layout j: ``seed_offset + REPLAN_SEED_BASE + j``.
REPLAN_SEED_BASE = 9000
#: Columns of ``results_per_layout.csv``.
COLUMNS = ("sweep", "speed_mps", "replan_every_s", "smoothing", "strategy", "network", "seed", "capacity",
           "outage", "log_rate", "replans", "refused")


@dataclass(frozen=True)
class ReplanStudyConfig:
    """What the study compares.

    :param networks: random layouts.
    :param n_mbs: MBSs per layout.
    :param n_ues: UEs per layout.
    :param speeds_mps: UE speeds of the speed sweep, m/s (replanning every ``replan_every_s``).
    :param replan_every_s: k of the speed sweep, s.
    :param periods_s: replan periods k of the period sweep, s (at ``period_speed_mps``).
    :param period_speed_mps: UE speed of the period sweep, m/s.
    :param margin_s: time a switch needs after the replan starts, s (the switch is the first step
        boundary at or after t + margin).
    :param objective: the planned objective.
    :param mission: the mission (T, delta, grid, radio).
    :param seed_offset: added to every layout seed.
    """

    networks: int = 50
    n_mbs: int = 4
    n_ues: int = 100
    speeds_mps: tuple[float, ...] = (0.0, 1.5, 5.0, 10.0, 20.0)
    replan_every_s: float = 40.0
    periods_s: tuple[float, ...] = (8.0, 16.0, 40.0, 80.0, 120.0)
    period_speed_mps: float = 10.0
    margin_s: float = 2.0
    objective: str = "pf"
    mission: Mission = field(default=DEFAULT_MISSION)
    seed_offset: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "speeds_mps", tuple(float(v) for v in self.speeds_mps))
        object.__setattr__(self, "periods_s", tuple(float(v) for v in self.periods_s))
        for name in ("networks", "n_mbs", "n_ues"):
            if getattr(self, name) < 1:
                raise ScenarioError(f"{name} must be >= 1, got {getattr(self, name)}")
        for name, values in (("speeds_mps", self.speeds_mps), ("period speed", (self.period_speed_mps,))):
            if not values or any(not (math.isfinite(v) and v >= 0) for v in values):
                raise ScenarioError(f"{name}: UE speeds must be finite and >= 0 m/s, got {list(values)}")
        for name, values in (("replan_every_s", (self.replan_every_s,)), ("periods_s", self.periods_s)):
            if not values or any(not (math.isfinite(v) and v > 0) for v in values):
                raise ScenarioError(f"{name}: replan periods must be finite and > 0 s, got {list(values)}")
        if not (math.isfinite(self.margin_s) and self.margin_s >= 0):
            raise ScenarioError(f"margin_s must be finite and >= 0 s, got {self.margin_s!r}")

    def seed(self, network: int) -> int:
        """Seed of layout ``network`` (0-based)."""
        return self.seed_offset + REPLAN_SEED_BASE + network

    def layout(self, network: int, speed_mps: float) -> Layout:
        """Layout ``network`` with every UE at ``speed_mps`` (0: static)."""
        seed = self.seed(network)
        base = random_layout(seed, self.n_mbs, self.n_ues, self.mission.area)
        if speed_mps == 0:
            return base
        return Layout(mbs_xy=base.mbs_xy, ue_xy=base.ue_xy,
                      ue_velocity=random_ue_velocities(seed, self.n_ues, speed_mps))

    def cases(self) -> list[tuple[str, float, float]]:
        """``(sweep, speed m/s, replan period s)`` of every evaluated case of a layout."""
        out = [("speed", v, self.replan_every_s) for v in self.speeds_mps]
        out += [("period", self.period_speed_mps, k) for k in self.periods_s]
        return out


@dataclass(frozen=True)
class CaseResult:
    """One strategy in one case, against the true motion.

    :param capacity: mean per-UE rate, bps/Hz.
    :param outage: fraction of (UE, sample) pairs below the outage threshold.
    :param log_rate: mean of log10 R_k over the (UE, sample) pairs: the PF objective J / (K (N+1)).
    :param replans: remainders switched to; :param refused: remainders refused (the flying plan kept).
    :param objective_value: J of the objective asked of :func:`judge` against the true motion,
        ``sum_i C(s_i)`` over the samples (NaN when none was asked).
    """

    capacity: float
    outage: float
    log_rate: float
    replans: int = 0
    refused: int = 0
    objective_value: float = float("nan")


def judge(mission: Mission, truth: MovingNetwork, flown: Trajectory, replans: int = 0, refused: int = 0,
          objective: str | None = None) -> CaseResult:
    """Evaluate ``flown`` (sampled at the step times) against the UEs where ``truth`` moves them.

    :param objective: also the value J of this objective (``OBJECTIVES``: the per-step reward summed).
    """
    rates = rates_moving(mission, truth, flown.times_s, flown.xy_m)
    value = float(OBJECTIVES[check_objective(objective)](rates).sum()) if objective is not None else float("nan")
    return CaseResult(capacity=float(rates.mean()), outage=float(np.mean(rates < mission.outage_threshold)),
                      log_rate=float(np.log10(rates).mean()), replans=replans, refused=refused,
                      objective_value=value)


def snapshot(mission: Mission, truth: MovingNetwork, t_s: float) -> Layout:
    """What a planner sees at mission time ``t_s`` (s): the UEs where ``truth`` has them then, frozen (static)."""
    return Layout(mbs_xy=truth.mbs_xy, ue_xy=truth.ue_positions_at(t_s, mission.area))


def replan_times(every_s: float, duration_s: float) -> list[float]:
    """The replan times of "every k s": k, 2k, ... < T (s; accumulated, as the study always has)."""
    times = []
    t = every_s
    while t < duration_s - 1e-9:
        times.append(t)
        t += every_s
    return times


def fly_replanning(
    mission: Mission, truth: MovingNetwork, objective: str, smoothing: str, every_s: float, margin_s: float,
    first: Any | None = None, planners: dict[float, Planner] | None = None, times_s: Sequence[float] | None = None,
) -> tuple[list[Any], int]:
    """The plans flown by the ``replan`` strategy: the first plan, then a remainder every ``every_s`` seconds.

    At each replan time t the planner sees the UEs where they are at t (frozen, :func:`snapshot`); a refused
    remainder (:class:`InfeasibleRemainderError`) keeps the flying plan. Returns ``(plans, refused)``.

    :param planners: cache of the snapshot planners by time (shared between smoothings).
    :param times_s: the replan times, s, increasing, instead of :func:`replan_times` of ``every_s``.
    """
    planners = {} if planners is None else planners

    def at(t: float) -> Planner:
        if t not in planners:
            planners[t] = Planner(mission, snapshot(mission, truth, t))
        return planners[t]

    plans = [first if first is not None else at(0.0).plan(objective, smoothing)]
    refused = 0
    for t in (replan_times(every_s, mission.duration) if times_s is None else times_s):
        try:
            plans.append(at(t).replan(plans[-1], t, margin_s))
        except InfeasibleRemainderError:
            refused += 1
    return plans, refused


def study_layout(config: ReplanStudyConfig, network: int) -> list[dict[str, Any]]:
    """Every row of ``results_per_layout.csv`` for layout ``network``."""
    mission, objective = config.mission, config.objective
    steps = np.arange(mission.n_steps + 1) * mission.delta
    rows = []
    by_speed: dict[float, tuple[Layout, Planner, dict[float, Planner]]] = {}
    for sweep, speed, every in config.cases():
        if speed not in by_speed:
            truth = config.layout(network, speed)
            by_speed[speed] = (truth, Planner(mission, truth), {})
        truth, informed, snapshots = by_speed[speed]
        for smoothing in SMOOTHINGS:
            once_plans, _ = fly_replanning(mission, truth, objective, smoothing, math.inf, config.margin_s,
                                           planners=snapshots)
            results = {"once": judge(mission, truth, once_plans[0].trajectory())}
            plans, refused = fly_replanning(mission, truth, objective, smoothing, every, config.margin_s,
                                            first=once_plans[0], planners=snapshots)
            results["replan"] = judge(mission, truth, joined_trajectory(plans, steps), len(plans) - 1, refused)
            results["predicted"] = judge(mission, truth, informed.plan(objective, smoothing).trajectory())
            for strategy in STRATEGIES:
                r = results[strategy]
                rows.append({"sweep": sweep, "speed_mps": speed, "replan_every_s": every, "smoothing": smoothing,
                             "strategy": strategy, "network": network, "seed": config.seed(network),
                             "capacity": r.capacity, "outage": r.outage, "log_rate": r.log_rate,
                             "replans": r.replans, "refused": r.refused})
    return rows


def study_task(task: tuple[ReplanStudyConfig, int]) -> list[dict[str, Any]]:
    """One engine task: ``(config, network)`` -> the layout's rows."""
    config, network = task
    return study_layout(config, network)


def run_replan_study(config: ReplanStudyConfig, engine: Any, progress: Callable[[str], None] | None = None
                     ) -> list[dict[str, Any]]:
    """All rows, ordered by network, from ``engine`` (:mod:`.engine`)."""
    rows: list[dict[str, Any]] = []
    tasks = [(config, j) for j in range(config.networks)]
    for done, layout_rows in enumerate(engine.map_unordered(study_task, tasks), start=1):
        rows += layout_rows
        if progress and (done == len(tasks) or done % max(1, len(tasks) // 10) == 0):
            progress(f"{done}/{len(tasks)} layouts")
    order = {key: i for i, key in enumerate(config.cases())}
    rows.sort(key=lambda r: (r["network"], order[(r["sweep"], r["speed_mps"], r["replan_every_s"])],
                             SMOOTHINGS.index(r["smoothing"]), STRATEGIES.index(r["strategy"])))
    return rows


def write_rows(rows: list[dict[str, Any]], path: Path) -> None:
    """``results_per_layout.csv``: one row per layout, case, smoothing and strategy (floats as ``repr``)."""
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(COLUMNS)
        for r in rows:
            writer.writerow([repr(r[c]) if isinstance(r[c], float) else r[c] for c in COLUMNS])


def table(rows: list[dict[str, Any]], sweep: str, smoothing: str) -> dict[tuple[float, float], dict[str, np.ndarray]]:
    """``{(speed, period): {strategy: (networks, 3) [capacity, outage, log_rate]}}`` of one sweep and smoothing."""
    out: dict[tuple[float, float], dict[str, list]] = {}
    for r in rows:
        if r["sweep"] == sweep and r["smoothing"] == smoothing:
            out.setdefault((r["speed_mps"], r["replan_every_s"]), {}).setdefault(r["strategy"], []).append(
                (r["network"], r["capacity"], r["outage"], r["log_rate"]))
    result = {}
    for key, by_strategy in out.items():
        result[key] = {s: np.array([v[1:] for v in sorted(values)]) for s, values in by_strategy.items()}
    return result


def _fmt(mean: float | np.ndarray, half: float | np.ndarray, scale: float = 1.0, digits: int = 4) -> str:
    if not np.isfinite(half):
        return f"{mean * scale:.{digits}f}"
    return f"{mean * scale:.{digits}f} ± {half * scale:.{digits}f}"


def summary_markdown(config: ReplanStudyConfig, rows: list[dict[str, Any]], wall_s: float, engine: str) -> str:
    """The study's tables: means with 95 % CIs per strategy, and paired differences from ``once``."""
    m = config.mission
    lines = [
        "# Replanning with moving UEs: what it buys",
        "",
        f"{config.networks} layouts (seeds {config.seed(0)}..{config.seed(config.networks - 1)}), {config.n_mbs} MBSs, "
        f"{config.n_ues} UEs, T = {m.duration:g} s, delta = {m.delta:g} s, objective {config.objective}; every UE at the "
        f"given speed in its own random direction, reflected at the area edges. Evaluated against the true UE "
        f"positions at t_i = i delta. Margin of a switch {config.margin_s:g} s. Means over layouts ± 95 % t "
        f"CI half-widths; differences from `once` are paired per layout (positive = better: more capacity, "
        f"less outage, higher mean log10 rate). {wall_s:.1f} s on {engine}.",
        "",
    ]
    for smoothing in SMOOTHINGS:
        for sweep, title, key_label in (
            ("speed", f"against the UE speed, replanning every {config.replan_every_s:g} s", "UE speed [m/s]"),
            ("period", f"against the replan period k, UEs at {config.period_speed_mps:g} m/s", "k [s]"),
        ):
            data = table(rows, sweep, smoothing)
            lines += [f"## Smoothing `{smoothing}`: {title}", "",
                      f"| {key_label} | strategy | capacity [bps/Hz] | outage [%] | mean log10 R (PF / K(N+1)) "
                      "| capacity gain | outage saved [points] | log10 R gain |",
                      "|---|---|---|---|---|---|---|---|"]
            for (speed, period), by in sorted(data.items()):
                key = f"{speed:g}" if sweep == "speed" else f"{period:g}"
                for strategy in STRATEGIES:
                    v = by[strategy]
                    cells = [key, strategy, _fmt(*mean_ci(v[:, 0])), _fmt(*mean_ci(v[:, 1]), scale=100, digits=2),
                             _fmt(*mean_ci(v[:, 2]))]
                    if strategy == "once":
                        cells += ["", "", ""]
                    else:
                        base = by["once"]
                        cells += [_fmt(*mean_ci(v[:, 0] - base[:, 0])),
                                  _fmt(*mean_ci(base[:, 1] - v[:, 1]), scale=100, digits=2),
                                  _fmt(*mean_ci(v[:, 2] - base[:, 2]))]
                    lines.append("| " + " | ".join(cells) + " |")
            picked = [r for r in rows if r["sweep"] == sweep and r["smoothing"] == smoothing and r["strategy"] == "replan"]
            lines += ["", f"Replans made: {sum(r['replans'] for r in picked)}, refused (too little time from the "
                      f"vehicle's state, the flying plan kept): {sum(r['refused'] for r in picked)}.", ""]
    return "\n".join(lines) + "\n"


#: Figure files of the study.
FIGURE_FILES = ("replan_vs_speed.png", "replan_vs_period.png", "replan_paths.png")

_COLOURS = {"once": "tab:gray", "replan": "tab:blue", "predicted": "tab:red"}
_STYLES = {"none": "-", "bezier": "--"}


def write_figures(config: ReplanStudyConfig, rows: list[dict[str, Any]], out: Path) -> list[Path]:
    """Capacity and outage against the UE speed and the replan period, and example paths.

    Each of the two sweep figures has the means over layouts on top and, below, the paired differences
    from ``once`` (capacity gained, outage points saved), every curve with its 95 % CI band: the layouts
    differ much more from each other than the strategies do, so the paired panels are the readable ones.
    """
    from matplotlib.figure import Figure  # lazy: matplotlib is the optional plot extra

    written = []
    for sweep, name, xlabel in (("speed", FIGURE_FILES[0], "UE speed [m/s]"),
                                ("period", FIGURE_FILES[1], "replan period k [s]")):
        fig = Figure(figsize=(10.0, 7.6), dpi=100, layout="constrained")
        axes = fig.subplots(2, 2)
        for smoothing in SMOOTHINGS:
            data = table(rows, sweep, smoothing)
            keys = sorted(data)
            xs = np.array([k[0] if sweep == "speed" else k[1] for k in keys])
            for strategy in STRATEGIES:
                for col, scale, sign in ((0, 1.0, 1.0), (1, 100.0, -1.0)):
                    panels = [(axes[0, col], [data[k][strategy][:, col] for k in keys])]
                    if strategy != "once":
                        panels.append((axes[1, col], [sign * (data[k][strategy][:, col] - data[k]["once"][:, col])
                                                      for k in keys]))
                    for ax, series in panels:
                        stats = [mean_ci(v) for v in series]
                        mean = np.array([st[0] for st in stats]) * scale
                        half = np.array([st[1] for st in stats]) * scale
                        ax.plot(xs, mean, c=_COLOURS[strategy], ls=_STYLES[smoothing], marker="o", ms=3,
                                label=f"{strategy} ({smoothing})")
                        if np.isfinite(half).all():
                            ax.fill_between(xs, mean - half, mean + half, color=_COLOURS[strategy],
                                            alpha=0.06 if ax in axes[0] else 0.12, lw=0)
        axes[0, 0].set_ylabel("mean per-UE capacity [bps/Hz]")
        axes[0, 1].set_ylabel("outage [%]")
        axes[1, 0].set_ylabel("capacity gain over 'once' [bps/Hz], paired")
        axes[1, 1].set_ylabel("outage saved over 'once' [points], paired")
        for ax in axes.ravel():
            ax.set_xlabel(xlabel)
            ax.grid(alpha=0.3)
        for ax in axes[1]:
            ax.axhline(0.0, c="black", lw=0.8)
        axes[0, 0].legend(fontsize=7)
        axes[1, 0].legend(fontsize=7)
        what = (f"replanning every {config.replan_every_s:g} s" if sweep == "speed"
                else f"UEs at {config.period_speed_mps:g} m/s")
        fig.suptitle(f"{config.networks} layouts, {config.n_mbs} MBSs, {config.n_ues} UEs, T = "
                     f"{config.mission.duration:g} s, {what}; bands: 95 % CI of the mean", fontsize=10)
        path = out / name
        fig.savefig(path, format="png")
        written.append(path)
    written.append(_paths_figure(config, out / FIGURE_FILES[2]))
    return written


def map_axes(ax: Any, area: tuple[float, float, float, float], legend_below: float) -> None:
    """A map panel: the mission area (map frame, m, 20 m margin), equal axes, labels, the legend below it."""
    x_min, y_min, x_max, y_max = area
    ax.set_xlim(x_min - 20, x_max + 20)
    ax.set_ylim(y_min - 20, y_max + 20)
    ax.set_aspect("equal")
    ax.set_xlabel("x (east) [m]")
    ax.set_ylabel("y (north) [m]")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -legend_below), ncol=2)


def _paths_figure(config: ReplanStudyConfig, path: Path) -> Path:
    """The Bezier-smoothed paths of the three strategies on layout 0 with UE tracks, at the swept speed nearest
    5 m/s (faster UEs' tracks fill the whole area)."""
    from matplotlib.figure import Figure  # lazy: matplotlib is the optional plot extra

    mission = config.mission
    speed = min(config.speeds_mps, key=lambda v: (abs(v - 5.0), -v))
    truth = config.layout(0, speed)
    informed = Planner(mission, truth)
    dense = np.linspace(0.0, mission.duration, 20 * mission.n_steps + 1)
    plans, _ = fly_replanning(mission, truth, config.objective, "bezier", config.replan_every_s, config.margin_s)
    paths = {
        "once": plans[0].trajectory(dense).xy_m,
        "replan": joined_trajectory(plans, dense).xy_m,
        "predicted": informed.plan(config.objective, "bezier").trajectory(dense).xy_m,
    }
    fig = Figure(figsize=(6.4, 7.0), dpi=100, layout="constrained")
    ax = fig.add_subplot()
    tracks = np.stack([truth.ue_positions_at(t, mission.area) for t in dense[::4]])
    for k in range(tracks.shape[1]):
        ax.plot(tracks[:, k, 0], tracks[:, k, 1], c="0.75", lw=0.6, zorder=1)
    ax.scatter(tracks[0, :, 0], tracks[0, :, 1], s=6, c="0.5", label="UE at t = 0 (grey: its track)", zorder=2)
    ax.scatter(truth.mbs_xy[:, 0], truth.mbs_xy[:, 1], s=90, marker="^", c="black", label="MBS", zorder=4)
    for strategy, xy in paths.items():
        ax.plot(xy[:, 0], xy[:, 1], c=_COLOURS[strategy], lw=2.0, label=STRATEGY_LABELS[strategy], zorder=5)
    switches = np.array([p.start_xy for p in plans[1:]]).reshape(-1, 2)
    ax.scatter(switches[:, 0], switches[:, 1], marker="x", s=40, c="tab:blue", label="switch to a remainder", zorder=6)
    map_axes(ax, mission.area, legend_below=0.09)
    ax.set_title(f"layout seed {config.seed(0)}, UEs at {speed:g} m/s, Bezier, replanning every "
                 f"{config.replan_every_s:g} s", fontsize=9)
    fig.savefig(path, format="png")
    return path
