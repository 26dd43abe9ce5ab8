"""Re-plan every recorded plan offline with the core and compare it with the recorded paths.

For plan record i (``/uav_cell_planner/plan_inputs``) the layouts are the recorded
``/ue_layout`` (or ``/ue_state``, for a plan whose record names a ``ue_state_sha256``: the UEs with
their velocities, positions holding at the cloud's stamp - mission start, decoded by the node's own
:func:`~uav_cell_planner.ros.ue_state.read_ue_state`) and ``/mbs_layout`` messages whose CDR bytes
have the recorded sha256; the paths
are the first ``/planned_path`` and ``/waypoint_path`` after the record. A plan is reproduced when
both paths have the expected number of poses, every pose is within :data:`POSITION_TOL_M` of the
core's position (x, y; z = UAV height), every pose stamp equals
:func:`uav_cell_planner.core.mission_stamps_ns` exactly, and every frame id matches.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...core import Layout, Plan, Planner, ScenarioError, joined_trajectory, mission_stamps_ns, sample_times
from ...log import topics as T
from ...log.plan_inputs import PlanInputs, layout_digest
from ...log.contents import LogContents, RecordedMessage
from ..conversions import time_ns
from ..ue_state import UeState, layout_time_s, read_ue_state
from .codec import UndecodableMessage, deserialize, format_time
from .parameter_events import event_values

POSITION_TOL_M = 1e-9


def pose_array_xy(msg: Any) -> np.ndarray:
    """(P, 2) x, y of a ``PoseArray``'s poses, m."""
    return np.array([[p.position.x, p.position.y] for p in msg.poses], dtype=np.float64).reshape(-1, 2)


def path_arrays(msg: Any) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(P, 3) positions, (P,) stamps in ns and frame ids of a ``nav_msgs/Path``'s poses."""
    xyz = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in msg.poses],
                   dtype=np.float64).reshape(-1, 3)
    stamps = np.array([time_ns(p.header.stamp) for p in msg.poses], dtype=np.int64)
    return xyz, stamps, [p.header.frame_id for p in msg.poses]


@dataclass
class PlanCheck:
    """Outcome for one recorded plan."""

    index: int
    log_time_ns: int
    inputs: PlanInputs | None
    differences: list[str] = field(default_factory=list)
    max_error_m: float = 0.0

    @property
    def ok(self) -> bool:
        return not self.differences

    def describe(self) -> str:
        head = f"plan {self.index} at {format_time(self.log_time_ns)}"
        if self.ok:
            return f"{head}: reproduced (max position error {self.max_error_m:.3g} m)"
        return f"{head}: DIFFERS: " + "; ".join(self.differences)


@dataclass
class CheckReport:
    plans: list[PlanCheck]
    problems: list[str]

    @property
    def ok(self) -> bool:
        return bool(self.plans) and all(p.ok for p in self.plans) and not self.problems


def _compare(name: str, msg: Any, xy: np.ndarray, z: float, stamps: np.ndarray, frame_id: str,
             out: PlanCheck) -> None:
    got_xyz, got_stamps, frames = path_arrays(msg)
    if msg.header.frame_id != frame_id:
        out.differences.append(f"{name} frame {msg.header.frame_id!r}, expected {frame_id!r}")
    if got_xyz.shape[0] != xy.shape[0]:
        out.differences.append(f"{name} has {got_xyz.shape[0]} poses, expected {xy.shape[0]}")
        return
    error = np.abs(got_xyz - np.column_stack([xy, np.full(xy.shape[0], z)]))
    worst = int(np.argmax(error.max(axis=1))) if error.size else 0
    max_error = float(error.max()) if error.size else 0.0
    out.max_error_m = max(out.max_error_m, max_error)
    if not max_error <= POSITION_TOL_M:
        out.differences.append(
            f"{name} pose {worst} at ({got_xyz[worst, 0]:.9f}, {got_xyz[worst, 1]:.9f}, {got_xyz[worst, 2]:.9f}) m, "
            f"expected ({xy[worst, 0]:.9f}, {xy[worst, 1]:.9f}, {z:.9f}) m (error {max_error:.3g} m)"
        )
    bad = np.flatnonzero(got_stamps != stamps)
    if bad.size:
        i = int(bad[0])
        out.differences.append(
            f"{name} pose {i} stamp {int(got_stamps[i])} ns, expected {int(stamps[i])} ns ({bad.size} stamps differ)"
        )
    wrong = [i for i, f in enumerate(frames) if f != frame_id]
    if wrong:
        out.differences.append(f"{name} pose {wrong[0]} frame {frames[wrong[0]]!r}, expected {frame_id!r}")


