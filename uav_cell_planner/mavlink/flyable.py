"""A timed plan as a mission that a multicopter's waypoint controller flies on schedule.

:func:`~.mission.build_mission` times a mission for a point mass that changes speed at once.
ArduCopter flies every leg along a jerk-limited S-curve from and to rest and blends two legs
only where one ends and the next begins; a leg shorter than the S-curve needs is never flown at
its speed, the first leg starts from a hover and the copter stops at the last waypoint. So
:func:`build_flyable_mission` builds the mission against that model (``doc/mavlink.md``,
"Flying on schedule"):

1. **Checks first.** A plan that needs more speed than the vehicle's waypoint speed limit, or
   (a smoothed plan) more acceleration than its lean angle allows (``g tan(ANGLE_MAX)``), is
   refused with :class:`MissionRefused` naming the limit; nothing is uploaded. A plan whose peak
   acceleration is above the waypoint acceleration (WPNAV_ACCEL) is flown: the S-curve lags
   there and the closed loop catches up (SITL, WPNAV_ACCEL 100: doc/mavlink.md).
2. **Fewer, longer legs, curved.** The timed path is simplified in space-time to ``tolerance_m``
   (default 5 m), then a leg shorter than the S-curve time at its speed
   (:meth:`~.limits.VehicleLimits.accel_time`) is merged into its neighbours while the merged
   leg stays within ``max_tolerance_m`` of the plan at every sample time. Each leg's speed is
   its length over its planned time (a DO_CHANGE_SPEED where it changes), hovers are holds.
   The points from L_s to L_f are spline waypoints: flown in SITL, straight legs cut the corners
   of the curve and cap the speed at the blends (paper scenario, T = 240 s, closed loop: max
   error 42 m, top speed 15.3 of the 17.4 m/s planned), splines follow it (max 8 m).
3. **A run-up and a run-out.** The mission begins ``v0 * accel_time(v0)`` before the start L_s,
   on the line of the first leg, so that the vehicle, starting from a hover there, passes L_s at
   the plan's initial speed v0 when the mission clock starts; it ends as far beyond the goal on
   the line of the last leg, so that it passes L_f at the plan's final speed at T and brakes
   after it. ``runup_s`` is the predicted time from AUTO to L_s.

The mission is then flown with the closed loop of :mod:`.schedule`, which absorbs what this
model does not capture.
"""
from __future__ import annotations

import math
from dataclasses import astuple, dataclass, replace
from typing import Sequence

import numpy as np

from ..core import Trajectory
from .geodesy import GeoOrigin
from .corners import VehicleTiming, vehicle_timed
from .limits import VehicleLimits
from .mission import (MAV_CMD_DO_CHANGE_SPEED, MAV_CMD_NAV_SPLINE_WAYPOINT, MAV_FRAME_MISSION,
                      SPEED_TYPE_GROUND, BuiltMission, MissionItem, build_mission, leg_errors, simplify_timed_path)
from .schedule import splice

#: Leg kinds: ``spline`` (measured best for smoothed plans in SITL: doc/mavlink.md) or straight
#: ``waypoint`` legs (best for the raw DP path); ``auto`` picks by the plan (:func:`legs_for`).
LEG_KINDS = ("auto", "spline", "waypoint")


def legs_for(legs: str, smooth: bool) -> str:
    """``legs`` with ``auto`` resolved: splines for a smoothed plan, straight legs for the raw DP path
    (splines through its grid corners fly it 16 % late on SITL, straight legs 6 %)."""
    if legs not in LEG_KINDS:
        raise ValueError(f"legs must be one of {LEG_KINDS}, got {legs!r}")
    return ("spline" if smooth else "waypoint") if legs == "auto" else legs

#: Default space-time tolerance of the simplification, m.
DEFAULT_FLY_TOLERANCE_M = 5.0
#: A leg is merged away (if it is shorter than the S-curve needs) only while the merged leg stays
#: this close to the plan, m.
DEFAULT_MAX_TOLERANCE_M = 15.0
#: Extra straight run-up (and run-out) beyond the S-curve distance, s at the leg speed.
RUN_MARGIN_S = 1.0
#: Slack on the speed check, m/s (float32 rounding of the plan's speeds).
SPEED_SLACK_MPS = 1e-3
#: Legs slower than this, m/s, become a hold and a leg at this speed (missions with holds).
DEFAULT_CREEP_SPEED_MPS = 0.5
#: Lateness at L_f, fraction of T, beyond which a mission is refused (the flight's target).
DEFAULT_ARRIVAL_TOLERANCE = 0.02
#: Below this speed, m/s, a leg is a hover.
HOVER_SPEED_MPS = 1e-3


