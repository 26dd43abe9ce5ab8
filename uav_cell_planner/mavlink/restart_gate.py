"""When a rest may be written in flight to a vehicle that restarts its leg at every write.

ArduCopter restarts the leg it flies whenever its mission is written in AUTO (any item, also an
unchanged one behind it: :attr:`~.autopilot.Autopilot.restarts_on_write`). The restart puts the leg's
origin at the vehicle's *stopping point*, about ``v^2 / (2 A)`` ahead along its track (A: the
waypoint acceleration), and flies from there at rest to the waypoint it flies to. When that waypoint
lies before the stopping point, the vehicle brakes past it and turns back: measured on SITL (node,
T = 240 s, a rest written at 12 m/s about 10 m before the waypoint it flew to): 1.1 m/s, then 65 m
behind the plan for 50 s. When it lies only a little beyond, the restarted leg is too short to speed
back up on: a rest written at 5.4 m/s about 18 m before it left the vehicle at 0.46 m/s, where a
restart with a long leg ahead keeps 2.4-2.8 m/s from 4-12 m/s. So a rest keeps the next waypoint
too when the one the vehicle flies to is closer than :func:`restart_room_m` (room to stop and to speed
back up at the spline legs' half acceleration; the flight clock,
:meth:`~.session.VehicleSession.flight_clock`), or it cuts the leg the vehicle flies, beginning that far
ahead of the vehicle (:func:`restart_switch`), and its write waits until the waypoint the vehicle flies
to lies that far ahead, at most :data:`MAX_WAIT_S` of vehicle time and never once the vehicle flies to
an item the write changes (a leg is longer than the distance the vehicle needs to speed up,
:func:`~.flyable.merge_short_legs`, so one waypoint passed is mostly enough).

Map-free: positions are compared in a local frame at the vehicle (:mod:`.geodesy`), m; speeds m/s.
"""
from __future__ import annotations

import math
import threading
from typing import Callable, Sequence

import numpy as np

from ..core.replan_state import earliest_switch_s
from .geodesy import GeoOrigin, e7_to_degrees, geodetic_to_map_xy
from .link import Telemetry, VehicleLink
from .mission import MAV_FRAME_MISSION, BuiltMission, MissionItem

#: Time beyond the braking distance the waypoint must lie ahead, s at the vehicle's speed.
STOP_SLACK_S = 0.5
#: Longest wait for the vehicle to clear its waypoint, s of vehicle time.
MAX_WAIT_S = 6.0
#: Vehicle time a write held back until the vehicle passed its waypoint takes to land, s (a rest's
#: items: 35 over 1.5 s of vehicle time at 10x SITL, measured).
GATED_WRITE_S = 1.0


def stopping_distance_m(speed_mps: float, accel_mps2: float) -> float:
    """Distance a vehicle at ``speed_mps`` needs to stop at ``accel_mps2``, plus :data:`STOP_SLACK_S`, m."""
    v = max(0.0, float(speed_mps))
    return v * v / (2.0 * max(float(accel_mps2), 1e-3)) + v * STOP_SLACK_S


def restart_room_m(speed_mps: float, accel_mps2: float, speed_up_scale: float = 0.5) -> float:
    """Room a restarted leg needs ahead of the vehicle, m: its stopping distance
    (:func:`stopping_distance_m`), where the leg starts at rest, plus the distance to speed back up to
    ``speed_mps`` at ``speed_up_scale`` of ``accel_mps2`` (ArduCopter's spline legs: half)."""
    v = max(0.0, float(speed_mps))
    return stopping_distance_m(v, accel_mps2) + v * v / (2.0 * max(speed_up_scale * float(accel_mps2), 1e-3))


def restart_room_s(speed_mps: float, accel_mps2: float, speed_up_scale: float = 0.5) -> float:
    """Time the vehicle at ``speed_mps`` takes to cover :func:`restart_room_m`, s (:data:`STOP_SLACK_S`
    at rest): how long after its write a rest that cuts the leg may begin (:func:`restart_switch`)."""
    v = max(0.0, float(speed_mps))
    return restart_room_m(v, accel_mps2, speed_up_scale) / v if v > 0.0 else STOP_SLACK_S


