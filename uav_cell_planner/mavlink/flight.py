"""Flying a verified mission on schedule: start-up, the closed loop, and a safe end.

:func:`prepare_flight` waits until the vehicle is ready (autopilot heartbeat, 3D GPS fix, pre-arm
checks passing), checks that the vehicle holds exactly the verified mission (read-back), then in
its ``prepare`` mode (ArduCopter GUIDED, PX4 AUTO.LOITER) arms, takes off to the flight height and
flies to the run-up point of the mission (:class:`~.flyable.FlyableMission`).
:func:`fly_on_schedule` switches to the ``mission`` mode (AUTO, AUTO.MISSION; the mission clock
starts ``runup_s`` later, when the vehicle passes L_s at speed) and, with ``closed_loop``, sends
MAV_CMD_DO_CHANGE_SPEED (COMMAND_LONG, at most every ``speed_period_s`` of vehicle time) from the
:class:`~.schedule.ScheduleTracker` until the vehicle has passed the goal, pausing the mission
where the plan hovers; then the ``hold`` mode (LOITER, AUTO.LOITER). What differs between the
autopilots is asked of :mod:`.autopilot` (:func:`autopilot_of` the link).

Every failure is a :class:`FlightError` with a reason (``NOT_READY``, ``MISSION_MISMATCH``,
``MODE_DENIED``, ``ARM_DENIED``, ``TAKEOFF_FAILED``, ``NOT_AT_START``, ``LINK_LOST``,
``OVERRIDDEN``, ``TIMEOUT``). Whatever ends a flight in the air early (an error, Ctrl-C), the
vehicle is put in its hold mode, never left in its mission mode unattended (:func:`hold_position`)
-- except when the flight ended because the project is no longer the one in charge
(:attr:`FlightError.hands_off`), where it commands nothing more:

- ``OVERRIDDEN``: the vehicle left its mission mode (or disarmed) without this project asking --
  a pilot's RC switch, another ground station, a failsafe (LOITER, RTL, LAND, BRAKE). The pilot
  wins: no command is sent afterwards, and nothing switches back by itself.
- ``LINK_LOST`` after :attr:`FlightOptions.link_loss_limit_s` of vehicle time without a position
  (:mod:`.link_watch`). A shorter silence does not end the flight: the vehicle flies its mission
  on its own, ``link lost since t`` is logged, and the closed loop resumes where the vehicle is
  when telemetry returns. Past the limit the vehicle is left to its own failsafe.

Times are the vehicle's ``time_boot_ms`` (simulated time in SITL), except the wall-clock bounds on
waiting for a vehicle that does not answer a command (those concern the link).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from .flyable import DEFAULT_ARRIVAL_TOLERANCE, FlyableMission
from .geodesy import GeoOrigin, degrees_to_e7, geodetic_to_map_xy, map_to_geodetic
from .autopilot import ARDUCOPTER, Autopilot, autopilot_for
from .link import LinkError, Telemetry, VehicleLink, command_name, result_name
from .link_watch import DEFAULT_GAP_S, DEFAULT_LIMIT_S, LinkClosed, LinkLimitReached, LinkWatch
from .schedule import Progress, ScheduleTracker, splice
from .results import UploadStatus
from .upload import run_transfer

#: MAV_CMD_DO_PAUSE_CONTINUE: param1 0 = pause (hold on the track), 1 = continue.
MAV_CMD_DO_PAUSE_CONTINUE = mavlink.MAV_CMD_DO_PAUSE_CONTINUE
#: How long before a reference timed for the vehicle leaves a hover the paused mission continues, s
#: (the reference already holds the vehicle's start from rest; this covers the command's way).
RESUME_LEAD_S = 1.0
#: Vehicle time a mode change commanded in flight may take to show in the HEARTBEAT, s.
MODE_LAG_S = 3.0
#: Vehicle time after which a pause or continue by mode that does not show is sent again, s.
MODE_RESEND_S = 1.0
#: How long past its planned departure (mission time, s) the closed loop lets the vehicle keep a
#: hold of its mission before it skips to the next item (MAV_CMD_DO_SET_MISSION_CURRENT): ArduCopter
#: counts a hold from the vehicle's arrival, and again from a rewrite of the item it holds at.
HOLD_OVERRUN_S = 1.0
#: Ground speed below which the vehicle counts as holding at its waypoint, m/s.
HOLDING_BELOW_MPS = 0.5
#: SET_POSITION_TARGET type mask: position only.
_POSITION_ONLY = 0b110111111000


class FlightError(RuntimeError):
    """A flight could not start or go on; ``reason`` is one of the names in the module docstring.

    ``hands_off``: the flight ended because the project is no longer in charge (a pilot or
    failsafe took over, the link was silent past its limit): nothing may be commanded after it.
    """

    def __init__(self, reason: str, message: str, hands_off: bool = False) -> None:
        super().__init__(f"{reason}: {message}")
        self.reason = reason
        self.hands_off = hands_off
        self.report: FlightReport | None = None  # what the flight did until it ended (fly_on_schedule)


@dataclass(frozen=True)
class FlightOptions:
    """How a flight is started and flown.

    :param closed_loop: correct the speed in flight from the schedule error.
    :param ready_timeout_s: wall time to wait for the vehicle to be ready, s.
    :param link_gap_s: vehicle time without a position after which the link counts as lost
        (``link lost since t`` is logged; the flight goes on), s.
    :param link_loss_limit_s: vehicle time without a position after which the flight stops
        commanding and leaves the vehicle to its own failsafe (``LINK_LOST``, hands off), s.
    :param speed_period_s: shortest vehicle time between two speed commands, s.
    :param speed_step_mps: a new speed is sent when it differs this much from the last one sent, m/s.
    :param start_tolerance_m: how far from the run-up point the vehicle may be when AUTO starts, m.
    :param catch_up_s: the tracker's catch-up time (see :mod:`.schedule`), s.
    :param arrival_tolerance: fraction of T after which a predicted arrival is reported at risk.
    :param pause_below_mps: the closed loop pauses the mission (MAV_CMD_DO_PAUSE_CONTINUE) when the
        speed it would command is below this and the plan does not move off within half the
        S-curve time of its coming speed (so that the vehicle is at speed when the plan is).
    :param resume_above_mps: and continues it when that speed is above this (hysteresis), m/s.
    """

    closed_loop: bool = True
    ready_timeout_s: float = 60.0
    link_gap_s: float = DEFAULT_GAP_S
    link_loss_limit_s: float = DEFAULT_LIMIT_S
    speed_period_s: float = 0.5
    speed_step_mps: float = 0.1
    start_tolerance_m: float = 5.0
    catch_up_s: float = 6.0
    arrival_tolerance: float = DEFAULT_ARRIVAL_TOLERANCE
    pause_below_mps: float = 0.15
    resume_above_mps: float = 0.3


@dataclass
class FlightReport:
    """What a flight did, mission clock (0 = L_s at the planned start), map frame.

    :param times_s: (S,) sample times, s.  :param xy_m: (S, 2) positions.  :param speed_mps: (S,) ground speed.
    :param planned_xy_m: (S, 2) the plan at the same times.
    :param arrival_s: time of closest approach to L_f, s (NaN if never).
    :param commands: (t, speed m/s) of every speed command sent.
    :param at_risk: (t, predicted arrival) whenever the deadline was at risk.
    :param skips: (t, item) of every hold the closed loop ended because it ran past the plan's departure.
    :param link_gaps: (last position before, first after) of every telemetry outage longer than
        :attr:`FlightOptions.link_gap_s`, mission time, s (the second NaN if the link never came back).
    :param resumed_at_s: a resumed mission: mission time of its AUTO, s (NaN: a whole flight).
    """

    duration_s: float
    closed_loop: bool
    times_s: list[float] = field(default_factory=list)
    xy_m: list[tuple[float, float]] = field(default_factory=list)
    speed_mps: list[float] = field(default_factory=list)
    planned_xy_m: list[tuple[float, float]] = field(default_factory=list)
    arrival_s: float = math.nan
    runup_s: float = math.nan
    goal_miss_m: float = math.nan
    commands: list[tuple[float, float]] = field(default_factory=list)
    pauses: list[tuple[float, bool]] = field(default_factory=list)
    switches: list[tuple[float, float]] = field(default_factory=list)
    at_risk: list[tuple[float, float]] = field(default_factory=list)
    link_gaps: list[tuple[float, float]] = field(default_factory=list)
    skips: list[tuple[float, int]] = field(default_factory=list)
    resumed_at_s: float = math.nan

    def summary(self) -> dict:
        """Figures: arrival vs T, position error at equal times (0 <= t <= T), max speed; with a
        switch to a replanned rest: the error after it, the lowest speed and the largest turn
        (:func:`_turn_max`, vehicle and plan) in the 20 s after it, and from it to T where the plan
        flies (:func:`_where_the_plan_flies`) the lowest speed and the largest angle off the plan's course."""
        t = np.asarray(self.times_s)
        switch: dict = {}
        if self.switches and t.size:
            t_sw = self.switches[-1][0]
            after = (t >= t_sw) & (t <= self.duration_s)
            if after.any():
                e = np.hypot(*(np.asarray(self.xy_m) - np.asarray(self.planned_xy_m))[after].T)
                near = np.flatnonzero((t >= t_sw) & (t <= t_sw + 20.0))
                planned = np.asarray(self.planned_xy_m)
                p_speed = np.hypot(*np.diff(planned[near], axis=0).T) / np.maximum(np.diff(t[near]), 1e-6)
                switch = {"switch_s": t_sw, "error_median_after_switch_m": float(np.median(e)),
                          "error_max_after_switch_m": float(np.max(e)),
                          "speed_min_after_switch_mps": float(np.min(np.asarray(self.speed_mps)[near])),
                          "planned_speed_min_after_switch_mps": float(np.min(p_speed)) if p_speed.size else math.nan,
                          "turn_max_after_switch_deg": _turn_max(t, np.asarray(self.xy_m), t_sw, t_sw + 20.0),
                          "planned_turn_max_after_switch_deg": _turn_max(t, planned, t_sw, t_sw + 20.0)}
                flies = _where_the_plan_flies(t, np.asarray(self.xy_m), np.asarray(self.speed_mps), planned, t_sw,
                                              self.duration_s)
                switch.update(speed_min_where_plan_flies_mps=flies[0], heading_off_max_where_plan_flies_deg=flies[1])
        inside = (t >= 0) & (t <= self.duration_s)
        err = np.hypot(*(np.asarray(self.xy_m) - np.asarray(self.planned_xy_m))[inside].T) if inside.any() \
            else np.array([math.nan])
        return {
            "duration_s": self.duration_s, "closed_loop": self.closed_loop, "arrival_s": self.arrival_s,
            "arrival_error_s": self.arrival_s - self.duration_s,
            "arrival_error_pct": 100.0 * (self.arrival_s - self.duration_s) / self.duration_s,
            "goal_miss_m": self.goal_miss_m, "runup_s": self.runup_s,
            "error_median_m": float(np.median(err)), "error_p95_m": float(np.percentile(err, 95)),
            "error_max_m": float(np.max(err)),
            "speed_max_mps": float(np.max(np.asarray(self.speed_mps)[inside])) if inside.any() else math.nan,
            **switch, "speed_commands": len(self.commands), "pauses": sum(1 for _, p in self.pauses if p),
            "switches": len(self.switches),
            "deadline_at_risk": bool(self.at_risk),
            "hold_skips": len(self.skips), "link_gaps": len(self.link_gaps),
            "link_gap_max_s": max((b - a for a, b in self.link_gaps), default=0.0),
            "resumed_at_s": self.resumed_at_s,
        }