def check_log(contents: LogContents) -> CheckReport:
    """Re-plan every plan record of ``contents`` and compare (see the module docstring)."""
    problems: list[str] = []
    layouts: dict[str, Any] = {}  # sha256 -> (P, 2) positions (PoseArray) or a UeState (ue_state)
    # recorded (resolved) name -> the topic's role (its name in topics.TOPICS)
    role = {contents.topic(t): t for t in (*T.LAYOUTS, T.PLAN_INPUTS, T.PLANNED_PATH, T.WAYPOINT_PATH)}
    for msg in contents.messages:
        kind = role.get(msg.topic)
        if kind in T.LAYOUTS and layout_digest(msg.data) not in layouts:
            try:
                decoded = deserialize(msg)
                layouts[layout_digest(msg.data)] = (read_ue_state(decoded, None, msg.topic) if kind == T.UE_STATE
                                                    else pose_array_xy(decoded))
            except UndecodableMessage as err:
                problems.append(str(err))
            except ScenarioError:
                pass  # a cloud the node refused too: no plan names it
    relevant = [(role[m.topic], m) for m in contents.messages
                if role.get(m.topic) in (T.PLAN_INPUTS, T.PLANNED_PATH, T.WAYPOINT_PATH)]
    plans: list[PlanCheck] = []
    current: PlanCheck | None = None
    pending: dict[str, RecordedMessage] = {}
    groups: list[tuple[PlanCheck, dict[str, RecordedMessage]]] = []
    for kind, msg in relevant:
        if kind == T.PLAN_INPUTS:
            try:
                inputs: PlanInputs | None = PlanInputs.from_values(event_values(deserialize(msg)))
            except (KeyError, ValueError, TypeError, ScenarioError) as err:  # UndecodableMessage too
                inputs = None
                problems.append(f"plan record at {format_time(msg.log_time_ns)} is unreadable: {err}")
            current = PlanCheck(index=inputs.index if inputs else len(plans), log_time_ns=msg.log_time_ns,
                                inputs=inputs)
            pending = {}
            plans.append(current)
            groups.append((current, pending))
        elif current is None:
            problems.append(f"{msg.topic} at {format_time(msg.log_time_ns)} has no plan record before it")
        elif kind not in pending:
            pending[kind] = msg
        else:
            problems.append(f"second {msg.topic} after plan {current.index} at {format_time(msg.log_time_ns)}")
    planners: dict[tuple, Planner] = {}
    chains: dict[int, tuple] = {}  # plan number -> the re-planned plans it flies (a rest: with those before)
    for check, paths in groups:
        _check_one(check, paths, layouts, planners, chains)
    return CheckReport(plans=plans, problems=problems)


def _planner(inputs: PlanInputs, ue: Any, mbs: np.ndarray, cache: dict[tuple, Planner]) -> Planner:
    """A Planner for the plan's layout and radio/grid fields, shared by plans that differ only per plan.

    ``ue``: positions of a PoseArray, or the UeState of a cloud (placed at mission time
    stamp - ``mission_start_ns``, as the node places it)."""
    if isinstance(ue, UeState):
        time_s = layout_time_s(ue.stamp_ns, inputs.mission_start_ns)
        layout = Layout(mbs_xy=mbs, ue_xy=ue.xy, ue_velocity=ue.velocity, time_s=time_s)
    else:
        time_s, layout = 0.0, Layout(mbs_xy=mbs, ue_xy=ue)
    key = (inputs.ue_layout_sha256, inputs.ue_state_sha256, inputs.mbs_layout_sha256, inputs.mission.planner_key(),
           time_s)
    if key not in cache:
        cache.clear()  # one set of reward tables at a time
        cache[key] = Planner(inputs.mission, layout)
    return cache[key]


