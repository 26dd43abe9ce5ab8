"""Issue 10 items 10-14 and the scripted autopilot faults of the bounded fuzz suite.

Against MAVSDK's autopilot behind a relay with scripted faults (a blackout, a dropped final ACK, a
delayed request), and the ArduPilot-style responder with scripted faults (a NACK in every
phase, a late clear ACK, float read-back, a download server that gives up). Every case asserts a
named outcome, no false success, and what the vehicle holds afterwards.
"""
from __future__ import annotations

import math
import re
import threading
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from mavlink_peers import ArduPilotStyleResponder, LossyUdpRelay, MavsdkAutopilot, same_items, zigzag_mission
from uav_cell_planner.mavlink.mission import MissionItem
from uav_cell_planner.mavlink.upload import (Phase, UploadStatus, VehicleMission, check_url, compare_items,
                                             upload_mission)

pytestmark = pytest.mark.timeout(60)

MISSION_ACK_ID = mavlink.MAVLINK_MSG_ID_MISSION_ACK
MISSION_REQUEST_INT_ID = mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_INT


@pytest.fixture(scope="module")
def m19():
    """19 items: home, waypoints, speeds (small, so the responder's 0.25 s re-requests stay cheap)."""
    return zigzag_mission(19)


@pytest.fixture(scope="module")
def m101():
    return zigzag_mission(101)


@pytest.fixture(scope="module")
def mavsdk():
    peer = MavsdkAutopilot("udp")
    yield peer
    peer.stop()


def Vehicle(**faults) -> ArduPilotStyleResponder:  # noqa: N802 - a peer factory
    """The ArduPilot-style responder with scripted ``faults``, heartbeating at 10 Hz (less waiting)."""
    return ArduPilotStyleResponder(heartbeat_hz=10.0, **faults)


def _old_mission(n: int) -> list[MissionItem]:
    """A different mission the vehicle holds before the upload."""
    return [MissionItem(seq=i, frame=3, command=16, current=0, autocontinue=1, param1=0, param2=0, param3=0,
                        param4=0, x=-353000000 + i, y=1491000000, z=50.0) for i in range(n)]


# ----- item 10: a failed upload leaves an explicitly cleared vehicle, said from a read-back -----------

def test_failed_upload_leaves_no_mix_of_old_and_new_items(m19):
    """ArduPilot writes items as they arrive: a NACK at item 5 left new 0-4 + old 5-9 (MAVSDK kept
    1-65 item prefixes the same way). Now the vehicle is cleared and the result says so."""
    vehicle = Vehicle(store_in_place=True, initial=_old_mission(10), nack_at_seq=5,
                                      nack_result=mavlink.MAV_MISSION_INVALID_PARAM1)
    try:
        result = upload_mission(vehicle.url, m19.items, timeout_s=0.5)
        assert result.status is UploadStatus.ERROR_ACK and result.mav_result == "MAV_MISSION_INVALID_PARAM1"
        assert vehicle.stored == []
        assert result.vehicle_holds is VehicleMission.EMPTY and result.vehicle_items == 0
        assert "cleared" in result.message and result.phase is Phase.ITEMS
        assert result.to_dict()["vehicle_holds"] == "EMPTY"
    finally:
        vehicle.close()


def test_upload_cut_off_mid_transfer_leaves_mavsdk_empty(m101, mavsdk):
    """A 2.8 s blackout after 30 items: MAVSDK gives up and keeps the 30-item prefix ~2.5 s later;
    the cleanup clears it again once the link is back and reads back that nothing is left."""
    relay = LossyUdpRelay(mavsdk.port, drop=0.0)
    cut = threading.Event()

    def observe(direction, fields):
        if direction == "sent" and fields["mavpackettype"] == "MISSION_ITEM_INT" and fields["seq"] == 30 \
                and not cut.is_set():
            cut.set()
            relay.blackout(2.8)

    try:
        result = upload_mission(relay.url, m101.items, timeout_s=0.8, retries=0, on_message=observe)
        assert cut.is_set() and result.status is UploadStatus.TIMEOUT, result
        assert result.vehicle_holds is VehicleMission.EMPTY, result.message
        time.sleep(1.0)
        assert mavsdk.holds() == []  # before: the prefix stayed
    finally:
        relay.close()


# ----- item 11: a lost final ACK is read back, not answered with a second upload ----------------------