def _courses(t: np.ndarray, xy: np.ndarray, keep: np.ndarray, span_s: float, min_step_m: float) -> np.ndarray:
    """Course, rad (ENU, from east), of the track ``xy`` at the samples ``keep``: towards the first later
    sample at least ``min_step_m`` away, if that is within ``span_s`` (NaN otherwise: a hover has none)."""
    course = np.full(keep.size, np.nan)
    for n, k in enumerate(keep):
        far = np.flatnonzero(np.hypot(*(xy[k + 1:] - xy[k]).T) >= min_step_m)
        if far.size and t[k + 1 + far[0]] - t[k] <= span_s:
            d = xy[k + 1 + far[0]] - xy[k]
            course[n] = math.atan2(d[1], d[0])
    return course


def _turn_max(t: np.ndarray, xy: np.ndarray, t0: float, t1: float, span_s: float = 5.0,
              min_step_m: float = 2.0) -> float:
    """The largest change of course, degrees (0..180), over any ``span_s`` within ``[t0, t1]``, of
    the track ``xy`` (m) sampled at ``t`` (s); the course of each sample is that of the next
    ``min_step_m`` m or more (NaN where the track moves less: a hover has no course)."""
    keep = np.flatnonzero((t >= t0) & (t <= t1))
    course = _courses(t, xy, keep, span_s, min_step_m)
    turn = 0.0
    for n in range(keep.size):
        later = (t[keep] > t[keep[n]]) & (t[keep] <= t[keep[n]] + span_s) & ~np.isnan(course)
        if np.isnan(course[n]) or not later.any():
            continue
        delta = np.abs(np.angle(np.exp(1j * (course[later] - course[n]))))
        turn = max(turn, float(np.degrees(delta.max())))
    return turn


