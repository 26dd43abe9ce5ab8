"""A flight as the planner node's MCAP log holds it, decoded for ``uav-cell-reproduce score-flight``.

Gives a :class:`~uav_cell_planner.study.flight_score.FlightInputs` (arrays only; the score itself is
:mod:`uav_cell_planner.study.flight_score`):

- **the flown plan**: the last plan record (``/uav_cell_planner/plan_inputs``) of a plan from step 0
  logged before the flight began (the first ``/flight_progress``, else the first ``/vehicle_pose``;
  the first record if none is before): its mission, objective, smoothing, frame and mission start;
- **the mission clock**: node time (ns) -> mission time (s) from ``/flight_progress`` (its ``t_s``, the
  flight's own clock, against each message's log time: interpolated, extended at the ends with the
  mean rate), so a paused or sped-up mission clock is followed; without two progress messages,
  ``(node time - mission start) / 1e9``;
- **the track**: every ``/vehicle_pose`` (geometry_msgs/PoseStamped, map frame, x, y) at the mission
  time of its stamp;
- **the UE stream**: every ``/ue_state`` cloud the node received (decoded by the node's own
  :func:`~uav_cell_planner.ros.ue_state.read_ue_state`; the positions, with their velocities, hold at
  stamp - mission start, :func:`~uav_cell_planner.ros.ue_state.layout_time_s`) and every ``/ue_layout``
  (static, from the mission time it was received); a cloud the node refused too is skipped and counted
  in the notes;
  the MBSs of the flown plan's record;
- **the plan**: the last ``/planned_path`` of the flight (poses at stamp - mission start);
- ``replan_margin`` of the last ``/uav_cell_planner/parameters`` record that has it.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from ...core import ScenarioError, Trajectory
from ...log import topics as T
from ...log.contents import LogContents, RecordedMessage
from ...log.plan_inputs import PlanInputs, layout_digest
from ...core.evaluation import MovingNetwork
from ...log.reader import read_log
from ...study.flight_score import FlightInputs, FlightScore, UeStream, score_flight
from ..conversions import time_ns
from ..ue_state import layout_time_s, read_ue_state
from .check import path_arrays, pose_array_xy
from .codec import UndecodableMessage, deserialize, format_time
from .parameter_events import event_values

NS_PER_S = 1_000_000_000


def _decoded(messages: list[RecordedMessage], notes: list[str]) -> list[tuple[RecordedMessage, Any]]:
    """``(record, message)`` of each record that decodes; the others named in ``notes``."""
    out = []
    for record in messages:
        try:
            out.append((record, deserialize(record)))
        except UndecodableMessage as err:
            notes.append(f"skipped: {err}")
    return out


def _plans(contents: LogContents) -> list[tuple[int, PlanInputs]]:
    """``(log time ns, inputs)`` of every readable plan record, in file order."""
    plans = []
    for record in contents.on(T.PLAN_INPUTS):
        try:
            plans.append((record.log_time_ns, PlanInputs.from_values(event_values(deserialize(record)))))
        except (KeyError, ValueError, TypeError, ScenarioError):  # UndecodableMessage too
            continue
    return plans


class MissionClock:
    """Node time (ns since the epoch) -> mission time (s), from ``/flight_progress`` or the mission start."""

    def __init__(self, mission_start_ns: int, progress: list[tuple[int, float]]) -> None:
        self.start_ns = int(mission_start_ns)
        pairs = sorted(progress)
        self.node_ns = np.array([p[0] for p in pairs], dtype=np.int64)
        # a mission clock never runs backwards (a repeated or late progress value is held)
        self.mission_s = np.maximum.accumulate(np.array([p[1] for p in pairs], dtype=np.float64))
        self.from_progress = self.node_ns.size >= 2 and self.node_ns[-1] > self.node_ns[0]

    def __call__(self, node_ns: np.ndarray) -> np.ndarray:
        ns = np.asarray(node_ns, dtype=np.int64)
        if not self.from_progress:
            return (ns - self.start_ns) / NS_PER_S
        x = (ns - self.node_ns[0]) / NS_PER_S
        xp = (self.node_ns - self.node_ns[0]) / NS_PER_S
        rate = (self.mission_s[-1] - self.mission_s[0]) / xp[-1]  # mission s per node s
        inside = np.interp(x, xp, self.mission_s)
        before = self.mission_s[0] + (x - xp[0]) * rate
        after = self.mission_s[-1] + (x - xp[-1]) * rate
        return np.where(x < xp[0], before, np.where(x > xp[-1], after, inside))


def _progress(contents: LogContents, notes: list[str]) -> list[tuple[int, float]]:
    """``(log time ns, t_s)`` of every ``/flight_progress`` (its ``t_s`` found by the label of ``layout.dim[0]``)."""
    out = []
    for record, msg in _decoded(contents.on(T.FLIGHT_PROGRESS), notes):
        labels = msg.layout.dim[0].label.split(",") if msg.layout.dim else []
        if "t_s" not in labels or len(msg.data) != len(labels):
            notes.append(f"skipped: /flight_progress at {format_time(record.log_time_ns)} has no t_s "
                         f"(labels {labels})")
            continue
        value = float(msg.data[labels.index("t_s")])
        if np.isfinite(value):
            out.append((record.log_time_ns, value))
    return out


def _flown_plan(plans: list[tuple[int, PlanInputs]], began_ns: int) -> PlanInputs:
    whole = [(t, p) for t, p in plans if p.from_step == 0]
    before = [p for t, p in whole if t <= began_ns]
    return before[-1] if before else (whole or plans)[0][1]


def _stream(contents: LogContents, plan: PlanInputs, clock: MissionClock, notes: list[str]) -> UeStream | None:
    """The recorded UE positions as keyframes (see the module docstring); None without any."""
    mbs_xy = None
    frames: list[tuple[float, int, np.ndarray, bool, np.ndarray]] = []  # (time, order, xy, cloud, velocity)
    refused = 0
    role = {contents.topic(t): t for t in T.LAYOUTS}
    for order, record in enumerate(m for m in contents.messages if m.topic in role):
        kind = role[record.topic]
        try:
            msg = deserialize(record)
        except UndecodableMessage as err:
            notes.append(f"skipped: {err}")
            continue
        if kind == T.MBS_LAYOUT:
            if mbs_xy is None or layout_digest(record.data) == plan.mbs_layout_sha256:
                mbs_xy = pose_array_xy(msg)
            continue
        if msg.header.frame_id != plan.frame_id:
            notes.append(f"skipped: {record.topic} at {format_time(record.log_time_ns)} in frame "
                         f"{msg.header.frame_id!r}, not {plan.frame_id!r}")
            continue
        if kind == T.UE_STATE:
            try:
                state = read_ue_state(msg, None, record.topic)
            except ScenarioError:
                refused += 1
                continue
            frames.append((layout_time_s(state.stamp_ns, plan.mission_start_ns), order, state.xy, True,
                           state.velocity))
        else:
            xy = pose_array_xy(msg)
            frames.append((float(clock(np.array([record.log_time_ns]))[0]), order, xy, False, np.zeros_like(xy)))
    if refused:
        notes.append(f"{refused} /ue_state cloud(s) not readable (refused by the node too): skipped")
    if not frames:
        return None
    if mbs_xy is None:
        raise ScenarioError("the log has UE positions but no /mbs_layout: no network to score against")
    frames.sort(key=lambda f: (f[0], f[1]))
    kept: list[tuple[float, int, np.ndarray, bool, np.ndarray]] = []
    for frame in frames:  # one keyframe per time: the last received
        if kept and frame[0] == kept[-1][0]:
            kept[-1] = frame
        else:
            kept.append(frame)
    counts = {f[2].shape[0] for f in kept}
    if len(counts) > 1:
        first = kept[0][2].shape[0]
        other = next(f for f in kept if f[2].shape[0] != first)
        raise ScenarioError(f"the recorded UE layouts do not have one UE count: {first} UEs at t = {kept[0][0]:.2f} s, "
                            f"{other[2].shape[0]} at t = {other[0]:.2f} s (a stream must keep its UEs)")
    return UeStream(mbs_xy=mbs_xy, times_s=np.array([f[0] for f in kept]), ue_xy=np.stack([f[2] for f in kept]),
                    interpolate=np.array([a[3] and b[3] for a, b in zip(kept, kept[1:])], dtype=bool),
                    ue_velocity=np.stack([f[4] for f in kept]))


def _planned(contents: LogContents, plan: PlanInputs, notes: list[str]) -> Trajectory | None:
    """The last ``/planned_path`` on the flown plan's mission start, at its mission times."""
    for _, msg in reversed(_decoded(contents.on(T.PLANNED_PATH), notes)):
        xyz, stamps, _ = path_arrays(msg)
        if stamps.size and int(stamps[0]) == plan.mission_start_ns:
            times = (stamps - plan.mission_start_ns) / NS_PER_S
            return Trajectory(times_s=times, xy_m=xyz[:, :2].copy(), velocity_mps=np.zeros((times.size, 2)))
    notes.append("no /planned_path on the flown plan's mission start: no 'planned' row")
    return None