def test_lost_final_ack_reads_back_instead_of_uploading_again(m19):
    """The vehicle holds the whole mission, its ACCEPTED is lost; the second upload would stall at 15."""
    vehicle = Vehicle(drop_final_acks=1, stall_at_seq=15, stall_uploads={2})
    try:
        result = upload_mission(vehicle.url, m19.items, timeout_s=0.5)
        assert result.status is UploadStatus.SUCCESS, result
        assert vehicle.counts_received == 1 and same_items(vehicle.received, m19.items)
        assert "read back" in result.message and result.vehicle_holds is VehicleMission.OURS
    finally:
        vehicle.close()


def test_lost_final_ack_from_mavsdk_means_one_upload(m101, mavsdk):
    """The relay drops MAVSDK's ACCEPTED of the upload (the 2nd MISSION_ACK; the 1st answers the clear)."""
    relay = LossyUdpRelay(mavsdk.port, drop=0.0,
                          hook=lambda way, mid, n: math.inf if (way, mid, n) == ("down", MISSION_ACK_ID, 2) else None)
    try:
        mark = mavsdk.mark()
        result = upload_mission(relay.url, m101.items, timeout_s=0.5)
        assert result.status is UploadStatus.SUCCESS, result
        time.sleep(0.3)
        assert [e["result"] for e in mavsdk.missions()[len(mavsdk.missions()) - 1:]] == ["SUCCESS"]
        assert sum(e["event"] == "mission" for e in mavsdk.events[mark:]) == 1  # before: uploaded again
        assert same_items(mavsdk.holds(), m101.items)
    finally:
        relay.close()


# ----- item 12: reordering -----------------------------------------------------------------------------

def test_late_duplicate_request_rewinding_mavsdk_is_followed(mavsdk):
    """Our 10th read-back request arrives 0.3 s late, after our re-request: MAVSDK's download server
    rewinds to item 10 and ignores every request past it. Before: TIMEOUT on read-back."""
    from test_mavlink_upload import big_mission

    items = big_mission(500).items
    relay = LossyUdpRelay(mavsdk.port, drop=0.0,
                          hook=lambda way, mid, n: 0.3 if (way, mid, n) == ("up", MISSION_REQUEST_INT_ID, 10) else None)
    try:
        result = upload_mission(relay.url, items, item_timeout_s=0.1)
        assert result.status is UploadStatus.SUCCESS, result
        assert same_items(mavsdk.holds(), items)
    finally:
        relay.close()


def test_download_server_that_gave_up_gets_a_new_request_list(m19):
    """The first read-back stops answering at item 7; before, the tool never re-sent REQUEST_LIST."""
    vehicle = Vehicle(readback_stall_at=7)
    try:
        result = upload_mission(vehicle.url, m19.items, timeout_s=0.5, item_timeout_s=0.05, retries=3)
        assert result.status is UploadStatus.SUCCESS, result
        assert vehicle.request_lists == 2
    finally:
        vehicle.close()


def test_delayed_accepted_of_the_clear_is_not_a_protocol_error(m19):
    """The first clear's ACCEPTED arrives during the item transfer (the re-sent clear was acknowledged)."""
    vehicle = Vehicle(late_clear_ack_at_item=5)
    try:
        result = upload_mission(vehicle.url, m19.items, timeout_s=0.3)
        assert result.status is UploadStatus.SUCCESS, result  # before: PROTOCOL_ERROR
        assert same_items(vehicle.received, m19.items)
    finally:
        vehicle.close()


# ----- item 14: float read-back, MAVSDK-style URLs, wording -----------------------------------------

@pytest.mark.parametrize("readback", ["float", "legacy_only"])
def test_float_mission_item_read_back(m19, readback):
    """A vehicle without _INT on download (float MISSION_ITEM; or MISSION_REQUEST_INT NACKed
    MAV_MISSION_UNSUPPORTED): before, TIMEOUT."""
    vehicle = Vehicle(readback=readback)
    try:
        result = upload_mission(vehicle.url, m19.items, timeout_s=0.5)
        assert result.status is UploadStatus.SUCCESS, result
        assert all(abs(r.x - s.x) <= 40 for r, s in zip(result.readback[1:], m19.items[1:]))
    finally:
        vehicle.close()