#: Where the plan flies, for the figures after a switch: at least this speed, m/s ...
PLAN_FLIES_MPS = 3.0
#: ... over the last this many seconds (not the moment it leaves a hover, which a vehicle follows from rest).
PLAN_FLIES_FOR_S = 3.0


def _where_the_plan_flies(t: np.ndarray, xy: np.ndarray, speed: np.ndarray, planned: np.ndarray, t0: float,
                          t1: float) -> tuple[float, float]:
    """After a switch (``t0`` to ``t1``, s), where the plan flies (:data:`PLAN_FLIES_MPS` for
    :data:`PLAN_FLIES_FOR_S`): the vehicle's lowest ground speed ``speed``, m/s, and its largest
    angle off the plan's course, degrees (0..180); NaN where the plan never flies."""
    keep = np.flatnonzero((t >= t0) & (t <= t1))
    if keep.size < 2:
        return math.nan, math.nan
    dt = np.maximum(np.diff(t), 1e-6)
    plan_speed = np.concatenate([[0.0], np.hypot(*np.diff(planned, axis=0).T) / dt])
    flies = np.array([k > 0 and bool((plan_speed[(t >= t[k] - PLAN_FLIES_FOR_S) & (t <= t[k])] >= PLAN_FLIES_MPS).all())
                      for k in keep])
    if not flies.any():
        return math.nan, math.nan
    off = np.abs(np.angle(np.exp(1j * (_courses(t, xy, keep, 5.0, 2.0) - _courses(t, planned, keep, 5.0, 2.0)))))
    off = off[flies & ~np.isnan(off)]
    return float(np.min(speed[keep][flies])), float(np.degrees(off.max())) if off.size else math.nan


def _wall_bound(deadline_wall: float, what: str) -> None:
    if time.monotonic() > deadline_wall:
        raise FlightError("TIMEOUT", what)


def autopilot_of(link: VehicleLink) -> Autopilot:
    """The :class:`~.autopilot.Autopilot` of the vehicle heard on ``link`` (ArduCopter's conventions
    for an autopilot this package does not know, e.g. a test peer)."""
    return autopilot_for(link.telemetry().autopilot) or ARDUCOPTER


