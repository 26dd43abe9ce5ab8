"""Mission upload against real peers on 127.0.0.1: MAVSDK's autopilot (independent C++ implementation)
and an ArduPilot-style pymavlink responder; faults: packet loss, no autopilot, error ACKs, bad read-back."""
from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from mavlink_peers import ArduPilotStyleResponder, LossyUdpRelay, MavsdkAutopilot, free_port, same_items
from uav_cell_planner.core import Mission, Planner, Trajectory, random_layout
from uav_cell_planner.mavlink.geodesy import DEFAULT_ORIGIN
from uav_cell_planner.mavlink.mission import (MAV_CMD_DO_CHANGE_SPEED, MAV_CMD_NAV_WAYPOINT, MissionItem,
                                              build_mission, mission_from_plan)
from uav_cell_planner.mavlink.upload import (MissionTransfer, MissionUploader, Phase, UploadStatus, check_url,
                                             compare_items, open_link, upload_mission)

pytestmark = pytest.mark.timeout(60)

FAILURES = set(UploadStatus) - {UploadStatus.SUCCESS}


@pytest.fixture(scope="module")
def planner() -> Planner:
    m = Mission()
    return Planner(m, random_layout(1, 4, 100, m.area))


@pytest.fixture(scope="module")
def paper(planner):
    """The paper scenario's mission (Bezier-smoothed, 0.5 m tolerance)."""
    return mission_from_plan(planner.plan("pf"), DEFAULT_ORIGIN)


@pytest.fixture(scope="module")
def raw(planner):
    """The raw DP mission: short (19 items), with a hover."""
    return mission_from_plan(planner.plan("pf", smoothing="none"), DEFAULT_ORIGIN)


@pytest.fixture(scope="module")
def mavsdk_udp():
    peer = MavsdkAutopilot("udp")
    yield peer
    peer.stop()


def big_mission(n_items: int = 500):
    """A zig-zag whose every leg changes speed: home + W waypoints + (W - 1) speed changes = 2 W items."""
    w = n_items // 2
    k = np.arange(w)
    xy = np.column_stack([20.0 * k, 15.0 * (k % 2)])
    t = np.concatenate([[0.0], np.cumsum(np.where(k[1:] % 2, 2.0, 3.0))])
    built = build_mission(Trajectory(t, xy, np.zeros_like(xy)), DEFAULT_ORIGIN, 60.0, tolerance_m=0.0)
    assert len(built.items) == n_items
    return built


def _speeds_and_holds(items):
    return ([it.param2 for it in items if it.command == MAV_CMD_DO_CHANGE_SPEED],
            [it.param1 for it in items[1:] if it.command == MAV_CMD_NAV_WAYPOINT])  # item 0: home


@pytest.mark.parametrize("proto", ["udp", "tcp"])
def test_paper_mission_reaches_mavsdk_as_planned(proto, paper, mavsdk_udp):
    peer = mavsdk_udp if proto == "udp" else MavsdkAutopilot("tcp")
    try:
        mark = peer.mark()
        result = upload_mission(peer.url, paper.items)
        assert result.status is UploadStatus.SUCCESS, result
        assert result.target == (1, 1) and result.upload_s < 2.0 and result.readback_s < 2.0
        got = peer.received_after(mark)
        assert got is not None and same_items(got, paper.items)  # x, y to the 1e-7 degree, all fields
        speeds, holds = _speeds_and_holds(got)
        np.testing.assert_array_equal(speeds, _speeds_and_holds(paper.items)[0])
        assert np.unique(np.float32(paper.leg_speed_mps)).tolist() == sorted(set(speeds))
        assert holds == [float(np.float32(h)) for h in paper.hold_s]
        assert peer.wait_for(lambda e: e["event"] == "clear_all", 1.0, after=mark)  # cleared first
    finally:
        if proto == "tcp":
            peer.stop()


def test_500_item_mission(mavsdk_udp):
    built = big_mission(500)
    mark = mavsdk_udp.mark()
    result = upload_mission(mavsdk_udp.url, built.items)
    assert result.status is UploadStatus.SUCCESS, result
    assert result.item_count == 500 and len(result.readback) == 500
    assert same_items(mavsdk_udp.received_after(mark), built.items)


def test_hover_hold_reaches_mavsdk(raw, mavsdk_udp):
    mark = mavsdk_udp.mark()
    assert upload_mission(mavsdk_udp.url, raw.items).ok
    holds = _speeds_and_holds(mavsdk_udp.received_after(mark))[1]
    assert max(holds) == pytest.approx(raw.hold_s.max()) and raw.hold_s.max() >= 8.0


