"""VehicleSession, the one sequence of the CLI and the node (link -> limits -> build -> upload -> fly ->
rest), against real, independent MAVLink peers on 127.0.0.1 (no mocks): MAVSDK's MissionRawServer
(:class:`mavlink_peers.MavsdkAutopilot`) and the ArduPilot-style pymavlink vehicle
(:class:`mavlink_peers.ArduPilotStyleResponder`), which reports its waypoint limits and a ready
vehicle and refuses to leave its mode (flights stop there: no SITL here)."""
from __future__ import annotations

import threading

import pytest
from pymavlink.dialects.v20 import common as mavlink

from mavlink_peers import COPTER_PARAMS as COPTER
from mavlink_peers import ArduPilotStyleResponder, MavsdkAutopilot, free_port, ready_copter, same_items
from uav_cell_planner.core import DEFAULT_MISSION, Planner, random_layout
from uav_cell_planner.mavlink.build import BuildOptions
from uav_cell_planner.mavlink.flight import FlightError
from uav_cell_planner.mavlink.flyable import FlyableMission, MissionRefused
from uav_cell_planner.mavlink.geodesy import DEFAULT_ORIGIN
from uav_cell_planner.mavlink.link import LinkError
from uav_cell_planner.mavlink.mission import BuiltMission
from uav_cell_planner.mavlink.results import UploadStatus, VehicleMission
from uav_cell_planner.mavlink.session import UploadReport, VehicleSession, is_rest

pytestmark = pytest.mark.timeout(60)

FAST = {"timeout_s": 0.3, "item_timeout_s": 0.1, "retries": 2}


@pytest.fixture(scope="module")
def plan():
    return Planner(DEFAULT_MISSION, random_layout(1, 4, 40, DEFAULT_MISSION.area)).plan("pf", smoothing="bezier")


def test_limits_build_upload_verified_and_read_back(plan):
    peer = ready_copter()
    try:
        lines: list[str] = []
        with VehicleSession(peer.url, upload_options=FAST, log=lines.append) as session:
            limits = session.limits()
            assert session.limits() is limits  # read once per session
            assert (limits.speed_mps, limits.accel_mps2, limits.wp_radius_m) == (20.0, 2.5, 2.0)
            assert sorted(peer.param_requests) == sorted(COPTER) and "ArduPilot parameters" in lines[0]
            mission = session.build(plan, BuildOptions(kind="vehicle", spare_factor=2))
            assert isinstance(mission, FlyableMission) and not is_rest(mission)
            assert len(mission.items) % 2 == 0  # padded for a rest written over its tail
            report = session.upload(mission, label=7)
            assert isinstance(report, UploadReport) and report.label == 7
            assert report.result.ok and report.verified and report.reached and not report.swapped, report.result
            assert report.result.vehicle_holds is VehicleMission.OURS
        assert same_items(peer.received, mission.items)  # what the vehicle took is the mission built
        assert peer.counts_received == 1 and peer.request_lists == 1  # cleared, written, read back once
    finally:
        peer.close()


def test_point_mass_mission_on_mavsdk_and_no_autopilot(plan):
    """Point mass: no limits read, uploaded to MAVSDK, verified but not flyable; no autopilot: not reached."""
    peer = MavsdkAutopilot("udp")
    try:
        with VehicleSession(peer.url) as session:
            mission = session.build(plan, BuildOptions(kind="point_mass", origin=DEFAULT_ORIGIN))
            assert isinstance(mission, BuiltMission)
            mark = peer.mark()
            report = session.upload(mission)
            assert report.result.ok and report.reached and not report.verified  # verified, but not vehicle-timed
            assert same_items(peer.received_after(mark), mission.items)
    finally:
        peer.stop()
    with VehicleSession(f"udpout:127.0.0.1:{free_port()}", heartbeat_timeout_s=0.5) as session:
        with pytest.raises(LinkError, match="no autopilot heartbeat"):
            session.limits()
        report = session.upload(mission)
        assert report.result.status is UploadStatus.NO_HEARTBEAT and not report.reached


def test_a_mission_too_fast_is_refused_before_anything_is_sent(plan):
    peer = ArduPilotStyleResponder(heartbeat_hz=10.0, params=COPTER | {"WPNAV_SPEED": 1000.0})
    try:
        with VehicleSession(peer.url) as session:
            with pytest.raises(MissionRefused, match="WPNAV_SPEED"):
                session.build(plan, BuildOptions(kind="vehicle"))
        assert peer.counts_received == 0 and not peer.stored
    finally:
        peer.close()