def set_mode(link: VehicleLink, mode: str) -> None:
    """Switch to ``mode``: a role (``prepare``, ``mission``, ``hold``) or a mode name of the vehicle's
    autopilot (MAV_CMD_DO_SET_MODE); :class:`FlightError` ``MODE_DENIED`` if refused."""
    autopilot = autopilot_of(link)
    try:
        result = link.command_long(mavlink.MAV_CMD_DO_SET_MODE, autopilot.set_mode_params(mode))
    except LinkError as err:
        raise FlightError("LINK_LOST", f"switching to {mode}: {err}") from err
    if result != mavlink.MAV_RESULT_ACCEPTED:
        raise FlightError("MODE_DENIED", f"the vehicle refused mode {autopilot.roles.get(mode, mode)}: "
                          f"{result_name(result)}")


def hold_position(link: VehicleLink) -> bool:
    """Best effort: put the vehicle in its hold mode (LOITER, PX4 AUTO.LOITER: hold position; a pilot
    can take over). True if accepted."""
    try:
        set_mode(link, "hold")
        return True
    except FlightError:
        return False


def vehicle_xy(t: Telemetry, origin: GeoOrigin) -> np.ndarray:
    """(2,) map position of the vehicle, m."""
    return geodetic_to_map_xy(np.array([t.lat_deg]), np.array([t.lon_deg]), origin,
                              up_m=np.array([t.relative_alt_m]))[0]


def _heartbeat(link: VehicleLink, timeout_s: float) -> None:
    """The autopilot's heartbeat within ``timeout_s`` (wall), else :class:`FlightError` ``NOT_READY``."""
    try:
        link.wait_heartbeat(timeout_s)
    except LinkError as err:
        raise FlightError("NOT_READY", str(err)) from err


def wait_ready(link: VehicleLink, timeout_s: float) -> Telemetry:
    """Telemetry once the vehicle has a 3D fix, passes its pre-arm checks and reports a position.

    :raises FlightError: ``NOT_READY`` after ``timeout_s`` (wall), naming what is missing.
    """
    _heartbeat(link, timeout_s)
    ready = link.wait_for(lambda t: t.gps_fix >= 3 and t.prearm_ok and math.isfinite(t.lat_deg), timeout_s)
    if ready is None:
        t = link.telemetry()
        missing = [name for name, ok in (("a 3D GPS fix", t.gps_fix >= 3), ("passing pre-arm checks", t.prearm_ok),
                                         ("a position", math.isfinite(t.lat_deg))) if not ok]
        said = [s for s in t.status_texts if "PreArm" in s or "Arm" in s][-2:]
        raise FlightError("NOT_READY", f"the vehicle is not ready after {timeout_s:g} s: missing {' and '.join(missing)}"
                          + (f" ({'; '.join(said)})" if said else ""))
    return ready


def verify_on_vehicle(link: VehicleLink, mission: FlyableMission) -> None:
    """Read the vehicle's mission back; :class:`FlightError` ``MISSION_MISMATCH`` unless it is ``mission``."""
    result = run_transfer(link, mission.items, home_item=mission.built.home_item, verify_only=True)
    if result.status is not UploadStatus.SUCCESS:
        raise FlightError("MISSION_MISMATCH", f"the vehicle does not hold the verified mission: "
                          f"{result.status.value}: {result.message}")


def _goto(link: VehicleLink, origin: GeoOrigin, xy_m: np.ndarray, height_m: float) -> None:
    lat, lon, _ = map_to_geodetic(np.asarray(xy_m, dtype=np.float64)[None, :], origin, up_m=height_m)
    sysid, compid = link.telemetry().target
    if autopilot_of(link).goto_by_reposition:  # hold there at the height it has (NaN altitude)
        link.send(link.connection.mav.command_int_encode(
            sysid, compid, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_DO_REPOSITION, 0, 0, -1.0,
            float(mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE), 0.0, math.nan,
            int(degrees_to_e7(lat)[0]), int(degrees_to_e7(lon)[0]), math.nan))
        return
    link.send(link.connection.mav.set_position_target_global_int_encode(
        0, sysid, compid, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, _POSITION_ONLY,
        int(degrees_to_e7(lat)[0]), int(degrees_to_e7(lon)[0]), float(height_m), 0, 0, 0, 0, 0, 0, 0, 0))


def prepare_flight(link: VehicleLink, mission: FlyableMission, origin: GeoOrigin,
                   options: FlightOptions = FlightOptions(), log: Callable[[str], None] = lambda s: None) -> None:
    """Ready, verified, armed, at height over the run-up point, hovering (see the module docstring)."""
    wait_ready(link, options.ready_timeout_s)
    verify_on_vehicle(link, mission)
    log("vehicle ready; mission on the vehicle verified")
    autopilot = autopilot_of(link)
    set_mode(link, "prepare")
    arm_wall = time.monotonic() + options.ready_timeout_s
    while True:  # pre-arm checks may still settle (e.g. the EKF origin): retry like a GCS, bounded
        result = link.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1,))
        if result == mavlink.MAV_RESULT_ACCEPTED or time.monotonic() > arm_wall:
            break
        time.sleep(1.0)
    if result != mavlink.MAV_RESULT_ACCEPTED:
        said = link.telemetry().status_texts[-2:]
        raise FlightError("ARM_DENIED", f"the vehicle refused to arm: {result_name(result)}"
                          + (f" ({'; '.join(said)})" if said else ""))
    if link.wait_for(lambda t: t.armed, 5.0) is None:
        raise FlightError("ARM_DENIED", "the vehicle accepted arming but does not report armed")
    t = link.telemetry()
    result = link.command_long(mavlink.MAV_CMD_NAV_TAKEOFF,
                               autopilot.takeoff_params(mission.height_m, t.alt_amsl_m - t.relative_alt_m))
    if result != mavlink.MAV_RESULT_ACCEPTED:
        raise FlightError("TAKEOFF_FAILED", f"the vehicle refused {command_name(mavlink.MAV_CMD_NAV_TAKEOFF)}: "
                          f"{result_name(result)}")
    log(f"armed; taking off to {mission.height_m:g} m")
    climb_wall = time.monotonic() + max(60.0, 3.0 * mission.height_m)
    if link.wait_for(lambda t: t.relative_alt_m >= mission.height_m - 1.0 or not t.armed,
                     climb_wall - time.monotonic()) is None or not link.telemetry().armed:
        raise FlightError("TAKEOFF_FAILED", f"did not reach {mission.height_m:g} m "
                          f"(at {link.telemetry().relative_alt_m:.1f} m, armed={link.telemetry().armed})")
    _hover_at_runup(link, mission, origin, options, log)