def test_lossy_link_never_reports_a_false_success(raw, mavsdk_udp):
    """20 % of the datagrams dropped each way (seeded): success only if MAVSDK really holds our mission."""
    outcomes = []
    for seed in (0, 3):
        relay = LossyUdpRelay(mavsdk_udp.port, drop=0.2, seed=seed)
        try:
            mark = mavsdk_udp.mark()
            # Our silence timeout stays above MAVSDK's 0.5 s re-request period; 0.1 s read-back on loopback.
            result = upload_mission(relay.url, raw.items, timeout_s=0.8, item_timeout_s=0.1,
                                    heartbeat_timeout_s=6.0)
            assert relay.counts["up_dropped"] > 0 and relay.counts["down_dropped"] > 0
            assert result.status in set(UploadStatus)
            if result.ok:
                assert same_items(mavsdk_udp.received_after(mark), raw.items), "reported success, vehicle differs"
            else:
                assert result.status in FAILURES and result.message
            outcomes.append(result.status)
        finally:
            relay.close()
    assert UploadStatus.SUCCESS in outcomes  # the retries do recover from loss


def test_lossy_link_with_legacy_requests(raw):
    """The same loss against the ArduPilot-style vehicle (legacy MISSION_REQUEST, its own re-requests)."""
    outcomes = []
    for seed in (0, 1):
        vehicle = ArduPilotStyleResponder()
        relay = LossyUdpRelay(vehicle.port, drop=0.2, seed=seed)
        try:
            result = upload_mission(relay.url, raw.items, timeout_s=0.8, item_timeout_s=0.1, heartbeat_timeout_s=6.0)
            assert relay.counts["up_dropped"] > 0 and relay.counts["down_dropped"] > 0
            if result.ok:
                assert same_items(vehicle.received, raw.items), "reported success, vehicle differs"
            else:
                assert result.status in FAILURES and result.message
            outcomes.append(result.status)
        finally:
            relay.close()
            vehicle.close()
        if result.ok:
            break  # one recovered upload is the point; a second seed only if the first failed (named)
    assert UploadStatus.SUCCESS in outcomes, outcomes


def test_no_autopilot_is_a_named_timeout_within_bound():
    began = time.monotonic()
    result = upload_mission(f"udpout:127.0.0.1:{free_port()}", [], heartbeat_timeout_s=0.8)
    assert result.status is UploadStatus.NO_HEARTBEAT and "0.8 s" in result.message
    assert time.monotonic() - began < 1.5


def test_tcp_nobody_listening_is_a_connection_error():
    import socket

    began = time.monotonic()
    result = upload_mission(f"tcp:127.0.0.1:{free_port(socket.SOCK_STREAM)}", [], heartbeat_timeout_s=0.8)
    assert result.status is UploadStatus.CONNECTION_ERROR and time.monotonic() - began < 1.5


def test_silent_autopilot_times_out_within_bound(raw):
    vehicle = ArduPilotStyleResponder(mute=True)
    try:
        result = upload_mission(vehicle.url, raw.items, timeout_s=0.2, retries=2)
        assert result.status is UploadStatus.TIMEOUT and "MISSION_CLEAR_ALL" in result.message
        assert result.retries == 2
        # heartbeat (<= 1 s at 1 Hz) + (retries + 1) x timeout_s, plus polling slack
        assert result.total_s < 1.0 + 3 * 0.2 + 0.5
    finally:
        vehicle.close()


@pytest.mark.parametrize("kwargs, name", [
    (dict(nack=mavlink.MAV_MISSION_NO_SPACE), "MAV_MISSION_NO_SPACE"),
    (dict(nack_at_seq=3, nack_result=mavlink.MAV_MISSION_INVALID_PARAM1), "MAV_MISSION_INVALID_PARAM1"),
])
def test_error_ack_is_named(raw, kwargs, name):
    vehicle = ArduPilotStyleResponder(**kwargs)
    try:
        result = upload_mission(vehicle.url, raw.items)
        assert result.status is UploadStatus.ERROR_ACK and result.mav_result == name and name in result.message
        assert vehicle.stored == []  # nothing accepted
    finally:
        vehicle.close()


@pytest.mark.parametrize("kwargs", [dict(), dict(duplicate=True), dict(shuffle=True)])
def test_ardupilot_style_legacy_requests(paper, kwargs):
    """Legacy MISSION_REQUEST, duplicates and out-of-order requests; home replaced, frames renamed on read-back."""
    vehicle = ArduPilotStyleResponder(**kwargs)
    try:
        result = upload_mission(vehicle.url, paper.items)
        assert result.status is UploadStatus.SUCCESS, result
        assert same_items(vehicle.received, paper.items)
        assert result.readback[0].x != paper.items[0].x  # the vehicle's own home came back, and that is fine
        assert result.readback[1].frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
        if kwargs.get("duplicate"):
            assert len(vehicle.requests_sent) >= 2 * len(paper.items)
        if kwargs.get("shuffle"):
            assert vehicle.requests_sent[:len(paper.items)] != sorted(vehicle.requests_sent[:len(paper.items)])
    finally:
        vehicle.close()


