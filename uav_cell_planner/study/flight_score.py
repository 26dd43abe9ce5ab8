"""Scoring a flown flight (issue 19 item 3): the vehicle's logged positions against the true UE motion,
beside what plan-once, replan-every-k and an ideal switch would have flown in the same network.

Pure numpy over arrays (no ROS, no file): the log is decoded by
:mod:`uav_cell_planner.ros.flight_log.flown`, the command is ``uav-cell-reproduce score-flight``.
Every strategy is scored the same way, by :func:`~.replan.judge`: its positions at the step times
``t_i = i delta`` (i = 0..N, mission time, s) against the UEs where the truth has them at ``t_i``,
per doc/model.md (mean per-UE capacity, outage, the objective's J). The strategies:

- ``flown``: the vehicle's logged positions (map frame, m), linearly interpolated at ``t_i``;
- ``planned``: the node's last published ``planned_path`` (the plan it meant the vehicle to fly,
  rests joined), interpolated at ``t_i`` (absent when the log has none);
- ``once``: the plan on the UEs as they are at t = 0, flown exactly;
- ``every``: the same first plan, then :meth:`~uav_cell_planner.core.Planner.replan` every k s
  on the snapshot at t (switch at the first step boundary at or after t + margin);
- ``ideal``: a replan at every change of the UE stream, on the UEs of that change, taking over at the
  first step boundary at or after it (no margin, no write latency); of several changes before one
  boundary only the last counts (the earlier rests would be replaced at the same boundary, from the
  same state).

The truth is a :class:`~uav_cell_planner.core.evaluation.MovingNetwork`: the recorded stream
(:class:`UeStream`), a :class:`~uav_cell_planner.core.ue_motion.RandomWaypointUes` or a scenario's layout.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..core import Layout, Mission, Planner, ScenarioError, Trajectory, joined_trajectory
from ..core.evaluation import MovingNetwork
from .replan import CaseResult, fly_replanning, judge, map_axes

#: The scored strategies, in table order.
FLIGHT_STRATEGIES = ("flown", "planned", "once", "every", "ideal")
#: What each row is.
FLIGHT_LABELS = {
    "flown": "flown (logged vehicle positions)",
    "planned": "planned (last planned_path of the log)",
    "once": "plan once at t = 0",
    "every": "replan every k s",
    "ideal": "ideal switch (every change, next step)",
}


@dataclass(frozen=True, eq=False)
class UeStream:
    """UE positions recorded as keyframes (a ``ue_state`` stream, layouts), as a :class:`MovingNetwork`.

    Between two keyframes ``f`` and ``f + 1`` the positions are interpolated linearly when
    ``interpolate[f]`` (two clouds of one moving stream); otherwise (the next is a layout that replaces it,
    or there is none) keyframe ``f`` moves on by the motion model of doc/model.md from its velocities
    (constant velocity, reflected at the edges of the mission area; a layout without velocities holds);
    before the first keyframe the first one's motion is run backwards.

    :param mbs_xy: (M, 2) MBS positions, m, map frame.
    :param times_s: (F,) mission times of the keyframes, s, strictly increasing.
    :param ue_xy: (F, K, 2) UE positions, m, map frame.
    :param interpolate: (F - 1,) bool per segment (default: all True).
    :param ue_velocity: (F, K, 2) UE velocities, m/s (default: zeros, static keyframes).
    """

    mbs_xy: np.ndarray
    times_s: np.ndarray
    ue_xy: np.ndarray
    interpolate: np.ndarray | None = None
    ue_velocity: np.ndarray | None = None

    def __post_init__(self) -> None:
        times = np.asarray(self.times_s, dtype=np.float64).reshape(-1)
        xy = np.asarray(self.ue_xy, dtype=np.float64)
        if times.size == 0:
            raise ScenarioError("UE stream: no UE positions (no keyframe)")
        if xy.ndim != 3 or xy.shape[0] != times.size or xy.shape[2] != 2 or xy.shape[1] == 0:
            raise ScenarioError(f"UE stream: positions of shape {xy.shape} for {times.size} times "
                                f"(expected ({times.size}, K, 2), K >= 1)")
        if not np.isfinite(times).all() or (np.diff(times) <= 0).any():
            raise ScenarioError(f"UE stream: keyframe times must be finite and strictly increasing, got "
                                f"{times[:8].tolist()}{' ...' if times.size > 8 else ''} s")
        interpolate = (np.ones(times.size - 1, dtype=bool) if self.interpolate is None
                       else np.asarray(self.interpolate, dtype=bool).reshape(-1))
        if interpolate.size != times.size - 1:
            raise ScenarioError(f"UE stream: {interpolate.size} interpolation flags for {times.size - 1} segments")
        object.__setattr__(self, "times_s", times)
        object.__setattr__(self, "ue_xy", xy)
        object.__setattr__(self, "interpolate", interpolate)
        velocity = np.zeros_like(xy) if self.ue_velocity is None else np.asarray(self.ue_velocity, dtype=np.float64)
        if velocity.shape != xy.shape:
            raise ScenarioError(f"UE stream: velocities of shape {velocity.shape} for positions of shape {xy.shape}")
        object.__setattr__(self, "ue_velocity", velocity)
        object.__setattr__(self, "mbs_xy", np.asarray(self.mbs_xy, dtype=np.float64).reshape(-1, 2))

    @property
    def n_ues(self) -> int:
        return int(self.ue_xy.shape[1])

    def ue_positions_at(self, t_s: float, area: tuple[float, float, float, float]) -> np.ndarray:
        """(K, 2) positions, m, at mission time ``t_s`` (s); ``area``: the mission area, m (for the reflections)."""
        times = self.times_s
        f = max(0, int(np.searchsorted(times, t_s, side="right")) - 1)
        if t_s >= times[f] and f < times.size - 1 and self.interpolate[f]:  # type: ignore[index]  # an array
            share = (t_s - times[f]) / (times[f + 1] - times[f])
            return self.ue_xy[f] + share * (self.ue_xy[f + 1] - self.ue_xy[f])
        keyframe = Layout(mbs_xy=self.mbs_xy, ue_xy=self.ue_xy[f], ue_velocity=self.ue_velocity[f],  # type: ignore[index]
                          time_s=float(times[f]))
        return keyframe.ue_positions_at(float(t_s), area)

    def change_times(self) -> np.ndarray:
        """Mission times, s, of the keyframes whose positions differ from the previous one's (the first excluded)."""
        changed = np.any(self.ue_xy[1:] != self.ue_xy[:-1], axis=(1, 2))
        return self.times_s[1:][changed]