class MissionRefused(ValueError):
    """The vehicle cannot fly the plan on time; the message names the limit and the values."""

    def __init__(self, message: str, limit: str) -> None:
        super().__init__(message)
        self.limit = limit


@dataclass(frozen=True, eq=False)
class FlyableMission:
    """A mission built for a vehicle's waypoint controller.

    :param built: the items (home, run-up, L_s, ..., L_f, run-out) and their point-mass timing;
        ``built.arrival_s`` is on the mission clock (0 at L_s, negative for the run-up point).
    :param reference: the timed path the vehicle must follow, mission clock 0..T, map frame: the plan
        itself, or for the raw DP path the plan as the vehicle can fly it (:func:`.corners.vehicle_timed`:
        slowed for its corners, leaving its hovers early so that it still ends at L_f at T).
    :param plan_reference: the timed plan (the DP's path, or its smoothing), mission clock 0..T.
    :param limits: the vehicle limits it was built for.
    :param runup_xy_m: (2,) where the vehicle hovers before the mission starts, m, map frame.
    :param runup_s: predicted time from the start of AUTO to passing L_s, s.
    :param start_seq: seq of the L_s waypoint; ``goal_seq`` that of L_f; ``end_seq`` the run-out.
    :param duration_s: T, s.
    :param height_m: flight height above home, m.
    :param plan_speed_max_mps: the plan's top speed, m/s.
    :param plan_accel_max_mps2: the plan's top acceleration, m/s^2 (NaN for the raw DP path).
    """

    built: BuiltMission
    reference: Trajectory
    limits: VehicleLimits
    runup_xy_m: np.ndarray
    runup_s: float
    start_seq: int
    goal_seq: int
    end_seq: int
    duration_s: float
    height_m: float
    plan_speed_max_mps: float
    plan_accel_max_mps2: float
    plan_reference: Trajectory | None = None

    @property
    def timed_for_vehicle(self) -> bool:
        """True when :attr:`reference` is the plan retimed to how the vehicle flies it (it then
        already holds the vehicle's own speed changes: start from a hover, corners)."""
        return self.plan_reference is not None and self.reference is not self.plan_reference

    @property
    def items(self):
        return self.built.items


def check_flyable(trajectory: Trajectory, limits: VehicleLimits, smooth: bool) -> tuple[float, float]:
    """(top speed m/s, top acceleration m/s^2) of ``trajectory``; :class:`MissionRefused` if over the limits.

    :param smooth: the trajectory is a smoothed (differentiable) path: check its acceleration too.
        The raw DP path changes speed at once by definition; the mission's legs absorb that.
    """
    times = np.asarray(trajectory.times_s, dtype=np.float64)
    xy = np.asarray(trajectory.xy_m, dtype=np.float64)
    leg_speed = np.hypot(*np.diff(xy, axis=0).T) / np.diff(times)
    sample_speed = np.hypot(*np.asarray(trajectory.velocity_mps).T)
    speed_max = float(max(leg_speed.max(initial=0.0), sample_speed.max(initial=0.0) if smooth else 0.0))
    if speed_max > limits.speed_mps + SPEED_SLACK_MPS:
        k = int(np.argmax(leg_speed))
        raise MissionRefused(
            f"the plan needs {speed_max:.2f} m/s (at t = {times[k]:.1f} s); the vehicle's waypoint speed "
            f"limit {limits.name('speed')} allows {limits.speed_mps:.2f} m/s", limits.name("speed"))
    accel_max = math.nan
    if smooth and times.size > 2:
        vel = np.asarray(trajectory.velocity_mps, dtype=np.float64)
        accel = np.hypot(*np.diff(vel, axis=0).T) / np.diff(times)
        accel_max = float(accel.max())
        k = int(np.argmax(accel))
        if accel_max > limits.lean_accel_mps2:
            raise MissionRefused(
                f"the plan needs {accel_max:.2f} m/s^2; the lean angle limit {limits.name('angle')} = "
                f"{limits.angle_max_deg:g} deg allows {limits.lean_accel_mps2:.2f} m/s^2", limits.name("angle"))
    return speed_max, accel_max


def _chord_error(times: np.ndarray, xy: np.ndarray, i: int, j: int) -> float:
    """Largest distance, m, between the straight constant-speed leg i -> j and the samples between."""
    return float(leg_errors(times, xy, i, j).max()) if j - i >= 2 else 0.0