def test_float_positions_compare_to_float32_precision(m19):
    items = list(m19.items)
    near = [MissionItem(**{**it.to_dict(), "x": it.x + 20}) if it.frame == 6 else it for it in items]
    far = [MissionItem(**{**it.to_dict(), "x": it.x + 200}) if it.frame == 6 else it for it in items]
    assert compare_items(items, near, float_xy=True) is None
    assert "x, y" in compare_items(items, near) and "x, y" in compare_items(items, far, float_xy=True)


@pytest.mark.parametrize("url, expected", [
    ("udp://127.0.0.1:14550", "udpin:127.0.0.1:14550"), ("udp://:14540", "udpin:0.0.0.0:14540"),
    ("udpout://10.0.0.2:14550", "udpout:10.0.0.2:14550"), ("tcp://127.0.0.1:5760", "tcp:127.0.0.1:5760"),
    ("tcpin://0.0.0.0:5760", "tcpin:0.0.0.0:5760"), ("udpout:127.0.0.1:14550", "udpout:127.0.0.1:14550")])
def test_mavsdk_style_urls_are_accepted(url, expected):
    assert check_url(url) == expected


@pytest.mark.parametrize("url", ["udp://127.0.0.1", "serial:///dev/ttyACM0", "udp://127.0.0.1:0", "http://x:1",
                                 "udp:////127.0.0.1:14550"])
def test_bad_mavsdk_style_urls_are_named(url):
    with pytest.raises(ValueError, match="URL") as err:
        check_url(url)
    assert url in str(err.value)


def test_cli_takes_a_mavsdk_udp_url_and_refuses_a_bad_one(tmp_path):
    """``--url udp://127.0.0.1:P`` failed with a name lookup of ``//127.0.0.1``; now it listens on P
    (MAVSDK's meaning) and the MAVSDK autopilot sending there gets the mission."""
    import json
    import subprocess
    import sys

    from uav_cell_planner.core import DEFAULT_MISSION, Scenario, random_layout
    from uav_cell_planner.scenario_file import save_scenario

    scenario = tmp_path / "s.yaml"
    save_scenario(Scenario(DEFAULT_MISSION, random_layout(1, 4, 100, DEFAULT_MISSION.area), {"seed": 1}), scenario)
    cli = [sys.executable, "-m", "uav_cell_planner.cli.mission", str(scenario), "--smoothing", "none", "--json"]
    peer = MavsdkAutopilot("udpout")
    try:
        mark = peer.mark()
        ok = subprocess.run([*cli, "--url", peer.url], capture_output=True, text=True, timeout=30)
        assert ok.returncode == 0, ok.stderr
        assert json.loads(ok.stdout)["upload"]["status"] == "SUCCESS" and peer.received_after(mark)
    finally:
        peer.stop()
    bad = subprocess.run([*cli, "--url", "udp://127.0.0.1"], capture_output=True, text=True, timeout=30)
    assert bad.returncode == 2 and "udp://127.0.0.1" in bad.stderr and "Traceback" not in bad.stderr


def test_silence_message_reads_right(m19):
    vehicle = Vehicle(stall_at_seq=5)
    try:
        result = upload_mission(vehicle.url, m19.items, timeout_s=0.3, retries=1)
        assert result.status is UploadStatus.TIMEOUT
        assert re.search(r"after 2 upload attempts: the vehicle stopped requesting items \(\d+ of 19 sent",
                         result.message), result.message
        assert "no the" not in result.message
    finally:
        vehicle.close()


# ----- a mission replaced in flight (main's partial_from) through this state machine ----------------

def test_partial_write_replaces_the_tail_and_is_not_cleaned_up(m19):
    """MISSION_WRITE_PARTIAL_LIST from seq 9, no clear; with a lost final ACK it verifies by read-back;
    a failing one (NACK mid-way) leaves the vehicle's mission alone (it may be flying it)."""
    tail = [MissionItem(**{**it.to_dict(), "z": 70.0}) if it.seq >= 9 and it.frame == 6 else it for it in m19.items]
    vehicle = Vehicle(drop_final_acks=2)
    try:
        assert upload_mission(vehicle.url, m19.items, timeout_s=0.3).ok
        result = upload_mission(vehicle.url, tail, timeout_s=0.3, clear_first=False, partial_from=9)
        assert result.status is UploadStatus.SUCCESS, result
        assert vehicle.partial_lists == 1 and same_items(vehicle.received, tail)
        assert vehicle.requests_sent[-1] >= 9 and "read back" in result.message
    finally:
        vehicle.close()
    vehicle = Vehicle(nack_at_seq=12, nack_result=mavlink.MAV_MISSION_INVALID_PARAM1)
    try:
        vehicle.nack_at_seq = None
        assert upload_mission(vehicle.url, m19.items, timeout_s=0.3).ok
        vehicle.nack_at_seq = 12
        result = upload_mission(vehicle.url, tail, timeout_s=0.3, clear_first=False, partial_from=9)
        assert result.status is UploadStatus.ERROR_ACK and result.vehicle_holds is VehicleMission.UNKNOWN
        assert len(vehicle.stored) == 19  # not cleared
    finally:
        vehicle.close()