@dataclass(frozen=True)
class FlightInputs:
    """What a flight log gives the score (decoded by the ROS side).

    :param mission: the flown plan's mission (T, delta, grid, radio).
    :param objective: its objective; :param smoothing: its smoothing.
    :param track_times_s: (P,) mission times of the vehicle's logged positions, s, increasing.
    :param track_xy: (P, 2) the positions, m, map frame.
    :param stream: the recorded UE positions (None: the log has no UE layout).
    :param planned: the last ``planned_path`` (mission times and positions), or None.
    :param margin_s: the node's ``replan_margin`` when the log records it, s (else None).
    :param notes: what decoding skipped or assumed, one line each.
    """

    mission: Mission
    objective: str
    smoothing: str
    track_times_s: np.ndarray
    track_xy: np.ndarray
    stream: UeStream | None = None
    planned: Trajectory | None = None
    margin_s: float | None = None
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class FlightScore:
    """The scored rows and what they were scored on.

    :param rows: strategy -> :class:`~.replan.CaseResult` (``objective_value`` = J against the truth).
    :param every_s: k, s; :param margin_s: the switch margin of ``every``, s.
    :param changes: changes of the stream seen by ``ideal``; :param truth: what the truth was.
    :param largest_gap_s: the largest time between two logged positions within the mission, s.
    """

    rows: dict[str, CaseResult]
    mission: Mission
    objective: str
    smoothing: str
    every_s: float
    margin_s: float
    truth: str
    changes: int
    largest_gap_s: float
    notes: tuple[str, ...] = field(default=())
    #: strategy -> (N + 1, 2) its positions at the step times, m (for the figure).
    paths: dict[str, np.ndarray] = field(default_factory=dict)

    def gains(self) -> dict[str, dict[str, float]]:
        """Each row minus ``once``: capacity (bps/Hz), outage (points, positive = less), J."""
        base = self.rows["once"]
        return {name: {"capacity": r.capacity - base.capacity, "outage_points": 100.0 * (base.outage - r.outage),
                       "objective_value": r.objective_value - base.objective_value}
                for name, r in self.rows.items()}

    def to_json(self) -> dict[str, Any]:
        """Plain values for ``--json``."""
        return {
            "objective": self.objective, "smoothing": self.smoothing, "duration_s": self.mission.duration,
            "delta_s": self.mission.delta, "every_s": self.every_s, "margin_s": self.margin_s, "truth": self.truth,
            "stream_changes": self.changes, "largest_pose_gap_s": self.largest_gap_s, "notes": list(self.notes),
            "rows": {name: {"capacity": r.capacity, "outage": r.outage, "objective_value": r.objective_value,
                            "log_rate": r.log_rate, "replans": r.replans, "refused": r.refused,
                            **{f"gain_{k}": v for k, v in self.gains()[name].items()}}
                     for name, r in self.rows.items()},
        }