def merge_short_legs(times: np.ndarray, xy: np.ndarray, keep: np.ndarray, limits: VehicleLimits,
                     max_tolerance_m: float) -> np.ndarray:
    """``keep`` with the kept points removed that end legs shorter than the S-curve needs.

    A leg (moving, not a hover) shorter in time than ``limits.accel_time`` of its speed loses the
    interior end whose removal keeps the merged leg closest to the plan, while that stays within
    ``max_tolerance_m``; the shortest leg goes first. First and last points always stay.
    """
    kept = list(int(k) for k in keep)
    blocked: set[tuple[int, int]] = set()
    while True:
        worst, choice = math.inf, None
        for n in range(len(kept) - 1):
            a, b = kept[n], kept[n + 1]
            dt = times[b] - times[a]
            speed = float(np.hypot(*(xy[b] - xy[a]))) / dt
            if speed < HOVER_SPEED_MPS or dt >= limits.accel_time(speed) or (a, b) in blocked:
                continue
            options = []
            for m in (n, n + 1):  # drop kept[m], an interior point
                if 0 < m < len(kept) - 1:
                    err = _chord_error(times, xy, kept[m - 1], kept[m + 1])
                    if err <= max_tolerance_m:
                        options.append((err, m))
            if not options:
                blocked.add((a, b))
                continue
            if dt < worst:
                worst, choice = dt, min(options)[1]
        if choice is None:
            return np.asarray(kept)
        del kept[choice]


def creep_as_hold(times: np.ndarray, xy: np.ndarray, creep_speed_mps: float) -> tuple[np.ndarray, np.ndarray]:
    """Kept points with every leg slower than ``creep_speed_mps`` (but moving) split into a hold of
    whole seconds at its start and the rest of the leg at >= that speed (an extra point at the start
    position); the arrival at every original point is unchanged."""
    out_t, out_xy = [times[0]], [xy[0]]
    for n in range(times.size - 1):
        dt = times[n + 1] - times[n]
        length = float(np.hypot(*(xy[n + 1] - xy[n])))
        if length / dt >= HOVER_SPEED_MPS and length / dt < creep_speed_mps:
            hold = math.floor(dt - length / creep_speed_mps)
            if hold >= 1:
                out_t.append(times[n] + hold)
                out_xy.append(xy[n])
        out_t.append(times[n + 1])
        out_xy.append(xy[n + 1])
    return np.asarray(out_t), np.asarray(out_xy)


