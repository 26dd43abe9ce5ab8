"""Pure conversions between ROS messages and the planning core (no node, no graph).

Frames and units: REP 103 ENU, metres, in the frame named by ``frame_id``
(``map`` by default): x east, y north; headings are ENU yaw, rad, 0 = east,
counter-clockwise. Times are ROS time in integer nanoseconds so that
"mission start + t" is exact to the nanosecond.
"""
from __future__ import annotations

import math
from typing import Iterable, Mapping

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import Pose, PoseArray, PoseStamped
from nav_msgs.msg import Path

from ..core import Evaluation, Plan, ScenarioError, Trajectory, mission_stamps_ns
from . import cdr

NS_PER_S = 1_000_000_000

#: Diagnostic levels by name (diagnostic_msgs/DiagnosticStatus constants, as bytes).
LEVELS = {
    "OK": DiagnosticStatus.OK,
    "WARN": DiagnosticStatus.WARN,
    "ERROR": DiagnosticStatus.ERROR,
    "STALE": DiagnosticStatus.STALE,
}


# --- time -------------------------------------------------------------------------------------

def time_msg(ns: int) -> Time:
    """builtin_interfaces/Time of ``ns`` nanoseconds (nanosec always in [0, 1e9))."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def time_ns(stamp: Time) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def seconds_to_ns(seconds: float) -> int:
    """Nanoseconds of ``seconds``, rounded to the nearest nanosecond."""
    return int(round(float(seconds) * NS_PER_S))


# --- layouts ------------------------------------------------------------------------------------

def layout_xy(msg: PoseArray, frame_id: str, what: str) -> np.ndarray:
    """(n, 2) positions, m, of a layout PoseArray; z and orientations are ignored.

    :param msg: the received ``ue_layout`` or ``mbs_layout``.
    :param frame_id: the frame the positions must be in (the planner's ``frame_id``).
    :param what: topic name for the error messages.
    :raises ScenarioError: another frame, no pose, or a NaN/inf coordinate, naming the value.
    """
    xy = np.array([(p.position.x, p.position.y) for p in msg.poses], dtype=np.float64).reshape(-1, 2)
    return check_layout(msg.header.frame_id, xy, frame_id, what)


def layout_xy_from_cdr(data: bytes, frame_id: str, what: str) -> np.ndarray:
    """:func:`layout_xy` of a serialized PoseArray, read without building message objects."""
    try:
        frame, _, xyz = cdr.decode_pose_array(data)
    except cdr.CdrError as err:
        raise ScenarioError(f"{what}: {err}") from None
    return check_layout(frame, xyz[:, :2], frame_id, what)


def check_layout(frame: str, xy: np.ndarray, frame_id: str, what: str) -> np.ndarray:
    """``xy`` if the layout is in ``frame_id``, not empty and finite, else :class:`ScenarioError`."""
    if frame != frame_id:
        raise ScenarioError(f"{what}: frame_id {frame!r} is not the planning frame {frame_id!r}")
    if xy.shape[0] == 0:
        raise ScenarioError(f"{what}: empty PoseArray, at least one position is required")
    bad = ~np.isfinite(xy).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ScenarioError(f"{what}: pose {i} has a non-finite position {xy[i].tolist()}")
    return np.ascontiguousarray(xy, dtype=np.float64)


def xy_to_pose_array(xy_m: np.ndarray, z_m: float, frame_id: str, stamp_ns: int) -> PoseArray:
    """A PoseArray of positions ``xy_m`` (n, 2) at height ``z_m``, identity orientations."""
    msg = PoseArray()
    msg.header.frame_id = frame_id
    msg.header.stamp = time_msg(stamp_ns)
    poses = []
    for x, y in np.asarray(xy_m, dtype=np.float64).reshape(-1, 2).tolist():
        pose = Pose()
        pose.position.x, pose.position.y, pose.position.z = x, y, float(z_m)
        poses.append(pose)
    msg.poses = poses
    return msg


# --- paths --------------------------------------------------------------------------------------

def yaw_quaternions(yaw_rad: np.ndarray) -> np.ndarray:
    """(S, 4) quaternions ``(x, y, z, w)`` of rotations by ``yaw_rad`` about +z."""
    half = 0.5 * np.asarray(yaw_rad, dtype=np.float64)
    zeros = np.zeros_like(half)
    return np.column_stack([zeros, zeros, np.sin(half), np.cos(half)])


def _pose_arrays(trajectory: Trajectory, height_m: float, start_ns: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(stamps ns (S,), xyz m (S, 3), quaternions (S, 4)) of the poses of a trajectory's Path."""
    xy = np.asarray(trajectory.xy_m, dtype=np.float64).reshape(-1, 2)
    xyz = np.column_stack([xy, np.full(xy.shape[0], float(height_m))])
    return mission_stamps_ns(start_ns, trajectory.times_s), xyz, yaw_quaternions(trajectory.headings_rad()).reshape(-1, 4)


def trajectory_to_path(trajectory: Trajectory, height_m: float, frame_id: str, start_ns: int) -> Path:
    """A nav_msgs/Path of ``trajectory``: pose i at ``start_ns + t_i``, z = ``height_m``, heading of travel.

    :param trajectory: positions (map frame, m) against mission time t (s).
    :param height_m: UAV height above ground, m (constant along the mission).
    :param frame_id: frame of the path header and of every pose.
    :param start_ns: mission start, ROS time ns; also the stamp of the Path header.
    """
    stamps, xyz, quats = _pose_arrays(trajectory, height_m, start_ns)
    path = Path()
    path.header.frame_id = frame_id
    path.header.stamp = time_msg(start_ns)
    poses = []
    for (x, y, z), stamp, (qx, qy, qz, qw) in zip(xyz.tolist(), stamps.tolist(), quats.tolist()):
        pose = PoseStamped()
        pose.header.frame_id = frame_id
        pose.header.stamp = time_msg(stamp)
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = x, y, z
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = qx, qy, qz, qw
        poses.append(pose)
    path.poses = poses
    return path


def trajectory_to_path_cdr(trajectory: Trajectory, height_m: float, frame_id: str, start_ns: int) -> bytes:
    """:func:`trajectory_to_path`, serialized (CDR) directly with numpy: about 100 times faster."""
    stamps, xyz, quats = _pose_arrays(trajectory, height_m, start_ns)
    return cdr.encode_path(frame_id, start_ns, stamps, xyz, quats)


def path_xy(path: Path) -> np.ndarray:
    """(S, 2) positions, m, of a Path."""
    return np.array([(p.pose.position.x, p.pose.position.y) for p in path.poses], dtype=np.float64).reshape(-1, 2)


def path_stamps_ns(path: Path) -> np.ndarray:
    """(S,) int64 stamps, ns, of a Path's poses."""
    return np.array([time_ns(p.header.stamp) for p in path.poses], dtype=np.int64)


def path_yaws(path: Path) -> np.ndarray:
    """(S,) yaw, rad, of a Path's orientations (rotation about +z only)."""
    o = [(p.pose.orientation.z, p.pose.orientation.w) for p in path.poses]
    zw = np.array(o, dtype=np.float64).reshape(-1, 2)
    return 2.0 * np.arctan2(zw[:, 0], zw[:, 1])


# --- diagnostics ----------------------------------------------------------------------------------

def fmt(value: object) -> str:
    """A diagnostic value string: floats in full (round-trip) precision, the rest with ``str``."""
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return str(value)


def plan_values(plan: Plan, waypoints: Evaluation, flown: Evaluation) -> dict[str, str]:
    """Diagnostic key/values of a plan.

    ``capacity``/``outage`` evaluate the DP waypoints and ``smooth_capacity``/``smooth_outage``
    the flown (smoothed) trajectory, both sampled at ``t_i = i * delta`` as doc/model.md evaluates.
    """
    m = plan.mission
    return {
        "objective": plan.objective,
        "smoothing": plan.smoothing,
        "J": fmt(plan.objective_value),
        "optimal_value": fmt(plan.optimal_value),
        "capacity": fmt(waypoints.capacity),
        "outage": fmt(waypoints.outage),
        "smooth_capacity": fmt(flown.capacity),
        "smooth_outage": fmt(flown.outage),
        "planning_time_s": fmt(plan.plan_seconds),
        "duration_s": fmt(m.duration),
        "steps": fmt(m.n_steps),
    }


def diagnostic_status(level: str, name: str, message: str, hardware_id: str,
                      values: Mapping[str, object] | Iterable[tuple[str, object]] = ()) -> DiagnosticStatus:
    """A DiagnosticStatus; ``level`` is ``OK``, ``WARN``, ``ERROR`` or ``STALE``; values go through :func:`fmt`."""
    items = values.items() if isinstance(values, Mapping) else values
    return DiagnosticStatus(
        level=LEVELS[level],
        name=name,
        message=message,
        hardware_id=hardware_id,
        values=[KeyValue(key=str(k), value=fmt(v)) for k, v in items],
    )


def diagnostic_values(status: DiagnosticStatus) -> dict[str, str]:
    """The key/values of a DiagnosticStatus as a dict."""
    return {kv.key: kv.value for kv in status.values}


def max_segment_speed(path: Path) -> float:
    """Largest straight-line speed between consecutive poses of ``path``, m/s (0 for < 2 poses)."""
    xy = path_xy(path)
    if xy.shape[0] < 2:
        return 0.0
    dt = np.diff(path_stamps_ns(path)) / NS_PER_S
    if (dt <= 0).any():
        return math.inf
    return float((np.hypot(*np.diff(xy, axis=0).T) / dt).max())