def test_cancel_mid_transfer_tells_the_vehicle(raw):
    vehicle = ArduPilotStyleResponder(stall_at_seq=5)
    link = open_link(vehicle.url)
    cancel = threading.Event()
    transfer = MissionTransfer(link, raw.items, cancel=cancel, timeout_s=5.0)
    out = []
    worker = threading.Thread(target=lambda: out.append(transfer.run()))
    try:
        worker.start()
        end = time.monotonic() + 5.0
        while transfer.phase is not Phase.ITEMS and time.monotonic() < end:
            time.sleep(0.01)
        time.sleep(0.2)  # the vehicle has gone quiet after item 5
        cancel.set()
        worker.join(1.0)
        assert out and out[0].status is UploadStatus.CANCELLED and out[0].phase is Phase.ITEMS
        end = time.monotonic() + 1.0
        while mavlink.MAV_MISSION_OPERATION_CANCELLED not in vehicle.acks_received and time.monotonic() < end:
            time.sleep(0.01)
        assert mavlink.MAV_MISSION_OPERATION_CANCELLED in vehicle.acks_received
    finally:
        cancel.set()
        worker.join(2.0)
        link.close()
        vehicle.close()


def test_readback_mismatch_is_caught(raw):
    vehicle = ArduPilotStyleResponder(corrupt_seq=4)
    try:
        result = upload_mission(vehicle.url, raw.items)
        assert result.status is UploadStatus.READBACK_MISMATCH and "item 4" in result.message
    finally:
        vehicle.close()


def test_hold_the_autopilot_truncates_is_not_a_success():
    """ArduPilot stores hold times as whole seconds: a 2.5 s hold must not pass as uploaded."""
    t = np.array([0.0, 10.0, 12.5, 22.5])
    xy = np.array([[0, 0], [100, 0], [100, 0], [200, 0]], float)
    built = build_mission(Trajectory(t, xy, np.zeros_like(xy)), DEFAULT_ORIGIN, 50.0)
    vehicle = ArduPilotStyleResponder()
    try:
        result = upload_mission(vehicle.url, built.items)
        assert result.status is UploadStatus.READBACK_MISMATCH and "param1" in result.message
    finally:
        vehicle.close()


def test_invalid_mission_is_refused_before_the_link():
    item = MissionItem(seq=1, frame=6, command=16, current=1, autocontinue=1, param1=0, param2=0, param3=0,
                       param4=0, x=0, y=0, z=10)
    result = upload_mission(f"udpout:127.0.0.1:{free_port()}", [item])
    assert result.status is UploadStatus.INVALID_MISSION and "seq" in result.message


def test_compare_rules(paper):
    items = list(paper.items)
    assert compare_items(items, items) is None
    assert "holds 3 items" in compare_items(items, items[:3])
    moved = items[:5] + [MissionItem(**{**items[5].to_dict(), "y": items[5].y + 1})] + items[6:]
    assert "item 5" in compare_items(items, moved)
    float_frame = [MissionItem(**{**it.to_dict(), "frame": 3}) if it.frame == 6 else it for it in items]
    assert compare_items(items, float_frame) is None
    assert "frame" in compare_items(items, [MissionItem(**{**it.to_dict(), "frame": 10}) if it.frame == 6 else it
                                            for it in items])


@pytest.mark.parametrize("url", ["", "udp:localhost", "serial:/dev/ttyS0", "tcp:127.0.0.1:0", "udpout::14550"])
def test_bad_url_is_named(url):
    with pytest.raises(ValueError, match="URL"):
        check_url(url)


def test_uploader_runs_off_thread_and_newer_plans_cancel_older(raw, mavsdk_udp):
    results: dict[int, object] = {}
    threads: set[str] = set()
    done = threading.Event()

    def callback(job_id, result):
        results[job_id] = result
        threads.add(threading.current_thread().name)
        if len(results) == 3:
            done.set()

    # Nobody at this address: the first jobs would wait 5 s for a heartbeat, but newer ones cancel them.
    uploader = MissionUploader(f"udpout:127.0.0.1:{free_port()}", callback, heartbeat_timeout_s=5.0)
    try:
        began = time.monotonic()
        ids = [uploader.submit(raw.items) for _ in range(2)]
        time.sleep(0.3)
        ids.append(uploader.submit(raw.items))
        assert time.monotonic() - began < 0.5  # submit never blocks
        time.sleep(0.2)
        uploader.cancel()
        assert done.wait(2.0)
        assert [results[i].status for i in ids] == [UploadStatus.CANCELLED] * 3
        assert threads == {"mission-uploader"}  # never on the caller's (executor's) thread
    finally:
        uploader.close()
    with pytest.raises(ValueError, match="retries"):
        MissionUploader(mavsdk_udp.url, callback, retries=-1)

    got = threading.Event()
    ok = MissionUploader(mavsdk_udp.url, lambda j, r: (results.__setitem__("ok", r), got.set()))
    try:
        mark = mavsdk_udp.mark()
        ok.submit(raw.items)
        assert got.wait(10.0) and results["ok"].status is UploadStatus.SUCCESS
        assert same_items(mavsdk_udp.received_after(mark), raw.items)
    finally:
        ok.close()