def _hover_at_runup(link: VehicleLink, mission: FlyableMission, origin: GeoOrigin, options: FlightOptions,
                    log: Callable[[str], None]) -> None:
    """In the prepare mode: fly to the mission's run-up point at its height and hover there."""
    target = mission.runup_xy_m
    log(f"flying to the run-up point ({target[0]:.1f}, {target[1]:.1f}) m")
    goto_wall = time.monotonic() + 120.0
    last_sent = -math.inf
    while True:
        _wall_bound(goto_wall, "the vehicle did not reach the run-up point within 120 s")
        t = link.wait_for(lambda t: True, 1.0) or link.telemetry()
        if time.monotonic() - last_sent > 1.0:
            _goto(link, origin, target, mission.height_m)
            last_sent = time.monotonic()
        dist = float(np.hypot(*(vehicle_xy(t, origin) - target)))
        if dist < 1.0 and t.ground_speed_mps < 0.3 and abs(t.relative_alt_m - mission.height_m) < 1.5:
            break
        time.sleep(0.05)
    t = link.telemetry()
    dist = float(np.hypot(*(vehicle_xy(t, origin) - target)))
    if dist > options.start_tolerance_m:
        raise FlightError("NOT_AT_START", f"the vehicle is {dist:.1f} m from the run-up point of the mission "
                          f"(at most {options.start_tolerance_m:g} m)")


def prepare_resume(link: VehicleLink, mission: FlyableMission, origin: GeoOrigin,
                   options: FlightOptions = FlightOptions(), log: Callable[[str], None] = lambda s: None) -> None:
    """Before a resumed mission (:mod:`uav_cell_planner.core.resume`): the vehicle armed in the air
    (where the pilot left it), the mission on it verified, then in the prepare mode (ArduCopter GUIDED,
    PX4 AUTO.LOITER) hovering over the mission's first item at its height. The user asked for it:
    this is the one mode change after an override, and only on request.

    :raises FlightError: ``NOT_READY`` (no heartbeat or position), ``NOT_AT_START`` (not armed in the
        air), ``MISSION_MISMATCH``, ``MODE_DENIED``, ``TIMEOUT``.
    """
    _heartbeat(link, options.ready_timeout_s)
    if link.wait_for(lambda t: math.isfinite(t.lat_deg), options.ready_timeout_s) is None:
        raise FlightError("NOT_READY", f"no position from the vehicle within {options.ready_timeout_s:g} s")
    t = link.telemetry()
    if not t.armed or t.relative_alt_m < 2.0:
        raise FlightError("NOT_AT_START", f"a mission resumes in the air: the vehicle is armed={t.armed} at "
                          f"{t.relative_alt_m:.1f} m (start a new flight instead)")
    verify_on_vehicle(link, mission)
    log("resuming: vehicle in the air; the resumed mission on the vehicle verified")
    set_mode(link, "prepare")
    _hover_at_runup(link, mission, origin, options, log)


def _wait_for_resume(link: VehicleLink, mission: FlyableMission, t0: float, watch: LinkWatch) -> None:
    """Hover in the prepare mode until mission time ``mission.reference`` starts (vehicle time
    ``t0`` is mission time 0, s), less :data:`RESUME_LEAD_S`; ``OVERRIDDEN`` if someone else changes
    the mode or disarms meanwhile."""
    autopilot = autopilot_of(link)
    start_vt = t0 + float(mission.reference.times_s[0]) - RESUME_LEAD_S
    last_vt = link.telemetry().vehicle_time_s
    while last_vt < start_vt:
        t = _next_position(link, last_vt, watch)
        last_vt = t.vehicle_time_s
        if not t.armed or t.custom_mode != autopilot.custom_mode("prepare"):
            raise FlightError("OVERRIDDEN", f"overridden by {t.mode_name} (armed={t.armed}) while waiting to "
                              f"resume: the project no longer commands the vehicle", hands_off=True)


def check_at_start(link: VehicleLink, mission: FlyableMission, origin: GeoOrigin, tolerance_m: float) -> None:
    """:class:`FlightError` ``NOT_AT_START`` unless the vehicle hovers at the run-up point, armed, at height."""
    t = link.telemetry()
    dist = float(np.hypot(*(vehicle_xy(t, origin) - mission.runup_xy_m)))
    if not t.armed or dist > tolerance_m or abs(t.relative_alt_m - mission.height_m) > 3.0:
        raise FlightError("NOT_AT_START", f"the vehicle must hover armed at the run-up point at {mission.height_m:g} m: "
                          f"it is {dist:.1f} m from it at {t.relative_alt_m:.1f} m, armed={t.armed}")