def build_flyable_mission(trajectory: Trajectory, origin: GeoOrigin, height_m: float, limits: VehicleLimits, *,
                          smooth: bool, tolerance_m: float = DEFAULT_FLY_TOLERANCE_M,
                          max_tolerance_m: float = DEFAULT_MAX_TOLERANCE_M, home_item: bool = True,
                          legs: str = "auto", holds: bool = True,
                          creep_speed_mps: float = DEFAULT_CREEP_SPEED_MPS, run_up: bool = True,
                          arrival_tolerance: float = DEFAULT_ARRIVAL_TOLERANCE,
                          blend_corners: float = 0.0, spline_accel_mps2: float = 0.0) -> FlyableMission:
    """The mission that flies ``trajectory`` (mission clock 0..T) on schedule on a vehicle with ``limits``.

    :param trajectory: the timed plan, densely sampled (e.g. every 0.5 s), map frame.
    :param origin: geodetic anchor of the map frame.
    :param height_m: flight height above home, m.
    :param smooth: the plan is a smoothed path (its acceleration is checked).
    :param tolerance_m: space-time simplification tolerance, m (>= 0).
    :param max_tolerance_m: how far a merge of a too-short leg may put the mission from the plan, m.
    :param legs: ``spline``: the points from L_s to L_f are MAV_CMD_NAV_SPLINE_WAYPOINTs (the
        run-up and run-out stay straight); ``waypoint``: straight MAV_CMD_NAV_WAYPOINT legs;
        ``auto``: :func:`legs_for`.
    :param arrival_tolerance: fraction of T: straight legs whose corners (:mod:`.corners`) would make
        the vehicle reach L_f later than that after T are refused.
    :param blend_corners: straight legs, > 0: each waypoint from L_s to L_f gets the acceptance
        radius (param2) at which the vehicle turns its corner at the planned speed (:func:`blend_radii`
        with this fraction of ``limits.accel_mps2``; PX4 slows to ``sqrt(a d cot(turn / 2))`` at a
        waypoint of acceptance radius ``d``); 0: the vehicle's default radius.
    :param spline_accel_mps2: spline legs, > 0: their speed items timed for this along-track
        acceleration (:func:`spline_item_speeds`); 0: leg averages.
    :raises MissionRefused: the vehicle cannot fly the plan on time (names the limit).
    :raises ValueError: bad trajectory, tolerance or height.
    """
    legs = legs_for(legs, smooth)
    if not (math.isfinite(max_tolerance_m) and max_tolerance_m >= tolerance_m):
        raise ValueError(f"max_tolerance_m must be >= tolerance_m = {tolerance_m!r}, got {max_tolerance_m!r}")
    speed_max, accel_max = check_flyable(trajectory, limits, smooth)
    flown, timing = trajectory, None
    if legs == "waypoint" and not smooth:
        timing = _timed_for_corners(trajectory, limits, arrival_tolerance)
        flown = timing.trajectory
    times = np.asarray(trajectory.times_s, dtype=np.float64)
    xy = np.asarray(trajectory.xy_m, dtype=np.float64)
    keep = merge_short_legs(times, xy, simplify_timed_path(times, xy, tolerance_m), limits, max_tolerance_m)
    k_t, k_xy = times[keep], xy[keep]
    if holds:
        k_t, k_xy = creep_as_hold(k_t, k_xy, creep_speed_mps)
    step = np.diff(k_xy, axis=0)
    length = np.hypot(*step.T)
    moving = np.flatnonzero(length / np.diff(k_t) >= HOVER_SPEED_MPS)
    if moving.size == 0:
        raise ValueError("the plan never moves: nothing to fly")
    first, last = moving[0], moving[-1]
    v0, vf = length[first] / (k_t[first + 1] - k_t[first]), length[last] / (k_t[last + 1] - k_t[last])
    u0, uf = step[first] / length[first], step[last] / length[last]
    run_in = v0 * (limits.accel_time(v0) + RUN_MARGIN_S)
    run_out = vf * (limits.accel_time(vf) + RUN_MARGIN_S)
    runup_xy = k_xy[0] - u0 * run_in if run_up else k_xy[0]
    runout_xy = k_xy[-1] + uf * run_out
    lead = [k_t[0] - run_in / v0] if run_up else []
    ext_t = np.concatenate([lead, k_t, [k_t[-1] + run_out / vf]])
    ext_xy = np.vstack([runup_xy[None, :]] * len(lead) + [k_xy, runout_xy[None, :]])
    path = Trajectory(times_s=ext_t, xy_m=ext_xy, velocity_mps=np.zeros_like(ext_xy))
    built = build_mission(path, origin, height_m, tolerance_m=0.0, home_item=home_item, keep_all=True)
    # On the mission clock: 0 at L_s.
    built = replace(built, arrival_s=built.arrival_s + ext_t[0], tolerance_m=float(tolerance_m),
                    meta={**built.meta, "runup_m": run_in if run_up else 0.0, "runout_m": run_out})
    if legs == "spline":
        items = list(built.items)
        for seq in built.nav_seq[1 if run_up else 0:-1]:
            items[seq] = replace(items[seq], command=MAV_CMD_NAV_SPLINE_WAYPOINT, param4=0.0)
        built = replace(built, items=tuple(items))
        if spline_accel_mps2 > 0:
            built = spline_item_speeds(built, spline_accel_mps2, from_w=1 if run_up else 0)
    start_seq = int(built.nav_seq[1 if run_up else 0])
    if blend_corners > 0 and legs == "waypoint":
        radii = blend_radii(ext_t, ext_xy, blend_corners * limits.accel_mps2)
        items = list(built.items)
        for w, seq in enumerate(built.nav_seq):
            if ext_t[w] >= k_t[0] and w < len(radii):
                items[seq] = replace(items[seq], param2=float(np.float32(radii[w])))
        built = replace(built, items=tuple(items))
    if not holds:
        items = list(built.items)
        for seq in built.nav_seq:
            items[seq] = replace(items[seq], param1=0.0)
        built = _loop_timed(replace(built, items=tuple(items)), start_seq)  # the items before L_s keep their seq
    elif timing is not None:
        built = _holds_of(built, timing)
    built = replace(built, meta={**built.meta, "legs": legs, "holds": holds})
    goal_w = int(np.argmin(np.abs(built.arrival_s - k_t[-1])))
    runup_s = 1.5 * limits.accel_time(v0) + RUN_MARGIN_S if run_up else 0.0
    return FlyableMission(built=built, reference=flown, plan_reference=trajectory, limits=limits, runup_xy_m=runup_xy, runup_s=runup_s,
                          start_seq=start_seq, goal_seq=int(built.nav_seq[goal_w]), end_seq=int(built.nav_seq[-1]),
                          duration_s=float(times[-1]), height_m=float(height_m), plan_speed_max_mps=speed_max,
                          plan_accel_max_mps2=accel_max)


#: Largest acceptance radius :func:`blend_radii` gives a waypoint, m.
MAX_BLEND_RADIUS_M = 40.0