def test_fly_prepares_verifies_and_ends_safely_when_the_vehicle_refuses(plan):
    """fly: ready (fix, pre-arm, position) -> the mission read back -> GUIDED refused: MODE_DENIED; the
    vehicle was never armed, so nothing more is commanded; the session is free again."""
    peer = ready_copter()
    try:
        with VehicleSession(peer.url, upload_options=FAST) as session:
            mission = session.build(plan, BuildOptions(kind="vehicle"))
            assert session.upload(mission).verified
            assert not session.stop()  # no flight: nothing commanded
            lines: list[str] = []
            with pytest.raises(FlightError, match="MODE_DENIED") as err:
                session.fly(mission, DEFAULT_ORIGIN, plan.mission.v_max, log=lines.append)
            assert err.value.reason == "MODE_DENIED"
            assert "mission on the vehicle verified" in " ".join(lines)
            assert not session.flying and session.flight_clock() is None and session.flying_mission() is None
        assert peer.request_lists == 2  # the upload's read-back, then the flight's own
        modes = [p[1] for c, p in peer.commands if c == mavlink.MAV_CMD_DO_SET_MODE]
        assert modes == [4.0]  # GUIDED once; no LOITER for a vehicle that never armed
    finally:
        peer.close()


def test_submit_runs_on_the_uploader_thread_and_a_newer_job_cancels(plan):
    peer = ready_copter(request_timeout_s=0.05)
    reports: dict[int, UploadReport] = {}
    threads: set[str] = set()
    done = threading.Event()

    def callback(job_id: int, report: UploadReport) -> None:
        reports[job_id] = report
        threads.add(threading.current_thread().name)
        if len(reports) == 2:
            done.set()

    try:
        with VehicleSession(peer.url, upload_options=FAST) as session:
            mission = session.build(plan, BuildOptions(kind="vehicle"))
            first = session.submit(mission, callback, label=1)
            second = session.submit(mission, callback, label=2)
            assert done.wait(20.0), reports
            assert reports[first].result.status is UploadStatus.CANCELLED and not reports[first].verified
            assert reports[second].verified and reports[second].label == 2
            assert threads == {"mission-uploader"}
    finally:
        peer.close()
    assert same_items(peer.received, mission.items)


def test_a_rest_is_written_in_place_only_where_it_changed(plan):
    """A vehicle-timed rest (continue_mission) is written with MISSION_WRITE_PARTIAL_LIST, no clear, and
    verified whole; with no flight running it is not swapped in anywhere."""
    from uav_cell_planner.mavlink.build import reference_of
    from uav_cell_planner.mavlink.flyable import continue_mission

    peer = ready_copter(store_in_place=True)
    try:
        with VehicleSession(peer.url, upload_options=FAST) as session:
            flying = session.build(plan, BuildOptions(kind="vehicle", spare_factor=2))
            assert session.upload(flying).verified
            step = 12
            xy, v = plan.state_at(step * plan.mission.delta)
            other = Planner(plan.mission, random_layout(seed=9, n_mbs=4, n_ues=100))
            remainder = other.plan_remainder("pf", from_step=step, from_cell=plan.cell_at(step), start_xy=xy,
                                             start_velocity=v)
            rest = continue_mission(flying, reference_of(remainder), DEFAULT_ORIGIN,
                                    keep_until_s=remainder.start_time_s, smooth=True)
            assert is_rest(rest)
            clears = sum(1 for _, kind in peer.heard if kind == "MISSION_CLEAR_ALL")
            report = session.upload(rest)
            assert report.verified and not report.swapped, report.result
        assert peer.partial_lists == 1 and peer.counts_received == 1
        assert sum(1 for _, kind in peer.heard if kind == "MISSION_CLEAR_ALL") == clears  # no clear
        assert [it.seq for it in peer.received] == list(range(len(rest.items)))
    finally:
        peer.close()


def test_options_the_session_decides_are_refused():
    with pytest.raises(ValueError, match="clear_first"):
        VehicleSession("udpout:127.0.0.1:14550", upload_options={"clear_first": False})
    with pytest.raises(ValueError, match="retries"):
        VehicleSession("udpout:127.0.0.1:14550", upload_options={"retries": -1})
    with pytest.raises(ValueError, match="URL"):
        VehicleSession("serial0")
    with pytest.raises(ValueError, match="mission kind"):
        BuildOptions(kind="rocket")

