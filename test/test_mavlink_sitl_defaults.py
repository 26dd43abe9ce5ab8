"""The default upload flies on time when a ground station starts it (ArduCopter SITL, 10x).

``uav-cell-mission CASE --url URL`` with no mission option uploads, for a vehicle that reports its
waypoint limits, the vehicle-timed mission with its holds and speed items: the one a ground
station's "Start Mission" (MAV_CMD_MISSION_START) flies on schedule. Skipped where the SITL is absent.
"""
from __future__ import annotations

from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from flight_observer import fly_observed
from sitl_support import running_sitl, sitl_or_skip
from test_mavlink_sitl import fly
from test_mavlink_sitl_outage import serial1
from uav_cell_planner.core import DEFAULT_MISSION, Planner, random_layout
from uav_cell_planner.mavlink.build import BuildOptions
from uav_cell_planner.mavlink.flight import FlightOptions, prepare_flight
from uav_cell_planner.mavlink.flyable import FlyableMission
from uav_cell_planner.mavlink.geodesy import DEFAULT_ORIGIN
from uav_cell_planner.mavlink.link import VehicleLink
from uav_cell_planner.mavlink.session import VehicleSession

pytestmark = pytest.mark.sitl


def test_the_default_upload_is_the_vehicle_timed_mission_a_ground_station_starts_on_time(tmp_path: Path) -> None:
    sitl_or_skip()
    duration = 240.0
    plan = Planner(DEFAULT_MISSION.replace(duration=duration), random_layout(1, 4, 100, DEFAULT_MISSION.area)).plan("pf")
    with running_sitl(tmp_path) as url:
        rc, doc, err = fly(url, duration=duration, timeout=120)  # no --fly, no --mission: the defaults
        assert rc == 0, err
        assert doc["upload"]["status"] == "SUCCESS" and doc["limits"]["source"] == "ArduPilot parameters", doc
        with VehicleSession(url) as session:
            mission = session.build(plan, BuildOptions(kind="auto", origin=DEFAULT_ORIGIN, holds=True))
            assert isinstance(mission, FlyableMission) and len(mission.items) == doc["items"]
            # The vehicle holds exactly this mission (read back), else prepare_flight refuses to fly it.
            prepare_flight(session.link, mission, DEFAULT_ORIGIN, FlightOptions())
            with VehicleLink(serial1(url)) as station:  # a pilot's ground station: "Start Mission"
                station.wait_heartbeat(20.0)
                assert station.command_long(mavlink.MAV_CMD_MISSION_START, (0, 0)) == mavlink.MAV_RESULT_ACCEPTED
                arrival_s, miss_m = fly_observed(session.link, mission, DEFAULT_ORIGIN, 2.5 * duration)
    error_pct = 100.0 * (arrival_s - duration) / duration
    print(f"\nArduCopter default upload started by a second client: arrival {arrival_s:.1f} s ({error_pct:+.2f} %), "
          f"{miss_m:.1f} m off L_f")
    assert abs(error_pct) <= 5.0, (arrival_s, miss_m)
    assert miss_m < 5.0
