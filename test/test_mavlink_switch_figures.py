"""Issue 19 item 1, on its own (pure): a rest's write waits until the vehicle is clear of the waypoint it
flies to (ArduCopter restarts the leg at the write, from its stopping point), and the flight's figures
after a switch measure the issue's targets where the plan flies (lowest speed, largest angle off the
plan's course)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from uav_cell_planner.mavlink.flight import FlightReport
from uav_cell_planner.mavlink.geodesy import GeoOrigin, degrees_to_e7, map_to_geodetic
from uav_cell_planner.mavlink.link import Telemetry
from uav_cell_planner.mavlink.mission import MAV_CMD_NAV_SPLINE_WAYPOINT, MAV_FRAME_MISSION, MissionItem
from uav_cell_planner.mavlink.restart_gate import (GATED_WRITE_S, ahead_m, clear_to_restart, restart_room_m,
                                                   restart_room_s, restart_switch, stopping_distance_m)

ORIGIN = GeoOrigin(lat_deg=-35.363262, lon_deg=149.165237, alt_m=584.0)


def _waypoint(seq: int, xy_m: tuple[float, float]) -> MissionItem:
    lat, lon, _ = map_to_geodetic(np.array([xy_m]), ORIGIN)
    return MissionItem(seq=seq, frame=3, command=MAV_CMD_NAV_SPLINE_WAYPOINT, current=0, autocontinue=1,
                       param1=0.0, param2=0.0, param3=0.0, param4=0.0, x=int(degrees_to_e7(lat)[0]),
                       y=int(degrees_to_e7(lon)[0]), z=120.0)


def _flying_east(x_m: float, speed_mps: float, seq: int) -> Telemetry:
    lat, lon, _ = map_to_geodetic(np.array([[x_m, 0.0]]), ORIGIN)
    return Telemetry(vehicle_time_s=10.0, lat_deg=float(lat[0]), lon_deg=float(lon[0]), relative_alt_m=120.0,
                     vel_ned_mps=(0.0, speed_mps, 0.0), mission_seq=seq)


def test_the_stopping_distance_and_what_lies_ahead() -> None:
    assert stopping_distance_m(12.0, 2.5) == pytest.approx(144.0 / 5.0 + 6.0)
    assert stopping_distance_m(0.0, 2.5) == 0.0
    assert restart_room_m(12.0, 2.5) == pytest.approx(144.0 / 5.0 + 6.0 + 144.0 / 2.5)
    assert restart_room_m(12.0, 2.5, speed_up_scale=1.0) == pytest.approx(144.0 / 5.0 + 6.0 + 144.0 / 5.0)
    assert ahead_m(np.zeros(2), np.array([10.0, 0.0]), np.array([30.0, 40.0])) == pytest.approx(30.0)
    assert ahead_m(np.zeros(2), np.array([10.0, 0.0]), np.array([-5.0, 0.0])) == pytest.approx(-5.0)
    assert ahead_m(np.zeros(2), np.zeros(2), np.array([3.0, 4.0])) == pytest.approx(5.0)  # at rest: its distance


def test_a_write_waits_while_the_waypoint_flown_to_lies_too_close_ahead() -> None:
    """At 12 m/s eastwards (room 34.8 m to stop at 2.5 m/s^2 plus 57.6 m to speed back up at half of it:
    92.4 m) towards item 2 at x = 150 m: clear at x = 50 m (100 m ahead), not at x = 80 m (70 m: the
    restarted leg is too short), nor past it; clear again once the vehicle flies to item 3 at x = 300 m;
    slow, or with no NAV item flown to, or no position: nothing to wait for."""
    items = [_waypoint(0, (0.0, 0.0)), _waypoint(1, (0.0, 0.0)), _waypoint(2, (150.0, 0.0)),
             _waypoint(3, (300.0, 0.0)),
             MissionItem(seq=4, frame=MAV_FRAME_MISSION, command=178, current=0, autocontinue=1, param1=1.0,
                         param2=-1.0, param3=-1.0, param4=0.0, x=0, y=0, z=0.0)]
    assert clear_to_restart(_flying_east(50.0, 12.0, 2), items, 2.5)
    assert not clear_to_restart(_flying_east(80.0, 12.0, 2), items, 2.5)
    assert not clear_to_restart(_flying_east(160.0, 12.0, 2), items, 2.5)  # passed it, not yet on to item 3
    assert clear_to_restart(_flying_east(160.0, 12.0, 3), items, 2.5)
    assert not clear_to_restart(_flying_east(160.0, 12.0, 3), items, 2.5, speed_up_scale=0.2)  # needs 179 m
    assert clear_to_restart(_flying_east(80.0, 1.0, 2), items, 2.5)  # slow: it stops well before
    assert clear_to_restart(_flying_east(80.0, 12.0, 4), items, 2.5)  # a speed item: no position to turn to
    assert clear_to_restart(_flying_east(80.0, 12.0, 9), items, 2.5)
    assert clear_to_restart(Telemetry(mission_seq=2), items, 2.5)


def test_a_rest_may_cut_the_leg_flown_where_the_restarted_leg_has_room() -> None:
    """Issue 19 item 1: flying to a waypoint far ahead, a rest need not wait for it: it may begin on the
    leg, the restart's room (92.4 m at 12 m/s: 7.7 s) after its write. Close to it (not clear), the write
    waits until the vehicle is past it, so the next waypoint is the one kept and the write goes out after
    the planned arrival at the close one."""
    from uav_cell_planner.mavlink.mission import BuiltMission

    room = 92.4 / 12.0
    assert restart_room_s(12.0, 2.5) * 12.0 == pytest.approx(restart_room_m(12.0, 2.5))
    assert restart_room_s(0.0, 2.5) == pytest.approx(0.5)  # at rest: the stop slack
    arrival = np.array([0.0, 10.0, 40.0, 60.0])
    built = BuiltMission(items=(), origin=ORIGIN, home_item=True, nav_seq=np.arange(4), nav_xy_m=np.zeros((4, 2)),
                         arrival_s=arrival, hold_s=np.zeros(4), leg_speed_mps=np.array([12.0, 12.0, 6.0]),
                         tolerance_m=5.0)
    earliest, (write_from, room_s) = restart_switch(built, 12.0, 2, True, 12.0, 2.5)  # 28 s before waypoint 2
    assert earliest == 40.0 + 1.0 and write_from == 12.0 and room_s == pytest.approx(room)
    earliest, (write_from, room_s) = restart_switch(built, 38.0, 2, False, 12.0, 2.5)  # 2 s before: the next
    assert earliest == 60.0 + 1.0 and write_from == 40.0 + GATED_WRITE_S and room_s == pytest.approx(room)
    _, (_, slow) = restart_switch(built, 38.0, 2, False, 3.0, 2.5)  # the next leg's 6 m/s, not the vehicle's 3
    assert slow == pytest.approx(restart_room_s(6.0, 2.5))


def _report(vehicle: np.ndarray, speed: np.ndarray, planned: np.ndarray, t: np.ndarray) -> FlightReport:
    report = FlightReport(duration_s=float(t[-1]), closed_loop=True, times_s=list(t),
                          xy_m=[tuple(p) for p in vehicle], speed_mps=list(speed),
                          planned_xy_m=[tuple(p) for p in planned])
    report.switches.append((10.0, 10.0))
    return report


def test_the_figures_where_the_plan_flies_after_a_switch() -> None:
    """The plan flies east at 10 m/s from t = 0 to 60 s, then hovers; after the switch at t = 10 s the
    vehicle slows to 2 m/s for a second at t = 30 s and flies north-east (45 degrees off) for 2 s at
    t = 40 s; in the hover it stops (not counted: the plan does not fly there)."""
    t = np.arange(0.0, 80.0, 0.1)
    planned = np.stack([10.0 * np.minimum(t, 60.0), np.zeros_like(t)], axis=1)
    speed = np.where(t <= 60.0, 10.0, 0.0)
    speed[(t >= 30.0) & (t < 31.0)] = 2.0
    vehicle = planned.copy()
    north = (t >= 40.0) & (t < 42.0)
    vehicle[:, 1] = np.cumsum(np.where(north, 1.0, 0.0))  # 10 m/s north as well: 45 degrees off
    figures = _report(vehicle, speed, planned, t).summary()
    assert figures["speed_min_where_plan_flies_mps"] == pytest.approx(2.0)
    assert figures["heading_off_max_where_plan_flies_deg"] == pytest.approx(45.0, abs=1.0)
    straight = _report(planned, np.where(t <= 60.0, 10.0, 0.0), planned, t).summary()
    assert straight["speed_min_where_plan_flies_mps"] == pytest.approx(10.0)
    assert straight["heading_off_max_where_plan_flies_deg"] == pytest.approx(0.0, abs=1e-6)
    hover = np.zeros_like(planned)
    held = _report(hover, np.zeros_like(t), hover, t).summary()
    assert math.isnan(held["speed_min_where_plan_flies_mps"]) and math.isnan(held["heading_off_max_where_plan_flies_deg"])