def _next_position(link: VehicleLink, after_s: float, watch: LinkWatch) -> Telemetry:
    """The telemetry of the first position newer than vehicle time ``after_s``, through outages up to
    the watch's limit; past it ``LINK_LOST`` (hands off: the vehicle is left to its failsafe)."""
    try:
        return watch.next_position(link, after_s)
    except LinkLimitReached as err:
        raise FlightError("LINK_LOST", f"{err}: the project stops commanding and leaves the vehicle to "
                          f"its mission and its own failsafe", hands_off=True) from err
    except LinkClosed as err:
        raise FlightError("LINK_LOST", str(err)) from err


def _check_auto(t: Telemetry, during: str, autopilot: Autopilot = ARDUCOPTER, holding: bool = False) -> None:
    """``OVERRIDDEN`` (hands off) unless the vehicle is armed flying its mission
    (:meth:`~.autopilot.Autopilot.in_mission`): someone else switched its mode or disarmed it."""
    if not t.armed:
        raise FlightError("OVERRIDDEN", f"overridden: the vehicle disarmed during {during} ({t.mode_name})",
                          hands_off=True)
    if not autopilot.in_mission(t.custom_mode, holding):
        raise FlightError("OVERRIDDEN", f"overridden by {t.mode_name} during {during}: the project no longer "
                          f"commands the vehicle", hands_off=True)


def _wait_for_start_line(link: VehicleLink, mission: FlyableMission, origin: GeoOrigin, t_auto: float,
                         watch: LinkWatch) -> float:
    """Vehicle time, s, at which the vehicle crosses the line through L_s normal to the run-up (interpolated)."""
    start = mission.reference.xy_m[0]
    u = start - mission.runup_xy_m
    u = u / np.hypot(*u)
    last_vt, prev = t_auto, None
    while True:
        t = _next_position(link, last_vt, watch)
        last_vt = t.vehicle_time_s
        _check_auto(t, "the run-up", autopilot_of(link))
        along = float((vehicle_xy(t, origin) - start) @ u)
        if along >= 0:
            if prev is None or prev[1] >= along:
                return t.vehicle_time_s
            return prev[0] + (t.vehicle_time_s - prev[0]) * (-prev[1]) / (along - prev[1])
        prev = (t.vehicle_time_s, along)
        if t.vehicle_time_s - t_auto > 4 * mission.runup_s + 30:
            raise FlightError("TIMEOUT", f"the vehicle did not reach L_s within {t.vehicle_time_s - t_auto:.0f} s of AUTO")


def _overrun_hold(mission: FlyableMission, t: Telemetry, ts: float) -> int | None:
    """The item to skip to (the one after the waypoint the vehicle holds at) when the vehicle still
    holds past the plan's departure from it by :data:`HOLD_OVERRUN_S`, else None; mission time ``ts``, s."""
    built = mission.built
    w = np.flatnonzero(built.nav_seq == t.mission_seq)
    if w.size == 0 or t.ground_speed_mps >= HOLDING_BELOW_MPS:
        return None
    k = int(w[0])
    if k + 1 >= built.nav_seq.size or built.hold_s[k] <= 0.0:
        return None
    if ts < float(built.arrival_s[k] + built.hold_s[k]) + HOLD_OVERRUN_S:
        return None
    return t.mission_seq + 1


def _cruise_lead(mission: FlyableMission, cap_mps: float) -> float | None:
    """The tracker's ``cruise_lead_s`` for ``mission``: half the time the vehicle takes to reach
    ``cap_mps`` from rest where its reference is timed for the vehicle, else None."""
    return 0.5 * mission.limits.accel_time(cap_mps) if mission.timed_for_vehicle else None