def blend_radii(times_s: np.ndarray, xy_m: np.ndarray, accel_mps2: float, *, floor_m: float = 2.0,
                cap_m: float = MAX_BLEND_RADIUS_M) -> np.ndarray:
    """(N,) acceptance radius of each waypoint of the timed path ``(times_s, xy_m)``, m: the one at
    which a vehicle whose waypoint speed is ``sqrt(a d cot(turn / 2))`` (PX4's multicopter auto
    mode; ``a`` its horizontal acceleration, m/s^2) turns the corner at the slower of its two legs'
    speeds: ``d = v^2 tan(turn / 2) / a``; at most half the shorter leg and ``cap_m``, at least
    ``floor_m``; and never less than the radius before it (PX4 measures both its "previous waypoint
    in front" and its "off the track" checks against the radius of the waypoint it flies to: one
    smaller than where it left the previous one makes it fly back to that one first, slowing to a
    near stop, measured on PX4 SIH)."""
    step = np.diff(np.asarray(xy_m, dtype=np.float64), axis=0)
    length = np.hypot(*step.T)
    speed = length / np.maximum(np.diff(np.asarray(times_s, dtype=np.float64)), 1e-9)
    radii = np.full(len(xy_m), float(floor_m))
    for w in range(1, len(xy_m) - 1):
        a, b = length[w - 1], length[w]
        if a < 1e-6 or b < 1e-6:
            continue
        turn = math.acos(max(-1.0, min(1.0, float(step[w - 1] @ step[w]) / (a * b))))
        v = min(speed[w - 1], speed[w])
        d = v * v * math.tan(min(turn, math.radians(170)) / 2) / accel_mps2
        radii[w] = max(floor_m, min(d, 0.5 * min(a, b), cap_m))
    return np.maximum.accumulate(radii)


def spline_item_speeds(built: BuiltMission, accel_mps2: float, from_w: int = 0) -> BuiltMission:
    """``built`` with the DO_CHANGE_SPEED items of its legs timed for a spline controller that speeds
    up at ``accel_mps2`` along the track and ends each leg at that leg's own speed (ArduCopter: half
    of WPNAV_ACCEL, and a leg's end speed is the next leg's origin speed as set up with the speed of
    its DO_CHANGE_SPEED; measured on SITL with WPNAV_ACCEL 100: at leg averages the vehicle slowed
    into every waypoint where the plan speeds up, 37.5 m behind at its worst with the closed loop).

    A leg entered at ``u`` (the speed of the leg before; 0 after a hold) that must cover ``L`` m in
    its planned ``tau`` s gets the cruise speed ``v >= L / tau`` at which ramping from ``u`` at
    ``accel_mps2`` then cruising covers ``L`` in ``tau``: ``v tau - (v - u)^2 / (2 a) = L``
    (``u + a tau`` where even that is short). A leg whose average is below ``u`` keeps its average:
    it slows down, which the vehicle does at the next waypoint. Legs before ``from_w`` (the run-up,
    or the items a rest keeps) and legs with no DO_CHANGE_SPEED of their own are left as they are.

    :param accel_mps2: along-track acceleration of the spline legs, m/s^2, > 0.
    :param from_w: first leg (index of its start waypoint) whose item may change.
    """
    if not accel_mps2 > 0:
        raise ValueError(f"accel_mps2 must be > 0 m/s^2, got {accel_mps2!r}")
    items = list(built.items)
    speeds = np.array(built.leg_speed_mps, dtype=np.float64)
    arrival, hold = built.arrival_s, built.hold_s
    lengths = np.hypot(*np.diff(built.nav_xy_m, axis=0).T)
    u = float(speeds[from_w - 1]) if from_w > 0 else 0.0
    for w in range(from_w, speeds.size):
        if hold[w] > 0:
            u = 0.0
        seq = int(built.nav_seq[w]) + 1
        has_item = seq < len(items) and items[seq].command == MAV_CMD_DO_CHANGE_SPEED
        if has_item and w > 0:
            tau = float(arrival[w + 1] - (arrival[w] + hold[w]))
            average = float(lengths[w]) / tau
            v = average
            if average > u:
                disc = tau * tau - 2.0 * (float(lengths[w]) - u * tau) / accel_mps2
                v = u + accel_mps2 * (tau - math.sqrt(disc)) if disc >= 0 else u + accel_mps2 * tau
                v = max(v, average)
            speeds[w] = float(np.float32(v))
            items[seq] = replace(items[seq], param2=float(np.float32(v)))
        elif w > 0 and not has_item:
            speeds[w] = speeds[w - 1]
        u = float(speeds[w])
    return replace(built, items=tuple(items), leg_speed_mps=speeds)


