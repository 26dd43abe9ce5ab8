"""Flights on PX4 SITL (v1.15.2, SIH quadrotor) through ``uav-cell-mission`` and the vehicle
session: the paper scenario on schedule with the closed loop, the vehicle-timed mission started by
a second client (a ground station), a plan faster than the vehicle refused before anything is
uploaded, and a mission PX4 rejects never leaving it without the one it had. Each test starts its
own PX4 (px4_support.py) at a 10x speed-up and times flights by the vehicle's clock; skipped where
PX4 SITL is absent."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from flight_observer import fly_observed
from px4_support import FAST_PARAMS, PX4_HOME, px4_or_skip, running_px4
from uav_cell_planner.core import DEFAULT_MISSION, Planner, random_layout
from uav_cell_planner.mavlink.build import BuildOptions
from uav_cell_planner.mavlink.flight import FlightOptions, prepare_flight
from uav_cell_planner.mavlink.flyable import FlyableMission, MissionRefused
from uav_cell_planner.mavlink.geodesy import GeoOrigin
from uav_cell_planner.mavlink.link import VehicleLink
from uav_cell_planner.mavlink.mission import MAV_CMD_NAV_SPLINE_WAYPOINT
from uav_cell_planner.mavlink.results import UploadStatus
from uav_cell_planner.mavlink.session import VehicleSession
from uav_cell_planner.mavlink.upload import run_transfer

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(600)]

MISSION_CLI = [sys.executable, "-m", "uav_cell_planner.cli.mission"]
SCENARIO = ["--random-layout", "--seed", "1", "--mbs", "4", "--ues", "100"]
ORIGIN_ARGS = ["--origin-lat", str(PX4_HOME[0]), "--origin-lon", str(PX4_HOME[1]), "--origin-alt", str(PX4_HOME[2])]
ORIGIN = GeoOrigin(*PX4_HOME)


@pytest.fixture(autouse=True)
def _need_px4() -> None:
    px4_or_skip()


def cli(url: str, *extra: str, duration: float = 240, timeout: float = 500) -> tuple[int, dict | None, str]:
    """``uav-cell-mission --json`` on the paper layout against ``url``: (exit code, JSON document, stderr)."""
    out = subprocess.run([*MISSION_CLI, *SCENARIO, *ORIGIN_ARGS, "--duration", str(duration), "--url", url, "--json",
                          *extra], capture_output=True, text=True, timeout=timeout,
                         env=dict(os.environ, PYTHONUNBUFFERED="1"))
    doc = json.loads(out.stdout) if out.stdout.strip() else None
    return out.returncode, doc, out.stderr


def paper_plan(duration_s: float = 240.0):
    layout = random_layout(1, 4, 100, DEFAULT_MISSION.area)
    return Planner(replace(DEFAULT_MISSION, duration=duration_s), layout).plan("pf")


def mission_items(url: str) -> int:
    """How many mission items the vehicle holds, asked by a client of its own (the download ended with a MISSION_ACK)."""
    link = mavutil.mavlink_connection(url, source_system=254, source_component=190, dialect="common")
    try:
        link.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        assert link.wait_heartbeat(timeout=20) is not None, f"no heartbeat on {url}"
        for _ in range(5):
            link.mav.mission_request_list_send(link.target_system, link.target_component)
            msg = link.recv_match(type="MISSION_COUNT", blocking=True, timeout=1.0)
            if msg is not None:
                link.mav.mission_ack_send(link.target_system, link.target_component, mavlink.MAV_MISSION_ACCEPTED)
                return int(msg.count)
        raise AssertionError("the vehicle did not answer MISSION_REQUEST_LIST")
    finally:
        link.close()


def test_paper_scenario_flies_on_schedule_with_the_closed_loop(tmp_path: Path) -> None:
    """T = 240 s, straight legs with PX4 acceptance radii, speed commands; the plan's hover is a hold
    of the mission (the vehicle hovers there by itself, through a telemetry outage too), not a pause."""
    with running_px4(tmp_path, FAST_PARAMS) as px4:
        rc, doc, err = cli(px4.url, "--fly")
    assert rc == 0, err
    flight = doc["flight"]
    assert doc["upload"]["status"] == "SUCCESS" and doc["limits"]["source"] == "PX4 parameters", doc
    assert abs(flight["arrival_error_pct"]) <= 2.0, flight
    assert flight["error_median_m"] <= 10.0 and flight["error_max_m"] <= 30.0, flight
    assert flight["goal_miss_m"] < 5.0 and flight["speed_commands"] > 0, flight
    assert flight["pauses"] == 0, flight  # the plan hovers at t ~ 85-120 s: a hold of the mission
    print(f"\nPX4 paper flight: upload {doc['upload']['total_s']:.2f} s, {json.dumps(flight)}")


def test_vehicle_timed_mission_started_by_a_second_client(tmp_path: Path) -> None:
    """The mission with its own holds and speed items (``--vehicle-timing``), uploaded and verified by
    the session, flown to the run-up point by it, then started by MAV_CMD_MISSION_START from a
    ground station on PX4's other link: it reaches L_f within 5 % of T with no command of ours."""
    plan = paper_plan()
    with running_px4(tmp_path, FAST_PARAMS) as px4, VehicleSession(px4.url) as session:
        mission = session.build(plan, BuildOptions(kind="vehicle", origin=ORIGIN, holds=True))
        assert isinstance(mission, FlyableMission) and not mission.built.home_item
        report = session.upload(mission)
        assert report.verified, report.result
        prepare_flight(session.link, mission, ORIGIN, FlightOptions())
        with VehicleLink(px4.second_url) as station:
            station.wait_heartbeat(20.0)
            assert station.command_long(mavlink.MAV_CMD_MISSION_START, (0, 0)) == mavlink.MAV_RESULT_ACCEPTED
            arrival_s, miss_m = fly_observed(session.link, mission, ORIGIN, 2.5 * mission.duration_s)
    error_pct = 100.0 * (arrival_s - mission.duration_s) / mission.duration_s
    print(f"\nPX4 vehicle-timed, started by a second client: arrival {arrival_s:.1f} s ({error_pct:+.2f} %), "
          f"{miss_m:.1f} m off L_f; upload {report.result.total_s:.2f} s")
    assert abs(error_pct) <= 5.0, (arrival_s, miss_m)
    assert miss_m < 5.0