def test_cancel_job_cancels_only_that_job(raw):
    """``cancel_job``: the running job named is cancelled (CANCELLED, at once), another id is left
    alone (False), and a finished job cannot be cancelled again."""
    results: dict[int, object] = {}
    done = threading.Event()

    def callback(job_id, result):
        results[job_id] = result
        done.set()

    uploader = MissionUploader(f"udpout:127.0.0.1:{free_port()}", callback, heartbeat_timeout_s=5.0)
    try:
        job = uploader.submit(raw.items)  # waits for a heartbeat nobody sends
        time.sleep(0.3)
        assert uploader.cancel_job(job + 1) is False
        began = time.monotonic()
        assert uploader.cancel_job(job) is True
        assert done.wait(2.0) and time.monotonic() - began < 2.0
        assert results[job].status is UploadStatus.CANCELLED
        assert uploader.cancel_job(job) is False
    finally:
        uploader.close()


def test_on_message_observes_the_protocol_exchange(raw, mavsdk_udp):
    """The observer sees every item we send and the vehicle's ACK; a failing observer never fails the upload."""
    seen: list[tuple[str, str, dict]] = []

    def observe(direction, fields):
        seen.append((direction, fields["mavpackettype"], fields))
        raise RuntimeError("observer bug")

    result = upload_mission(mavsdk_udp.url, raw.items, on_message=observe)
    assert result.ok, result
    sent_items = [f for d, k, f in seen if d == "sent" and k == "MISSION_ITEM_INT"]
    assert sorted({f["seq"] for f in sent_items}) == list(range(len(raw.items)))
    assert all(f["x"] == raw.items[f["seq"]].x and f["y"] == raw.items[f["seq"]].y for f in sent_items)
    acks = [f for d, k, f in seen if d == "received" and k == "MISSION_ACK"]
    assert any(f["type"] == mavlink.MAV_MISSION_ACCEPTED for f in acks)
    assert ("received", "MISSION_COUNT") in {(d, k) for d, k, _ in seen}  # the read-back's count
    assert {k for _, k, _ in seen} <= {"MISSION_CLEAR_ALL", "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_REQUEST_INT",
                                       "MISSION_REQUEST", "MISSION_REQUEST_LIST", "MISSION_ACK"}  # no heartbeats


def test_kept_link_skips_the_heartbeat_wait_and_still_fails_by_name(raw, paper, mavsdk_udp):
    """keep_link: the second upload starts without waiting for a heartbeat (MAVSDK's come at 1 Hz) and
    is still verified; with nobody at the address it is still NO_HEARTBEAT within the bound."""
    results: list = []
    got = threading.Condition()

    def callback(job_id, result):
        with got:
            results.append(result)
            got.notify_all()

    def wait(n):
        with got:
            assert got.wait_for(lambda: len(results) >= n, 10.0)
        return results[n - 1]

    uploader = MissionUploader(mavsdk_udp.url, callback, keep_link=True)
    try:
        first = wait(uploader.submit(raw.items))
        time.sleep(1.5)  # idle: the worker keeps reading the link (heartbeats) and sending ours
        mark = mavsdk_udp.mark()
        second = wait(uploader.submit(paper.items))
        assert first.ok and second.ok, (first, second)
        assert same_items(mavsdk_udp.received_after(mark), paper.items)
        assert second.total_s - second.upload_s - second.readback_s < 0.1  # no heartbeat wait
    finally:
        uploader.close()
    with pytest.raises(ValueError, match="target_heard"):
        MissionUploader(mavsdk_udp.url, callback, target_heard=True)

    results.clear()
    dead = MissionUploader(f"udpout:127.0.0.1:{free_port()}", callback, keep_link=True, heartbeat_timeout_s=0.5)
    try:
        dead.submit(raw.items)
        time.sleep(0.8)
        dead.submit(raw.items)  # after the first failure: the link is reopened
        assert [wait(n).status for n in (1, 2)] == [UploadStatus.NO_HEARTBEAT] * 2
        assert all(r.total_s < 1.0 for r in results)
    finally:
        dead.close()