def _loop_timed(built: BuiltMission, start_seq: int) -> BuiltMission:
    """``built`` without its speed items after L_s (item ``start_seq``): the closed loop commands the
    speed from there on (MAV_CMD_DO_CHANGE_SPEED, :mod:`.flight`), and every item written in flight
    costs speed (ArduCopter restarts the leg it flies once per item written in AUTO), so a mission
    flown with the loop is about half as many items: half as many restarts when its rest is
    rewritten, and a faster upload. The run-up keeps its speed item (the loop starts at L_s)."""
    keep = [it for it in built.items if it.command != MAV_CMD_DO_CHANGE_SPEED or it.seq < start_seq]
    index = {it.seq: k for k, it in enumerate(keep)}
    items = tuple(replace(it, seq=k) for k, it in enumerate(keep))
    return replace(built, items=items, nav_seq=np.asarray([index[int(s)] for s in built.nav_seq]),
                   meta={**built.meta, "speed_items": "run-up only (closed loop)"})


def _holds_of(built: BuiltMission, timing: VehicleTiming) -> BuiltMission:
    """``built`` with the hold of each hover waypoint as long as :func:`.corners.vehicle_timed`
    hovers there (shorter than the plan's: the runs leave early for their corners), so that a
    mission flown without the closed loop leaves its hovers in time too (to the second). The items' planned
    times (``arrival_s``) stay the plan's."""
    items = list(built.items)
    for x, y, t_from, t_to in timing.hovers:
        for w, seq in enumerate(built.nav_seq):
            if items[seq].param1 > 0 and math.hypot(*(built.nav_xy_m[w] - (x, y))) < 0.5:
                # Whole seconds: ArduCopter stores a waypoint's hold as an integer (93.94 reads back as 93).
                items[seq] = replace(items[seq], param1=float(max(0, round(t_to - t_from))))
                break
    return replace(built, items=tuple(items))


def _timed_for_corners(trajectory: Trajectory, limits: VehicleLimits, arrival_tolerance: float) -> VehicleTiming:
    """The raw DP path as the vehicle flies its corners (:func:`.corners.vehicle_timed`);
    :class:`MissionRefused` if it would reach L_f more than ``arrival_tolerance`` · T late."""
    timing = vehicle_timed(trajectory, limits)
    t_end = float(trajectory.times_s[-1])
    late = timing.arrival_s - t_end
    if late > arrival_tolerance * t_end + 1e-9:
        turns = sorted({round(turn) for turn, _ in timing.corners})
        slowest = min((v for _, v in timing.corners), default=math.nan)
        raise MissionRefused(
            f"the straight legs turn {len(timing.corners)} corners ({', '.join(f'{t} deg' for t in turns)}), which the "
            f"vehicle flies at down to {slowest:.1f} m/s ({limits.name('accel')} {limits.accel_mps2:g} m/s^2, "
            f"{limits.name('jerk')} {limits.jerk_mps3:g} m/s^3, {limits.name('radius')} {limits.wp_radius_m:g} m); "
            f"its hovers cannot absorb the {timing.corner_loss_s:.1f} s they cost: it would reach L_f at "
            f"t = {timing.arrival_s:.1f} s, {late:.1f} s after T = {t_end:g} s (more than "
            f"{100 * arrival_tolerance:g} %); fly the smoothed plan or give it more time", limits.name("accel"))
    return timing


def _padded(items: list, count: int) -> list:
    """``items`` followed by spare items up to ``count``: MAV_CMD_DO_CHANGE_SPEED with speed -1 ("no
    change"), which the vehicle passes at once. They are the same whatever the mission, so a rest
    rewritten in flight need not send them again (each item written in AUTO costs speed)."""
    out = list(items)
    while len(out) < count:
        out.append(MissionItem(seq=len(out), frame=MAV_FRAME_MISSION, command=MAV_CMD_DO_CHANGE_SPEED, current=0,
                               autocontinue=1, param1=SPEED_TYPE_GROUND, param2=-1.0, param3=-1.0, param4=0.0,
                               x=0, y=0, z=0.0, mission_type=0))
    return out


def pad_mission(mission: FlyableMission, count: int) -> FlyableMission:
    """``mission`` with spare items up to ``count`` (no-op speed items, :func:`_padded`), so that a
    replanned rest can later be written over its tail in flight (MISSION_WRITE_PARTIAL_LIST keeps
    the mission's length)."""
    items = _padded(list(mission.built.items), count)
    return replace(mission, built=replace(mission.built, items=tuple(items)))


