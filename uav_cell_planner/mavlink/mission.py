"""A planned timed trajectory as a MAVLink mission that reproduces it in space and time.

Encoding (see ``doc/mavlink.md``):

- item 0 is home at the start position when ``home_item`` (ArduPilot's convention; the
  autopilot replaces it with its own home and never flies it);
- one ``MAV_CMD_NAV_WAYPOINT`` (frame ``MAV_FRAME_GLOBAL_RELATIVE_ALT_INT``, z = the UAV height
  above home) per kept point of the plan, the first at the start position;
- hover becomes the hold time (param1, s) of the waypoint where the plan hovers;
- a ``MAV_CMD_DO_CHANGE_SPEED`` (param1 = 1 ground speed, param2 = m/s, param3 = -1 throttle
  unchanged) after waypoint i whenever the leg i -> i+1 needs another speed than the one in
  force, so that every leg takes its planned time. Autopilots run the DO items that follow a
  NAV item when that NAV item completes (hold included), so it sets the speed of the next leg.

Kept points come from a Douglas-Peucker simplification in space-time: a run of samples is
replaced by one straight constant-speed leg only while, at every sample time, the position on
that leg is within ``tolerance_m`` of the planned position. So collinear legs of equal speed
merge, a dense smoothed path becomes a short mission, and no point of the plan is ever further
than the tolerance from where the mission puts the UAV at the same time.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from ..core import Plan, Trajectory, sample_times
from .geodesy import GeoOrigin, degrees_to_e7, e7_to_degrees, geodetic_to_map_xy, map_to_geodetic

MAV_CMD_NAV_WAYPOINT = mavlink.MAV_CMD_NAV_WAYPOINT
MAV_CMD_NAV_SPLINE_WAYPOINT = mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT
MAV_CMD_DO_CHANGE_SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED
MAV_FRAME_GLOBAL = mavlink.MAV_FRAME_GLOBAL
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
MAV_FRAME_MISSION = mavlink.MAV_FRAME_MISSION
#: DO_CHANGE_SPEED param1: ground speed.
SPEED_TYPE_GROUND = 1.0

#: Default simplification tolerance, m: how far the mission may put the UAV from the plan.
DEFAULT_TOLERANCE_M = 0.5

#: A move shorter than this (m) is a hover: below the 1e-7 degree (~1 cm) resolution of the positions
#: (a move that rounds to the same 1e-7 degree position as the waypoint in force is one too).
HOVER_EPS_M = 1e-3
#: Along-track slack, m: a leg keeps the speed in force (no DO_CHANGE_SPEED) while that puts the
#: UAV at most this far from its planned arrival; otherwise the new speed also absorbs the drift.
SPEED_SLACK_M = 0.02


def f32(value: float) -> float:
    """``value`` rounded to IEEE single precision, as the float fields of MISSION_ITEM_INT carry it."""
    return float(np.float32(value))


@dataclass(frozen=True)
class MissionItem:
    """One MISSION_ITEM_INT. Float fields are kept at float32 precision (what goes on the wire).

    :param seq: 0-based index in the mission.
    :param frame: MAV_FRAME of x, y, z.
    :param command: MAV_CMD.
    :param current: 1 on the item the autopilot should start from, else 0.
    :param autocontinue: 1 to continue to the next item when this one completes.
    :param param1..param4: command parameters (NaN = use the autopilot's default).
    :param x: latitude * 1e7 (global frames), else the int parameter 5.
    :param y: longitude * 1e7 (global frames), else the int parameter 6.
    :param z: altitude, m (relative to home in the RELATIVE_ALT frames), else parameter 7.
    :param mission_type: MAV_MISSION_TYPE (0 = mission).
    """

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = 0

    def __post_init__(self) -> None:
        for name in ("param1", "param2", "param3", "param4", "z"):
            object.__setattr__(self, name, f32(getattr(self, name)))
        for name in ("seq", "frame", "command", "current", "autocontinue", "x", "y", "mission_type"):
            object.__setattr__(self, name, int(getattr(self, name)))
        if not -2**31 <= self.x < 2**31 or not -2**31 <= self.y < 2**31:
            raise ValueError(f"mission item {self.seq}: x={self.x}, y={self.y} do not fit int32")

    def to_dict(self) -> dict:
        """Plain dict of the MISSION_ITEM_INT fields (NaN stays NaN)."""
        return {k: getattr(self, k) for k in ITEM_FIELDS}


ITEM_FIELDS = ("seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3", "param4",
               "x", "y", "z", "mission_type")


@dataclass(frozen=True, eq=False)
class BuiltMission:
    """A mission and what it is meant to do.

    :param items: the MISSION_ITEM_INTs, seq 0..n-1.
    :param origin: geodetic anchor of the map frame used.
    :param home_item: whether item 0 is home.
    :param nav_seq: (W,) seq of each flown NAV_WAYPOINT (home excluded).
    :param nav_xy_m: (W, 2) planned map position of each, m.
    :param arrival_s: (W,) planned arrival time at each, s since mission start.
    :param hold_s: (W,) planned hold at each, s.
    :param leg_speed_mps: (W-1,) planned ground speed of each leg, m/s.
    :param tolerance_m: the simplification tolerance used, m.
    """

    items: tuple[MissionItem, ...]
    origin: GeoOrigin
    home_item: bool
    nav_seq: np.ndarray
    nav_xy_m: np.ndarray
    arrival_s: np.ndarray
    hold_s: np.ndarray
    leg_speed_mps: np.ndarray
    tolerance_m: float
    meta: dict = field(default_factory=dict)


def leg_errors(times: np.ndarray, xy: np.ndarray, i: int, j: int) -> np.ndarray:
    """(j-i-1,) distance, m, of each sample between i and j from the straight constant-speed leg
    i -> j at the sample's time (the space-time error of replacing them by that leg)."""
    frac = (times[i + 1:j] - times[i]) / (times[j] - times[i])
    model = xy[i] + frac[:, None] * (xy[j] - xy[i])
    return np.hypot(*(model - xy[i + 1:j]).T)


def simplify_timed_path(times_s: np.ndarray, xy_m: np.ndarray, tolerance_m: float) -> np.ndarray:
    """Douglas-Peucker in space-time: indices of the samples to keep (first and last included).

    Between two kept samples i < j the UAV is modelled at ``xy[i] + (xy[j] - xy[i]) (t - t_i) / (t_j - t_i)``;
    a run is split at its worst sample until that position is within ``tolerance_m`` of
    ``xy[k]`` at every sample time t_k in between.

    :param times_s: (S,) strictly increasing times, s.
    :param xy_m: (S, 2) planned positions, m.
    :param tolerance_m: largest allowed distance, m, >= 0.
    """
    times = np.asarray(times_s, dtype=np.float64)
    xy = np.asarray(xy_m, dtype=np.float64)
    if times.ndim != 1 or xy.shape != (times.size, 2) or times.size < 2:
        raise ValueError(f"need (S,) times and (S, 2) positions with S >= 2, got {times.shape} and {xy.shape}")
    if not np.all(np.diff(times) > 0):
        raise ValueError("trajectory times must be strictly increasing")
    if not (tolerance_m >= 0 and math.isfinite(tolerance_m)):
        raise ValueError(f"tolerance must be a finite distance >= 0 m, got {tolerance_m!r}")
    keep = np.zeros(times.size, dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, times.size - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        err = leg_errors(times, xy, i, j)
        k = int(np.argmax(err))
        if err[k] > tolerance_m:
            m = i + 1 + k
            keep[m] = True
            stack.extend([(i, m), (m, j)])
    return np.flatnonzero(keep)


def _leg_speeds(leg_len_m: np.ndarray, arrival_s: np.ndarray, hold_s: np.ndarray) -> np.ndarray:
    """(W-1,) float32 ground speed, m/s, per leg.

    A leg keeps the speed in force while that keeps the flown arrival within
    :data:`SPEED_SLACK_M` (m, along track) of the planned one *and* leaves the next leg at least
    half of its planned travel time; otherwise it gets the speed that arrives exactly on time.
    So the drift never eats a following leg, whatever the tolerance (a plan sampled every 0.5 s
    at tolerance 0 has legs of 1 cm that a 2 cm slack alone would leave without time).

    :param leg_len_m: (W-1,) length of each leg between the positions as sent, m, > 0.
    :param arrival_s: (W,) planned arrival at each waypoint, s.
    :param hold_s: (W,) planned hold at each waypoint, s; arrival + hold < the next arrival.
    :raises ValueError: a leg left without time (only for times closer than float32 resolution).
    """
    travel = arrival_s[1:] - (arrival_s[:-1] + hold_s[:-1])  # planned travel time of each leg, s
    speeds = np.empty(leg_len_m.size)
    current = math.nan
    flown = float(arrival_s[0])  # arrival time as flown at the commanded speeds
    for w, length in enumerate(leg_len_m):
        depart = flown + hold_s[w]
        planned = arrival_s[w + 1]
        keep = False
        if current > 0:
            late = depart + length / current - planned  # s; > 0: arrives late
            room = travel[w + 1] / 2 if w + 1 < travel.size else math.inf
            keep = abs(late) * current <= SPEED_SLACK_M and late <= room
        if not keep:
            left = planned - depart
            if not (left > 0 and length > 0):
                raise ValueError(f"leg {w} ({length:.3f} m planned in {travel[w]:.3g} s) has no time left "
                                 f"({left:.3g} s) after the legs before it")
            current = f32(length / left)
        speeds[w] = current
        flown = depart + length / current
    return speeds


def build_mission(trajectory: Trajectory, origin: GeoOrigin, height_m: float,
                  tolerance_m: float = DEFAULT_TOLERANCE_M, home_item: bool = True,
                  keep_all: bool = False) -> BuiltMission:
    """The mission that flies ``trajectory`` (map frame, times from mission start) at ``height_m``.

    :param trajectory: planned positions against time; the UAV is at ``xy_m[0]`` at ``times_s[0]``.
    :param origin: geodetic anchor of the map frame.
    :param height_m: flight height above home (ground at the start), m; z of every waypoint.
    :param tolerance_m: how far (m) the mission may put the UAV from the plan at any sample time.
    :param home_item: make item 0 a home item at the start position (ArduPilot convention).
    :param keep_all: keep every sample as a waypoint (the trajectory is simplified already).
    :raises ValueError: bad trajectory, tolerance or height.
    """
    if not (math.isfinite(height_m) and height_m > 0):
        raise ValueError(f"flight height must be > 0 m, got {height_m!r}")
    times = np.asarray(trajectory.times_s, dtype=np.float64)
    xy = np.asarray(trajectory.xy_m, dtype=np.float64)
    keep = np.arange(times.size) if keep_all else simplify_timed_path(times, xy, tolerance_m)
    k_t, k_xy = times[keep] - times[0], xy[keep]

    # Group kept points that do not move (hover) into one waypoint with a hold: a point starts a
    # new waypoint only if it moved more than HOVER_EPS_M since the previous point *and* is sent at
    # another position (1e-7 degree grid) than the waypoint in force, so no leg is 0 m as sent.
    k_lat, k_lon, _ = map_to_geodetic(k_xy, origin, up_m=height_m)
    k_cell = np.column_stack([degrees_to_e7(k_lat), degrees_to_e7(k_lon)])
    moved = np.concatenate([[True], np.hypot(*np.diff(k_xy, axis=0).T) > HOVER_EPS_M])
    starts = [0]
    for k in range(1, keep.size):
        if moved[k] and not np.array_equal(k_cell[k], k_cell[starts[-1]]):
            starts.append(k)
    first = np.asarray(starts)
    last = np.append(first[1:] - 1, keep.size - 1)
    nav_xy = k_xy[first]
    arrival = k_t[first]
    hold = k_t[last] - k_t[first]
    lat_e7, lon_e7 = k_cell[first, 0], k_cell[first, 1]
    # Leg lengths between the positions as sent (1e-7 degree grid), so that leg times stay exact
    # even on slow legs where a centimetre of rounding would be a noticeable time.
    sent_xy = geodetic_to_map_xy(e7_to_degrees(lat_e7), e7_to_degrees(lon_e7), origin, up_m=height_m)
    leg_len = np.hypot(*np.diff(sent_xy, axis=0).T)
    speed = _leg_speeds(leg_len, arrival, hold)

    items: list[MissionItem] = []

    def add(**kw) -> None:
        items.append(MissionItem(seq=len(items), current=int(not items), autocontinue=1, mission_type=0, **kw))

    if home_item:
        h_lat, h_lon, h_alt = map_to_geodetic(nav_xy[:1], origin, up_m=0.0)
        add(frame=MAV_FRAME_GLOBAL, command=MAV_CMD_NAV_WAYPOINT, param1=0.0, param2=0.0, param3=0.0, param4=0.0,
            x=int(degrees_to_e7(h_lat)[0]), y=int(degrees_to_e7(h_lon)[0]), z=float(h_alt[0]))
    nav_seq = []
    for w in range(nav_xy.shape[0]):
        nav_seq.append(len(items))
        add(frame=MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=MAV_CMD_NAV_WAYPOINT, param1=float(hold[w]),
            param2=0.0, param3=0.0, param4=math.nan, x=int(lat_e7[w]), y=int(lon_e7[w]), z=float(height_m))
        if w < speed.size and (w == 0 or speed[w] != speed[w - 1]):
            add(frame=MAV_FRAME_MISSION, command=MAV_CMD_DO_CHANGE_SPEED, param1=SPEED_TYPE_GROUND,
                param2=float(speed[w]), param3=-1.0, param4=0.0, x=0, y=0, z=0.0)
    return BuiltMission(items=tuple(items), origin=origin, home_item=home_item, nav_seq=np.asarray(nav_seq),
                        nav_xy_m=nav_xy, arrival_s=arrival, hold_s=hold, leg_speed_mps=speed,
                        tolerance_m=float(tolerance_m))


def mission_from_plan(plan: Plan, origin: GeoOrigin, tolerance_m: float = DEFAULT_TOLERANCE_M,
                      home_item: bool = True, sample_period_s: float = 0.5) -> BuiltMission:
    """The mission of a core :class:`Plan`: its flown trajectory at ``mission.uav_height``.

    A Bezier-smoothed plan is sampled every ``sample_period_s`` (s) and simplified to
    ``tolerance_m``; a raw DP plan (smoothing ``none``) uses its waypoints at ``i * delta``,
    between which it is exactly straight and constant-speed.
    """
    m = plan.mission
    if plan.smoothing == "none":
        traj = plan.waypoint_trajectory()
    else:
        traj = plan.trajectory(sample_times(m.duration, sample_period_s))
    built = build_mission(traj, origin, m.uav_height, tolerance_m, home_item)
    return replace(built, meta={"objective": plan.objective, "smoothing": plan.smoothing,
                                "duration_s": m.duration, "height_m": m.uav_height})


@dataclass(frozen=True, eq=False)
class FlownMission:
    """The mission as flown by the kinematic model of :func:`fly`.

    :param nav_seq: (W,) seq of each NAV_WAYPOINT flown (home excluded).
    :param nav_xy_m: (W, 2) its map position (from the item's lat/lon), m.
    :param arrival_s: (W,) arrival time, s since mission start.
    :param departure_s: (W,) departure time (arrival + hold), s.
    :param speed_mps: (W-1,) commanded ground speed on each leg, m/s.
    """

    nav_seq: np.ndarray
    nav_xy_m: np.ndarray
    arrival_s: np.ndarray
    departure_s: np.ndarray
    speed_mps: np.ndarray

    def position(self, times_s: np.ndarray) -> np.ndarray:
        """(P, 2) map position, m, at ``times_s`` (holding at the ends outside the flight)."""
        knots_t = np.column_stack([self.arrival_s, self.departure_s]).ravel()
        knots_xy = np.repeat(self.nav_xy_m, 2, axis=0)
        t = np.asarray(times_s, dtype=np.float64)
        return np.column_stack([np.interp(t, knots_t, knots_xy[:, k]) for k in (0, 1)])


def fly(items: list[MissionItem] | tuple[MissionItem, ...], origin: GeoOrigin, home_item: bool = True,
        start_time_s: float = 0.0) -> FlownMission:
    """Fly ``items`` with a simple kinematic model: straight legs at the commanded ground speed.

    The UAV is at the first NAV_WAYPOINT at ``start_time_s``, holds there param1 seconds, and
    flies each leg at the speed of the last DO_CHANGE_SPEED before it; speed changes are
    instantaneous. Item 0 is skipped when ``home_item``.

    :raises ValueError: a leg with no speed commanded, or a non-positive speed.
    """
    seqs: list[int] = []
    lat_e7: list[int] = []
    lon_e7: list[int] = []
    heights: list[float] = []
    holds: list[float] = []
    speeds: list[float] = []
    speed = math.nan
    for item in list(items)[1 if home_item else 0:]:
        if item.command == MAV_CMD_DO_CHANGE_SPEED:
            if item.param2 > 0:  # -1: no change (as ArduCopter reads it)
                speed = item.param2
        elif item.command in (MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_SPLINE_WAYPOINT):
            if seqs:
                if not speed > 0:
                    raise ValueError(f"no positive ground speed commanded before waypoint seq {item.seq}")
                speeds.append(speed)
            seqs.append(item.seq)
            lat_e7.append(item.x)
            lon_e7.append(item.y)
            heights.append(item.z)
            holds.append(item.param1)
    if not seqs:
        raise ValueError("mission has no NAV_WAYPOINT to fly")
    xy = geodetic_to_map_xy(e7_to_degrees(np.asarray(lat_e7)), e7_to_degrees(np.asarray(lon_e7)), origin,
                            up_m=np.asarray(heights))
    legs = np.hypot(*np.diff(xy, axis=0).T)
    hold = np.asarray(holds, dtype=np.float64)
    v = np.asarray(speeds, dtype=np.float64)
    arrival = np.empty(len(seqs))
    arrival[0] = start_time_s
    for w in range(1, len(seqs)):
        arrival[w] = arrival[w - 1] + hold[w - 1] + legs[w - 1] / v[w - 1]
    return FlownMission(nav_seq=np.asarray(seqs), nav_xy_m=xy, arrival_s=arrival, departure_s=arrival + hold,
                        speed_mps=v)


def arrival_times(items: list[MissionItem] | tuple[MissionItem, ...], origin: GeoOrigin,
                  home_item: bool = True) -> np.ndarray:
    """(W,) arrival time, s since mission start, at each flown NAV_WAYPOINT (see :func:`fly`)."""
    return fly(items, origin, home_item).arrival_s