# ----- the bounded fuzz suite: an error ACK in every phase -------------------------------------------

ERR, DENIED, NO_SPACE = mavlink.MAV_MISSION_ERROR, mavlink.MAV_MISSION_DENIED, mavlink.MAV_MISSION_NO_SPACE


@pytest.mark.parametrize("faults, outcome, holds", [
    (dict(nack_phase={"clear": DENIED}), UploadStatus.ERROR_ACK, None),
    (dict(nack_phase={"clear": ERR}), UploadStatus.TIMEOUT, None),           # noise: waited out, named
    (dict(nack_phase={"count_once": ERR}), UploadStatus.SUCCESS, VehicleMission.OURS),  # transient: again
    (dict(nack_phase={"count_once": NO_SPACE}), UploadStatus.ERROR_ACK, VehicleMission.EMPTY),
    (dict(nack_at_seq=9, nack_result=ERR), UploadStatus.ERROR_ACK, VehicleMission.EMPTY),
    (dict(nack_at_seq=9, nack_result=mavlink.MAV_MISSION_OPERATION_CANCELLED), UploadStatus.ERROR_ACK,
     VehicleMission.EMPTY),
    (dict(nack_phase={"request_list": DENIED}), UploadStatus.ERROR_ACK, VehicleMission.UNKNOWN),
    (dict(nack_phase={"readback_item": ERR}), UploadStatus.ERROR_ACK, VehicleMission.EMPTY),
    (dict(duplicate=True, shuffle=True, drop_final_acks=1), UploadStatus.SUCCESS, VehicleMission.OURS),
])
def test_error_ack_in_every_phase_is_named(m19, faults, outcome, holds):
    vehicle = Vehicle(**faults)
    began = time.monotonic()
    try:
        result = upload_mission(vehicle.url, m19.items, timeout_s=0.2, item_timeout_s=0.05, retries=2)
        assert result.status is outcome, result
        assert result.message and (holds is None or result.vehicle_holds is holds), result
        if result.status is UploadStatus.ERROR_ACK:
            assert result.mav_result and result.mav_result in result.message
        if result.ok:
            assert same_items(vehicle.received, m19.items)
        elif result.vehicle_holds is VehicleMission.EMPTY:
            assert vehicle.stored == []
        assert time.monotonic() - began < 8.0
    finally:
        vehicle.close()


def test_mixed_link_faults_never_give_a_false_success(m101, mavsdk):
    """35 % loss, 5 % reordered by up to 0.3 s, 5 % duplicated, a 6 s budget: a named failure (and
    what MAVSDK holds, said right) or a true success. The lossy figures are benchmarks/bench_mavlink_lossy.py.
    (The cleanup waits 3 s after our last item before it clears, so no prefix can come after the result.)"""
    relay = LossyUdpRelay(mavsdk.port, seed=2, drop=0.35, delay=0.05, duplicate=0.05)
    try:
        result = upload_mission(relay.url, m101.items, heartbeat_timeout_s=8.0, budget_s=6.0)
        assert result.status in set(UploadStatus) and result.message
        if not result.ok:
            time.sleep(2.6)  # a late prefix (MAVSDK ends a receive 2.5 s after its last item) would show by now
        held = mavsdk.holds()
        if result.ok:
            assert same_items(held, m101.items), "reported success, vehicle differs"
        elif result.vehicle_holds is VehicleMission.EMPTY:
            assert held == [], result.message
        else:
            assert result.vehicle_holds in (VehicleMission.UNKNOWN, VehicleMission.OTHER), result
    finally:
        relay.close()