def changed_through(old: Sequence[MissionItem], new: Sequence[MissionItem], first: int) -> int:
    """The last seq from ``first`` on where ``new`` differs from ``old`` (NaN equals NaN), at least
    ``first``: what a partial write must send for the vehicle to hold ``new``."""
    def same(a: MissionItem, b: MissionItem) -> bool:
        return all(x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))
                   for x, y in zip(astuple(a), astuple(b)))
    if len(old) != len(new):
        return len(new) - 1
    return max([first] + [k for k in range(first, len(new)) if not same(old[k], new[k])])


#: A rest that starts within this distance of the kept waypoint where the vehicle holds starts from
#: that hold (:func:`continue_mission`), m.
HOVER_START_M = 0.5


def continue_mission(flying: FlyableMission, rest: Trajectory, origin: GeoOrigin, *, keep_until_s: float,
                     smooth: bool, tolerance_m: float = DEFAULT_FLY_TOLERANCE_M,
                     max_tolerance_m: float = DEFAULT_MAX_TOLERANCE_M, legs: str = "auto",
                     holds: bool = False, blend_corners: float = 0.0,
                     spline_accel_mps2: float = 0.0, cut_leg: bool = False) -> FlyableMission:
    """The mission that replaces ``flying`` on the vehicle in flight with the replanned ``rest``.

    Its items up to the last NAV item of ``flying`` planned at or before ``keep_until_s`` are
    ``flying``'s own, unchanged (ArduCopter restarts the leg it flies at any write anyway). After
    them come the items of the spliced reference (``flying``'s plan until ``rest`` begins, then
    ``rest``) from that item's time on, built as :func:`build_flyable_mission` builds (no run-up).
    With ``holds``, the last kept waypoint takes the hold of the spliced reference too: ``flying``'s
    hold there belongs to the old plan, which may hover past the switch where the rest leaves
    (meta ``changed_from_seq``: the first item that differs from ``flying``'s, where a write starts).

    With ``cut_leg`` (ArduCopter, which restarts its leg at every write: issue 19 item 1), a rest that
    begins on the leg after the last kept waypoint *cuts* that leg: the leg's NAV item (the one the
    vehicle may be flying to) moves to where the rest begins, keeping its seq and its kind, and the rest's
    items follow it. The vehicle then leaves the old plan where the rest begins, not at the next
    waypoint, however long the leg; the items before that NAV item (with the speed of its leg) stay. A
    rest that begins after a hold at the kept waypoint, or within ``tolerance_m`` of it, is built from
    that waypoint instead.

    :param flying: the mission on the vehicle.
    :param rest: the replanned rest, mission clock from its switch time to T, map frame.
    :param keep_until_s: mission time up to which the vehicle keeps the items it has, s (no later
        than ``rest`` begins; the rule of :func:`~uav_cell_planner.core.replan_state.earliest_switch_s`:
        ArduCopter keeps the NAV item it flies to or cuts its leg, PX4 also keeps the next two).
    :param cut_leg: cut the leg the rest begins on (above).
    :raises MissionRefused: the rest is too fast for the vehicle (names the limit), or it is a raw DP path
        (not ``smooth``) to be flown with ``holds`` (no closed loop), which ArduCopter does not fly on time.
    :raises ValueError: no item of ``flying`` to continue from before ``keep_until_s``, or nothing left.
    """
    if holds and not smooth:
        raise MissionRefused(
            "a replanned rest of the raw DP path (smoothing none) is flown in flight only with the closed loop "
            "(mavlink_closed_loop: true): with holds and no loop, measured on ArduCopter SITL, the paper mission "
            "replanned at t = 30 s reached L_f 38 s (16 %) late, where the closed loop was 1.3 % late; the "
            "flying mission stays", "mavlink_closed_loop")
    built = flying.built
    kept = np.flatnonzero(built.arrival_s <= keep_until_s + 1e-9)
    if kept.size == 0 or kept[-1] >= built.nav_seq.size - 2:
        raise ValueError(f"no waypoint of the flying mission to continue from before t = {keep_until_s:g} s")
    w = int(kept[-1])
    reference = splice(flying.plan_reference or flying.reference, rest)
    t_from, t_rest = float(built.arrival_s[w]), float(rest.times_s[0])
    after = np.asarray(reference.times_s) >= t_from - 1e-9
    tail_ref = Trajectory(times_s=reference.times_s[after], xy_m=reference.xy_m[after],
                          velocity_mps=reference.velocity_mps[after])
    from_kept = float(np.hypot(*(np.asarray(rest.xy_m[0]) - built.nav_xy_m[w])))
    # A rest that begins after a hold, or within the mission's tolerance of the kept waypoint, is built from
    # that waypoint (the vehicle leaves the hold on the rest's own first leg): as a leg of its own from a
    # hold, measured on SITL (paper, the rest 5.6 m from it), the vehicle crawled at 0.75-0.97 m/s there.
    cuts = cut_leg and built.hold_s[w] == 0 and t_rest >= t_from and from_kept > max(tolerance_m, HOVER_START_M)
    if cuts:
        # The rest begins on the leg to waypoint w + 1: that waypoint becomes the rest's first one.
        at, tail_ref = w + 1, rest
    else:
        at = w
        if from_kept <= HOVER_START_M and t_rest > t_from and built.hold_s[w] > 0:
            # A rest that begins where the vehicle holds (a switch in a hold): the tail is that hold
            # until the rest begins, then the rest (not the old plan's creep away from it and back).
            tail_ref = Trajectory(times_s=np.concatenate([[t_from], rest.times_s]),
                                  xy_m=np.vstack([built.nav_xy_m[w][None, :], rest.xy_m]),
                                  velocity_mps=np.vstack([np.zeros((1, 2)), rest.velocity_mps]))
            reference = Trajectory(times_s=np.concatenate([reference.times_s[~after], tail_ref.times_s]),
                                   xy_m=np.vstack([reference.xy_m[~after], tail_ref.xy_m]),
                                   velocity_mps=np.vstack([reference.velocity_mps[~after], tail_ref.velocity_mps]))
        # The tail starts exactly at the kept waypoint (its planned position), so no leg is lost.
        tail_ref.xy_m[0] = built.nav_xy_m[w]
    tail = build_flyable_mission(tail_ref, origin, flying.height_m, flying.limits, smooth=smooth,
                                 tolerance_m=tolerance_m, max_tolerance_m=max_tolerance_m,
                                 home_item=built.home_item, legs=legs, holds=holds, run_up=False,
                                 blend_corners=blend_corners, spline_accel_mps2=spline_accel_mps2)
    tb = tail.built
    seq_at, first = int(built.nav_seq[at]), int(tb.nav_seq[0])
    if cuts:
        # From the cut NAV item on, the tail's items (its first waypoint is where the rest begins).
        prefix, rest_items, tail_from = list(built.items[:seq_at]), tb.items[first:], 0
        changed_from, continues_at, continues_s = seq_at, int(built.nav_seq[w]), t_rest
    else:
        # After the tail's first waypoint (the kept one), the tail's items.
        prefix, rest_items, tail_from = list(built.items[:seq_at + 1]), tb.items[first + 1:], 1
        changed_from, continues_at, continues_s = seq_at + 1, seq_at, t_from
    keep_w = at + tail_from  # waypoints of ``flying`` that stay (a cut one is the tail's first)
    hold_s = np.concatenate([built.hold_s[:keep_w], tb.hold_s[tail_from:]])
    if not cuts:
        tail_hold = tail.items[first].param1  # of the tail's first waypoint, the kept one
        if holds and tail_hold != prefix[-1].param1:
            prefix[-1] = replace(prefix[-1], param1=tail_hold)
            hold_s[w], changed_from = tb.hold_s[0], seq_at
    shift = seq_at - first  # the tail's first waypoint lands on the kept (or cut) one's seq
    items = prefix + [replace(it, seq=it.seq + shift, current=0) for it in rest_items]
    if len(items) > len(built.items):
        raise ValueError(f"the replanned rest needs {len(items)} items; the mission on the vehicle has room for "
                         f"{len(built.items)} (built with spare items: pad_mission)")
    padded = tuple(_padded(items, len(built.items)))
    nav_seq = np.concatenate([built.nav_seq[:keep_w], tb.nav_seq[tail_from:] + shift])
    combined = replace(
        tb, items=padded, nav_seq=nav_seq,
        nav_xy_m=np.vstack([built.nav_xy_m[:keep_w], tb.nav_xy_m[tail_from:]]),
        arrival_s=np.concatenate([built.arrival_s[:keep_w], tb.arrival_s[tail_from:]]),
        hold_s=hold_s,
        leg_speed_mps=np.concatenate([built.leg_speed_mps[:at], tb.leg_speed_mps]),
        meta={**tb.meta, "continues_at_seq": continues_at, "continues_at_s": continues_s,
              "changed_from_seq": changed_from, "cuts_leg": bool(cuts),
              "changed_through_seq": changed_through(built.items, padded, changed_from)})
    # The plan flown then continued; for a raw path also as the vehicle flies it (the tail timed for it).
    flown = splice(flying.reference, tail.reference) if tail.timed_for_vehicle else reference
    return replace(tail, built=combined, reference=flown, plan_reference=reference,
                   runup_xy_m=flying.runup_xy_m, runup_s=flying.runup_s,
                   start_seq=flying.start_seq, goal_seq=int(tail.goal_seq + shift), end_seq=int(tail.end_seq + shift))