def _check_one(check: PlanCheck, paths: dict[str, RecordedMessage], layouts: dict[str, Any],
               planners: dict[tuple, Planner], chains: dict[int, tuple]) -> None:
    inputs = check.inputs
    if inputs is None:
        check.differences.append("plan inputs unreadable")
        return
    for topic in (T.PLANNED_PATH, T.WAYPOINT_PATH):
        if topic not in paths:
            check.differences.append(f"no {topic} recorded after the plan record")
    ue_name = "ue_state" if inputs.ue_state_sha256 else "ue_layout"
    ue = layouts.get(inputs.ue_state_sha256 or inputs.ue_layout_sha256)
    mbs = layouts.get(inputs.mbs_layout_sha256)
    if ue is not None and isinstance(ue, np.ndarray) == bool(inputs.ue_state_sha256):
        ue = None  # the sha256 names a message of the other UE topic
    if ue is None or mbs is None:
        which = [n for n, v in ((ue_name, ue), ("mbs_layout", mbs)) if v is None]
        check.differences.append(f"{' and '.join(which)} of the plan not found in the log (sha256 mismatch)")
        return
    if check.differences:
        return
    earlier: tuple = ()
    if inputs.from_step > 0:  # a rest replanned in flight: the flight it continues must be re-planned first
        if inputs.continues not in chains:
            check.differences.append(f"it continues plan {inputs.continues}, which was not reproduced")
            return
        earlier = chains[inputs.continues]
    try:
        mission = inputs.mission
        planner = _planner(inputs, ue, mbs, planners)
        plan: Plan
        if earlier:
            plan = planner.plan_remainder(inputs.objective, from_step=inputs.from_step,
                                          from_cell=tuple(inputs.from_cell),  # type: ignore[arg-type]  # checked there
                                          start_xy=np.array(inputs.start_xy),
                                          start_velocity=np.array(inputs.start_velocity),
                                          smoothing=inputs.smoothing, mission=mission,
                                          period_steps=inputs.ue_snapshot_steps, cell_stride=inputs.ue_cell_stride)
        else:
            plan = planner.plan(inputs.objective, smoothing=inputs.smoothing, mission=mission,
                                period_steps=inputs.ue_snapshot_steps, cell_stride=inputs.ue_cell_stride)
    except (ScenarioError, ValueError) as err:
        check.differences.append(f"re-planning failed: {err}")
        return
    chains[inputs.index] = (*earlier, plan)
    times = sample_times(mission.duration, inputs.output_period_s)
    flown = joined_trajectory(chains[inputs.index], times) if earlier else plan.trajectory(times)
    legs = plan.waypoint_trajectory()
    try:
        recorded = deserialize(paths[T.PLANNED_PATH]), deserialize(paths[T.WAYPOINT_PATH])
    except UndecodableMessage as err:
        check.differences.append(str(err))
        return
    _compare("planned_path", recorded[0], flown.xy_m, mission.uav_height,
             mission_stamps_ns(inputs.mission_start_ns, flown.times_s), inputs.frame_id, check)
    _compare("waypoint_path", recorded[1], legs.xy_m, mission.uav_height,
             mission_stamps_ns(inputs.mission_start_ns, legs.times_s), inputs.frame_id, check)


def check_lines(contents: LogContents) -> tuple[bool, list[str]]:
    """Run :func:`check_log`; (all reproduced, report lines): ``uav-cell-replay --check``."""
    report = check_log(contents)
    lines = [p.describe() for p in report.plans] + [f"problem: {p}" for p in report.problems]
    good = sum(p.ok for p in report.plans)
    if not report.plans:
        lines.append("no plan records in the log: nothing to check")
    lines.append(f"check: {good} of {len(report.plans)} plans reproduced exactly"
                 + ("" if report.ok else " -- FAILED"))
    return report.ok, lines