def step_times(mission: Mission) -> np.ndarray:
    """t_i = i delta, i = 0..N, s."""
    return np.arange(mission.n_steps + 1) * mission.delta


def sampled(times_s: np.ndarray, xy: np.ndarray, at_s: np.ndarray, what: str, max_gap_s: float) -> Trajectory:
    """``xy`` (P, 2) at ``times_s`` (P,) interpolated linearly at ``at_s`` (mission times, s), as a Trajectory.

    :raises ScenarioError: naming the first of ``at_s`` farther than ``max_gap_s`` outside the recorded span.
    """
    times = np.asarray(times_s, dtype=np.float64)
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if times.size == 0:
        raise ScenarioError(f"{what}: no position")
    outside = (at_s < times[0] - max_gap_s) | (at_s > times[-1] + max_gap_s)
    if outside.any():
        t = float(at_s[outside][0])
        raise ScenarioError(f"{what}: positions span mission time {times[0]:.2f}..{times[-1]:.2f} s, not the step "
                            f"time {t:g} s of 0..{float(at_s[-1]):g} s (by more than {max_gap_s:g} s)")
    out = np.column_stack([np.interp(at_s, times, xy[:, 0]), np.interp(at_s, times, xy[:, 1])])
    return Trajectory(times_s=np.asarray(at_s, dtype=np.float64), xy_m=out, velocity_mps=np.zeros_like(out))


def ideal_times(changes_s: Sequence[float] | np.ndarray, mission: Mission) -> list[float]:
    """The replans of the ideal switch: per step boundary after 0 and before T, the last change at or before it
    (a change at ``c`` takes over at the first boundary ``i delta >= c``), increasing, s."""
    delta, n = mission.delta, mission.n_steps
    last: dict[int, float] = {}
    for c in sorted(float(v) for v in changes_s):
        step = max(1, math.ceil(c / delta - 1e-9))  # the first boundary at or after c (a change at 0 is the plan)
        if c > 0 and step < n:
            last[step] = c
    return [last[s] for s in sorted(last)]