def restart_switch(built: BuiltMission, now_s: float, flown_to: int, clear: bool, speed_mps: float,
                   accel_mps2: float, speed_up_scale: float = 0.5) -> tuple[float, tuple[float, float]]:
    """When a rest may take over the mission ``built`` of a vehicle that restarts its leg at every write,
    flying to its waypoint ``flown_to`` (index of ``built.nav_seq``) at ``speed_mps`` at mission time
    ``now_s``, s: ``(earliest_switch_s, (write_from_s, room_s))``, the flight clock's
    (:class:`~.session.FlightClockReading`).

    ``clear``: that waypoint lies :func:`restart_room_m` ahead (:func:`clear_to_restart`); if not, the
    write waits until the vehicle is past it (:func:`wait_clear_to_restart`), so the next waypoint is
    the one kept and the write goes out no sooner than the planned arrival there plus
    :data:`GATED_WRITE_S`. The rest keeps the waypoint
    (:func:`~uav_cell_planner.core.replan_state.earliest_switch_s`) or cuts its leg
    (:func:`~.flyable.continue_mission` with ``cut_leg``), beginning ``room_s`` after its write
    (:func:`restart_room_s` at the faster of the vehicle's speed and the leg's), where the leg restarted
    at the write has room: :func:`~uav_cell_planner.core.replan_state.earliest_cut_s`."""
    kept, write_from = flown_to, float(now_s)
    if not clear:
        arrival = float(built.arrival_s[min(flown_to, built.arrival_s.size - 1)])
        kept, write_from = flown_to + 1, max(write_from, arrival + GATED_WRITE_S)
    earliest = earliest_switch_s(built.arrival_s, kept, restarts_on_write=True)
    legs = built.leg_speed_mps
    leg = float(legs[min(max(kept - 1, 0), legs.size - 1)]) if legs.size else 0.0
    return earliest, (write_from, restart_room_s(max(float(speed_mps), leg), accel_mps2, speed_up_scale))


def ahead_m(position_xy_m: np.ndarray, velocity_xy_mps: np.ndarray, target_xy_m: np.ndarray) -> float:
    """How far ``target`` lies ahead of the vehicle along its velocity, m (negative: behind; at rest:
    its distance)."""
    d = np.asarray(target_xy_m, dtype=float) - np.asarray(position_xy_m, dtype=float)
    v = np.asarray(velocity_xy_mps, dtype=float)
    speed = float(np.hypot(*v))
    return float(np.hypot(*d)) if speed < 1e-6 else float(d @ v) / speed


def clear_to_restart(telemetry: Telemetry, items: Sequence[MissionItem], accel_mps2: float,
                     speed_up_scale: float = 0.5) -> bool:
    """True when restarting the leg now costs least: the NAV item ``telemetry.mission_seq`` of ``items``
    (the mission as it will be after the write) lies :func:`restart_room_m` ahead of the vehicle, or
    there is no such item (nothing to turn back to) or no position."""
    seq = telemetry.mission_seq
    if not (0 <= seq < len(items)) or items[seq].frame == MAV_FRAME_MISSION:
        return True
    if not math.isfinite(telemetry.lat_deg + telemetry.lon_deg + telemetry.vel_ned_mps[0] + telemetry.vel_ned_mps[1]):
        return True
    here = GeoOrigin(lat_deg=telemetry.lat_deg, lon_deg=telemetry.lon_deg)
    target = geodetic_to_map_xy(e7_to_degrees(np.array([items[seq].x])), e7_to_degrees(np.array([items[seq].y])),
                                here)[0]
    velocity = np.array([telemetry.vel_ned_mps[1], telemetry.vel_ned_mps[0]])  # ENU from NED
    return ahead_m(np.zeros(2), velocity, target) >= restart_room_m(telemetry.ground_speed_mps, accel_mps2,
                                                                    speed_up_scale)


def _newer_than(vehicle_time_s: float) -> Callable[[Telemetry], bool]:
    return lambda t: t.vehicle_time_s != vehicle_time_s


def wait_clear_to_restart(link: VehicleLink, items: Sequence[MissionItem], accel_mps2: float,
                          cancel: threading.Event, max_wait_s: float = MAX_WAIT_S,
                          speed_up_scale: float = 0.5, changed_from: int | None = None) -> float:
    """Block until :func:`clear_to_restart` holds, ``cancel`` is set, the link is silent,
    ``max_wait_s`` of vehicle time passed or the vehicle flies to an item the write changes (seq >=
    ``changed_from``: waiting longer would only let it fly further into the old tail); returns the
    vehicle time waited, s."""
    start = link.telemetry().vehicle_time_s
    while not cancel.is_set():
        t = link.telemetry()
        waited = t.vehicle_time_s - start if math.isfinite(t.vehicle_time_s - start) else 0.0
        if waited >= max_wait_s or clear_to_restart(t, items, accel_mps2, speed_up_scale) or \
                (changed_from is not None and t.mission_seq >= changed_from):
            return max(0.0, waited)
        if link.wait_for(_newer_than(t.vehicle_time_s), 1.0) is None:
            return max(0.0, waited)  # no position for a second (an outage): the write waits no longer here
    return 0.0