def test_plan_too_fast_for_the_vehicle_is_refused_before_upload(tmp_path: Path) -> None:
    """Default MPC_XY_VEL_MAX 12 m/s against the paper plan's 17.7 m/s (T = 80 s, the raw diagonal)."""
    with running_px4(tmp_path) as px4:
        rc, doc, err = cli(px4.url, "--fly", "--smoothing", "none", duration=80, timeout=120)
        assert rc == 3, err
        assert "MPC_XY_VEL_MAX" in err and "12.00 m/s" in err and "Traceback" not in err, err
        assert mission_items(px4.second_url) == 0  # no home item on PX4: nothing at all


def test_a_mission_px4_rejects_never_leaves_it_without_the_one_it_had(tmp_path: Path) -> None:
    """A good mission verified; then spline legs: refused by name by the session before anything is
    sent; and sent anyway (past the session's check): PX4 answers MAV_MISSION_UNSUPPORTED and, as
    nothing was cleared first nor after, the good mission is still on the vehicle."""
    plan = paper_plan()
    with running_px4(tmp_path, FAST_PARAMS) as px4, VehicleSession(px4.url) as session:
        good = session.build(plan, BuildOptions(kind="vehicle", origin=ORIGIN))
        assert session.upload(good).verified
        with pytest.raises(MissionRefused, match="PX4 rejects MAV_CMD_NAV_SPLINE_WAYPOINT") as refused:
            session.build(plan, BuildOptions(kind="vehicle", origin=ORIGIN, legs="spline"))
        assert refused.value.limit == "mission items"
        splines = [replace(it, command=MAV_CMD_NAV_SPLINE_WAYPOINT, param2=0.0) if it.command == 16 and it.seq > 2
                   else it for it in good.items]
        forced = session.upload(replace(good.built, items=tuple(splines)))
        assert forced.result.status is UploadStatus.ERROR_ACK, forced.result
        assert "UNSUPPORTED" in forced.result.message, forced.result
        kept = run_transfer(session.link, good.items, home_item=False, verify_only=True)
        assert kept.status is UploadStatus.SUCCESS, kept  # the good mission, item for item