def fly_on_schedule(link: VehicleLink, mission: FlyableMission, origin: GeoOrigin, v_max_mps: float,
                    options: FlightOptions = FlightOptions(),
                    on_progress: Callable[[Progress, Telemetry, np.ndarray], None] | None = None,
                    log: Callable[[str], None] = lambda s: None,
                    swaps: Callable[[], FlyableMission | None] | None = None,
                    watch: LinkWatch | None = None, mission_zero_vt: float | None = None) -> FlightReport:
    """Start AUTO and fly ``mission`` to its end; the vehicle hovers at the run-up point (see
    :func:`prepare_flight`). Ends in LOITER (also on any error or Ctrl-C), except after a
    hands-off end (``OVERRIDDEN``, ``LINK_LOST`` past the limit), which commands nothing more.
    Returns the report.

    :param swaps: polled on every position: a mission that is now on the vehicle, verified,
        continuing this one with a replanned rest (:func:`~.flyable.continue_mission`: the items the
        vehicle flies and the next ones unchanged, so it goes on without a stop). The loop then
        tracks its reference (the old plan until the switch, the new one after).
    :param watch: waits for the positions through telemetry outages (default: one from ``options``
        logging to ``log``); its ``gaps`` go to the report.
    :param mission_zero_vt: a resumed mission (:func:`prepare_resume`): the vehicle time of mission
        time 0, s (the clock of the flight it resumes). AUTO then starts when the mission's reference
        does (the vehicle hovers at its first item until then), and the clock is that one, not the
        crossing of L_s.
    """
    if watch is None:
        watch = LinkWatch(options.link_gap_s, options.link_loss_limit_s, log=log)
    check_at_start(link, mission, origin, options.start_tolerance_m)
    cap = min(v_max_mps, mission.limits.speed_mps)
    tracker = ScheduleTracker(mission.reference, max_speed_mps=cap, catch_up_s=options.catch_up_s,
                              arrival_tolerance_s=options.arrival_tolerance * mission.duration_s,
                              cruise_lead_s=_cruise_lead(mission, cap))
    report = FlightReport(duration_s=mission.duration_s, closed_loop=options.closed_loop)
    tracker_reference = mission.reference
    plan_reference = mission.plan_reference or mission.reference  # what the report compares with
    plan_xy = ScheduleTracker(plan_reference, max_speed_mps=cap).planned_xy
    goal = mission.reference.xy_m[-1]
    link.clear_reached()
    autopilot = autopilot_of(link)
    hands_off = False
    t0 = math.nan
    try:
        first = autopilot.first_seq
        if mission_zero_vt is not None:
            _wait_for_resume(link, mission, mission_zero_vt, watch)
        result = link.command_long(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, (first, 0))
        if result != mavlink.MAV_RESULT_ACCEPTED:
            link.send(link.connection.mav.mission_set_current_encode(*link.telemetry().target, first))
        set_mode(link, "mission")
        t_auto = link.telemetry().vehicle_time_s
        # PX4 acknowledges the mode at once but shows it in its next HEARTBEAT (1 Hz).
        if link.wait_for(lambda t: autopilot.in_mission(t.custom_mode, False), MODE_LAG_S * 5) is None:
            t = link.telemetry()
            raise FlightError("MODE_DENIED", f"the vehicle accepted {autopilot.roles['mission']} but reports "
                              f"{t.mode_name} (armed={t.armed})")
        if mission_zero_vt is None:
            t0 = _wait_for_start_line(link, mission, origin, t_auto, watch)
            report.runup_s = t0 - t_auto
            log(f"AUTO at vehicle time {t_auto:.2f} s; passed L_s at {t0:.2f} s: the mission clock starts "
                f"(run-up {t0 - t_auto:.2f} s, predicted {mission.runup_s:.2f} s)")
        else:
            t0 = mission_zero_vt
            report.resumed_at_s = t_auto - t0
            log(f"AUTO at vehicle time {t_auto:.2f} s: resumed at t = {t_auto - t0:.1f} s on the mission clock "
                f"(its rest starts at t = {float(mission.reference.times_s[0]):.1f} s)")
        watch.to_mission_s = lambda vt: vt - t0
        last_vt, last_cmd_t, last_cmd, last_seq = t_auto, -math.inf, math.nan, -1
        last_skip = -1  # the item the loop last skipped a hold to
        prev: tuple[float, np.ndarray] | None = None
        passed = False
        paused = report_paused = False
        hold_until = -math.inf  # vehicle time until which the hold mode counts as the mission (a pause by mode)
        mode_sent = -math.inf   # vehicle time of the last mode command of a pause by mode
        heard = link.telemetry().status_count
        best = (math.inf, math.nan)
        while True:
            t = _next_position(link, last_vt, watch)
            last_vt = t.vehicle_time_s
            if t.status_count > heard:  # what the vehicle says in flight goes to the log
                for text in t.status_texts[-min(t.status_count - heard, len(t.status_texts)):]:
                    if not text.startswith(("Mission: ", "Reached command")):
                        log(f"vehicle: {text}")
                heard = t.status_count
            # PX4 holds (AUTO.LOITER) by itself at the end of its mission: past the goal that is the end.
            _check_auto(t, "the mission", autopilot, holding=paused or passed or t.vehicle_time_s < hold_until)
            ts = t.vehicle_time_s - t0
            xy = vehicle_xy(t, origin)
            report.times_s.append(ts)
            report.xy_m.append((float(xy[0]), float(xy[1])))
            report.speed_mps.append(t.ground_speed_mps)
            report.planned_xy_m.append(tuple(plan_xy(ts)))
            # Closest approach to L_f, interpolated between position samples.
            if prev is not None and not passed:
                d = xy - prev[1]
                L2 = float(d @ d)
                u = 0.0 if L2 == 0 else min(1.0, max(0.0, float((goal - prev[1]) @ d) / L2))
                miss = float(np.hypot(*(prev[1] + u * d - goal)))
                if miss < best[0]:
                    best = (miss, prev[0] + u * (ts - prev[0]))
                if best[0] < max(10.0, 2 * mission.limits.wp_radius_m) and miss > best[0] + 0.5:
                    passed = True
                    report.arrival_s, report.goal_miss_m = best[1], best[0]
                    log(f"passed the goal at t = {best[1]:.2f} s (T = {mission.duration_s:g} s), {best[0]:.2f} m off")
            prev = (ts, xy)
            new = swaps() if swaps is not None and not passed else None
            if new is not None:
                reference = splice(tracker_reference, new.reference)
                tracker = ScheduleTracker(reference, max_speed_mps=cap, catch_up_s=options.catch_up_s,
                                          arrival_tolerance_s=options.arrival_tolerance * mission.duration_s,
                                          start_tau_s=tracker._tau, cruise_lead_s=_cruise_lead(new, cap))
                plan_reference = splice(plan_reference, new.plan_reference or new.reference)
                plan_xy = ScheduleTracker(plan_reference, max_speed_mps=cap).planned_xy
                tracker_reference, mission = reference, new
                link.clear_reached()
                report.switches.append((ts, float(new.built.meta.get("continues_at_s", math.nan))))
                last_seq, last_cmd = -1, math.nan
                log(f"t = {ts:.1f} s: the replanned rest is on the vehicle: it continues from item "
                    f"{new.built.meta.get('continues_at_seq')} (t = {new.built.meta.get('continues_at_s', math.nan):.1f} s)")
            if ts >= 0 and not passed:
                progress = tracker.update(ts, xy)
                if progress.deadline_at_risk:
                    report.at_risk.append((ts, progress.predicted_arrival_s))
                if on_progress is not None:
                    on_progress(progress, t, xy)
                if options.closed_loop and mission.built.meta.get("holds", False):
                    skip = _overrun_hold(mission, t, ts)
                    if skip is not None and skip != last_skip:
                        link.send_command(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, (float(skip), 0.0))
                        report.skips.append((ts, skip))
                        log(f"t = {ts:.1f} s: the hold at item {t.mission_seq} ran past the plan's departure: "
                            f"on to item {skip}")
                        last_skip = skip
                if options.closed_loop:
                    if not mission.built.meta.get("holds", False):  # a held mission hovers by its own holds
                        # A reference timed for the vehicle already holds its start from the hover.
                        soon = ts + (RESUME_LEAD_S if mission.timed_for_vehicle else
                                     0.5 * mission.limits.accel_time(tracker.planned_speed_max(ts, ts + 15.0)))
                        moving_soon = tracker.planned_speed_max(ts, soon) > options.pause_below_mps
                        if paused and (progress.speed_raw_mps > options.resume_above_mps or moving_soon):
                            paused = False
                        elif not paused and progress.speed_raw_mps < options.pause_below_mps and not moving_soon \
                                and ts < mission.duration_s:  # past T the vehicle only has to get there
                            paused = True
                        if paused != report_paused:
                            if autopilot.pause_by_command:
                                link.send_command(MAV_CMD_DO_PAUSE_CONTINUE, (0.0 if paused else 1.0,))
                            else:  # hold and continue are mode changes; the mode lags the command
                                link.send_command(mavlink.MAV_CMD_DO_SET_MODE,
                                                  autopilot.set_mode_params("hold" if paused else "mission"))
                                hold_until = t.vehicle_time_s + MODE_LAG_S
                            report.pauses.append((ts, paused))
                            log(f"t = {ts:.1f} s: {'pause' if paused else 'continue'} the mission "
                                f"(behind {progress.behind_m:+.1f} m, planned {tracker.planned_speed(ts):.2f} m/s)")
                            report_paused = paused
                            last_cmd = math.nan  # a resumed mission gets its speed at once
                            mode_sent = t.vehicle_time_s
                        elif not autopilot.pause_by_command and t.vehicle_time_s - mode_sent >= MODE_RESEND_S and \
                                t.custom_mode != autopilot.custom_mode("hold" if paused else "mission"):
                            # A mode command is not acknowledged here (no wait in the loop): one lost on the
                            # link would leave the vehicle holding; send it again while the mode is not there.
                            link.send_command(mavlink.MAV_CMD_DO_SET_MODE,
                                              autopilot.set_mode_params("hold" if paused else "mission"))
                            hold_until = t.vehicle_time_s + MODE_LAG_S
                            mode_sent = t.vehicle_time_s
                    cmd = round(max(progress.speed_cmd_mps, autopilot.min_speed_mps), 2)
                    # A new leg: the mission's own DO_CHANGE_SPEED just reset the speed, so answer at once.
                    due = t.mission_seq != last_seq or ts - last_cmd_t >= options.speed_period_s and (
                        abs(cmd - last_cmd) >= options.speed_step_mps or ts - last_cmd_t >= 2.0)
                    if due or math.isnan(last_cmd):
                        link.send_command(mavlink.MAV_CMD_DO_CHANGE_SPEED, (1.0, cmd, -1.0, 0.0))
                        report.commands.append((ts, cmd))
                        last_cmd_t, last_cmd, last_seq = ts, cmd, t.mission_seq
            at_goal = float(np.hypot(*(xy - goal))) < max(10.0, 2 * mission.limits.wp_radius_m)
            if mission.end_seq in t.reached or (passed and t.ground_speed_mps < 0.2) or (
                    at_goal and t.mission_seq == mission.end_seq and t.ground_speed_mps < 0.2 and watch.gaps):
                break  # (the last: the end was reached during an outage, its MISSION_ITEM_REACHED lost)
            if ts > 2.0 * mission.duration_s + 120.0:
                raise FlightError("TIMEOUT", f"the mission did not end by t = {ts:.0f} s (T = {mission.duration_s:g} s)")
        if not passed:
            report.arrival_s, report.goal_miss_m = best[1], best[0]
    except FlightError as err:
        hands_off, err.report = err.hands_off, report
        raise
    finally:
        report.link_gaps = [(a - t0, b - t0) for a, b in watch.gaps]
        if not hands_off:
            hold_position(link)
    return report