def score_flight(inputs: FlightInputs, truth: MovingNetwork, truth_name: str, every_s: float = 10.0,
                 margin_s: float | None = None, changes_s: Sequence[float] | np.ndarray | None = None,
                 max_gap_s: float = 2.0) -> FlightScore:
    """Score the flight of ``inputs`` and the four alternatives against ``truth`` (see the module docstring).

    :param every_s: k of ``every``, s (> 0).
    :param margin_s: switch margin of ``every``, s (>= 0); default the log's ``replan_margin``, else 2 s.
    :param changes_s: mission times of the stream's changes for ``ideal``, s; default those of
        ``inputs.stream``, else (no stream) every step boundary.
    :param max_gap_s: how far before 0 or after T the logged positions may stop, s.
    :raises ScenarioError: bad k or margin, a track that does not cover the mission.
    """
    if not (math.isfinite(every_s) and every_s > 0):
        raise ScenarioError(f"--every must be a finite number of seconds > 0, got {every_s!r}")
    margin = inputs.margin_s if margin_s is None else margin_s
    margin = 2.0 if margin is None else float(margin)
    if not (math.isfinite(margin) and margin >= 0):
        raise ScenarioError(f"--margin must be a finite number of seconds >= 0, got {margin!r}")
    mission, objective, smoothing = inputs.mission, inputs.objective, inputs.smoothing
    times = step_times(mission)
    flown = sampled(inputs.track_times_s, inputs.track_xy, times, "vehicle_pose", max_gap_s)
    inside = inputs.track_times_s[(inputs.track_times_s >= 0) & (inputs.track_times_s <= mission.duration)]
    gap = float(np.diff(np.concatenate([[0.0], inside, [mission.duration]])).max())
    rows = {"flown": judge(mission, truth, flown, objective=objective)}
    paths = {"flown": flown.xy_m}
    if inputs.planned is not None:
        planned = sampled(inputs.planned.times_s, inputs.planned.xy_m, times, "planned_path", 1e-6)
        rows["planned"] = judge(mission, truth, planned, objective=objective)
        paths["planned"] = planned.xy_m
    planners: dict[float, Planner] = {}
    once, _ = fly_replanning(mission, truth, objective, smoothing, math.inf, margin, planners=planners)
    rows["once"] = judge(mission, truth, once[0].trajectory(times), objective=objective)
    paths["once"] = once[0].trajectory(times).xy_m
    plans, refused = fly_replanning(mission, truth, objective, smoothing, every_s, margin, first=once[0],
                                    planners=planners)
    rows["every"] = judge(mission, truth, joined_trajectory(plans, times), len(plans) - 1, refused, objective)
    paths["every"] = joined_trajectory(plans, times).xy_m
    if changes_s is None:
        changes_s = inputs.stream.change_times() if inputs.stream is not None else times[1:-1]
    ideal, refused = fly_replanning(mission, truth, objective, smoothing, math.inf, 0.0, first=once[0],
                                    planners=planners, times_s=ideal_times(changes_s, mission))
    rows["ideal"] = judge(mission, truth, joined_trajectory(ideal, times), len(ideal) - 1, refused, objective)
    paths["ideal"] = joined_trajectory(ideal, times).xy_m
    return FlightScore(rows=rows, mission=mission, objective=objective, smoothing=smoothing, every_s=float(every_s),
                       margin_s=margin, truth=truth_name, changes=len(changes_s), largest_gap_s=gap,
                       notes=inputs.notes, paths=paths)