def _margin(contents: LogContents) -> float | None:
    for record in reversed(contents.on(T.PARAMETERS)):
        try:
            values = event_values(deserialize(record))
        except UndecodableMessage:
            continue
        if isinstance(values.get("replan_margin"), (int, float)):
            return float(values["replan_margin"])
    return None


def flight_inputs(contents: LogContents) -> FlightInputs:
    """Decode the flight of a planner log (see the module docstring).

    :raises ScenarioError: naming what is missing: no plan record, no ``/vehicle_pose``, poses in another
        frame than the plan's, UE layouts of different counts, UE positions without an MBS layout.
    """
    notes: list[str] = []
    plans = _plans(contents)
    if not plans:
        raise ScenarioError("the log has no readable plan record (/uav_cell_planner/plan_inputs): no mission to "
                            "score against")
    poses = _decoded(contents.on(T.VEHICLE_POSE), notes)
    if not poses:
        raise ScenarioError("the log has no /vehicle_pose message: no flown position to score (was a vehicle "
                            "connected, mavlink_url set?)")
    progress = _progress(contents, notes)
    began_ns = progress[0][0] if progress else poses[0][0].log_time_ns
    plan = _flown_plan(plans, began_ns)
    frames = {msg.header.frame_id for _, msg in poses}
    if frames != {plan.frame_id}:
        raise ScenarioError(f"/vehicle_pose in frame(s) {sorted(frames)}, the plan in {plan.frame_id!r}")
    clock = MissionClock(plan.mission_start_ns, progress)
    if not clock.from_progress:
        notes.append("fewer than two /flight_progress messages: mission time = vehicle_pose stamp - mission start")
    stamps = np.array([time_ns(msg.header.stamp) for _, msg in poses], dtype=np.int64)
    order = np.argsort(stamps, kind="stable")
    times = clock(stamps[order])
    xy = np.array([[msg.pose.position.x, msg.pose.position.y] for _, msg in poses], dtype=np.float64)[order]
    keep = np.concatenate([[True], np.diff(times) > 0])  # one position per mission time
    return FlightInputs(mission=plan.mission, objective=plan.objective, smoothing=plan.smoothing,
                        track_times_s=times[keep], track_xy=xy[keep], stream=_stream(contents, plan, clock, notes),
                        planned=_planned(contents, plan, notes), margin_s=_margin(contents), notes=tuple(notes))


def score_log(path: Any, truth: MovingNetwork | None = None, truth_name: str = "", every_s: float = 10.0,
              margin_s: float | None = None) -> FlightScore:
    """``uav-cell-reproduce score-flight`` as a call (for a test of a flight): the log at ``path`` scored
    against ``truth`` (default: the log's UE layouts) with replan-every-``every_s`` (s).

    :raises ScenarioError: as :func:`flight_inputs`, or a log without UE layouts and no ``truth``.
    :raises LogReadError: not an MCAP file.
    """
    inputs = flight_inputs(read_log(path))
    if truth is None:
        if inputs.stream is None:
            raise ScenarioError("the log has no UE layout (/ue_state or /ue_layout): give the truth")
        truth, truth_name = inputs.stream, truth_name or "the log's UE layouts"
    return score_flight(inputs, truth, truth_name or "given", every_s=every_s, margin_s=margin_s)