def score_table(score: FlightScore) -> list[str]:
    """The table ``score-flight`` prints: one row per strategy, gains over ``once``."""
    m = score.mission
    lines = [
        f"objective {score.objective} ({score.smoothing}), T = {m.duration:g} s, delta = {m.delta:g} s; truth: "
        f"{score.truth}; scored at t_i = i delta (N + 1 = {m.n_steps + 1} samples)",
        f"replan every k = {score.every_s:g} s (margin {score.margin_s:g} s); ideal: stream changes {score.changes}; "
        f"largest gap between logged positions {score.largest_gap_s:.2f} s",
        "",
        f"{'strategy':42s} {'capacity':>9s} {'outage':>7s} {'J':>11s} {'replans':>15s} {'d capacity':>10s} "
        f"{'d outage':>9s} {'d J':>9s}",
        f"{'':42s} {'[bps/Hz]':>9s} {'[%]':>7s} {'':>11s} {'':>15s} {'vs once':>10s} {'[points]':>9s} "
        f"{'vs once':>9s}",
    ]
    gains = score.gains()
    for name in FLIGHT_STRATEGIES:
        if name not in score.rows:
            continue
        r, g = score.rows[name], gains[name]
        replans = f"{r.replans}" + (f" ({r.refused} refused)" if r.refused else "") if name in ("every", "ideal") else ""
        lines.append(f"{FLIGHT_LABELS[name]:42s} {r.capacity:9.4f} {100 * r.outage:7.2f} {r.objective_value:11.2f} "
                     f"{replans:>15s} {g['capacity']:+10.4f} {g['outage_points']:+9.2f} {g['objective_value']:+9.2f}")
    lines += [f"note: {n}" for n in score.notes]
    return lines


_COLOURS = {"flown": "black", "planned": "tab:green", "once": "tab:gray", "every": "tab:blue", "ideal": "tab:red"}


def write_flight_figure(score: FlightScore, inputs: FlightInputs, truth: MovingNetwork, path: Any) -> Any:
    """A PNG: the logged track, each strategy's positions at the step times, the MBSs and the UE tracks
    (the truth at the step times), map frame, m; and each row's capacity against the time (per step)."""
    from matplotlib.figure import Figure  # lazy: matplotlib is the optional plot extra

    from ..core.evaluation import rates_moving

    mission = score.mission
    times = step_times(mission)
    fig = Figure(figsize=(12.0, 6.0), dpi=100, layout="constrained")
    ax, cap = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.1, 1.0]})
    tracks = np.stack([truth.ue_positions_at(float(t), mission.area) for t in times])
    ax.scatter(tracks[1:, :, 0].ravel(), tracks[1:, :, 1].ravel(), s=1.0, c="0.8", zorder=1,
               label="UEs at t_i > 0 (a replaced layout jumps)")
    ax.scatter(tracks[0, :, 0], tracks[0, :, 1], s=5, c="0.45", label="UE at t = 0", zorder=2)
    ax.scatter(truth.mbs_xy[:, 0], truth.mbs_xy[:, 1], s=80, marker="^", c="black", label="MBS", zorder=4)
    inside = (inputs.track_times_s >= 0) & (inputs.track_times_s <= mission.duration)
    ax.plot(inputs.track_xy[inside, 0], inputs.track_xy[inside, 1], c="black", lw=0.8, ls=":",
            label="vehicle_pose (logged)", zorder=5)
    for name, xy in score.paths.items():
        ax.plot(xy[:, 0], xy[:, 1], c=_COLOURS[name], lw=1.6, marker="o", ms=2.5, label=FLIGHT_LABELS[name],
                zorder=6 if name == "flown" else 5)
        per_step = rates_moving(mission, truth, times, xy).mean(axis=1)
        cap.plot(times, per_step, c=_COLOURS[name], lw=1.4, marker="o", ms=2.5,
                 label=f"{name}: {score.rows[name].capacity:.4f} bps/Hz")
    map_axes(ax, mission.area, legend_below=0.1)
    cap.set_xlabel("mission time t_i [s]")
    cap.set_ylabel("mean per-UE capacity at t_i [bps/Hz]")
    cap.grid(alpha=0.3)
    cap.legend(fontsize=7)
    fig.suptitle(f"{score.objective} ({score.smoothing}), T = {mission.duration:g} s; truth: {score.truth}",
                 fontsize=9)
    fig.savefig(path, format="png")
    return path
