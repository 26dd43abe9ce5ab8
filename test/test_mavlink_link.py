"""The shared vehicle link (:class:`~uav_cell_planner.mavlink.link.VehicleLink`) against a real MAVLink
peer (:class:`mavlink_peers.ArduPilotStyleResponder`, pymavlink on 127.0.0.1): command ACKs reach
every concurrent caller (issue 20 defect 2), and a transfer channel holds only what a transfer reads,
boundedly (issue 20 defect 8)."""
from __future__ import annotations

import threading
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from mavlink_peers import ArduPilotStyleResponder, ready_copter
from uav_cell_planner.mavlink.link import CHANNEL_QUEUE_MAX, LinkError, VehicleLink

pytestmark = pytest.mark.timeout(60)

SET_MODE = mavlink.MAV_CMD_DO_SET_MODE


def test_two_threads_commanding_the_same_command_each_get_an_ack():
    """Issue 20 defect 2: ACKs were keyed by command and popped per attempt, so ``stop()`` on the
    executor and the flight thread commanding DO_SET_MODE at once took each other's ACK (one waited
    out its tries). Now every call has its own waiter: two callers, two ACKs, two answers, every round."""
    peer = ArduPilotStyleResponder(heartbeat_hz=10.0, acks_together=2,
                                   command_results={SET_MODE: mavlink.MAV_RESULT_ACCEPTED})
    try:
        with VehicleLink(peer.url) as link:
            link.wait_heartbeat(5.0)
            for round_ in range(10):
                barrier = threading.Barrier(2)
                results: list[object] = []

                def call(mode: int) -> None:
                    barrier.wait()
                    try:
                        results.append(link.command_long(SET_MODE, (1, mode), timeout_s=1.0, retries=0))
                    except LinkError as err:
                        results.append(err)

                threads = [threading.Thread(target=call, args=(mode,)) for mode in (5, 3)]
                for t in threads:
                    t.start()
                for t in threads:
                    t.join(5.0)
                assert results == [mavlink.MAV_RESULT_ACCEPTED] * 2, (round_, results)
            assert sum(c == SET_MODE for c, _ in peer.commands) == 20  # no call needed a second try
    finally:
        peer.close()


def test_a_transfer_channel_queues_only_the_mission_protocol_and_is_bounded():
    """Issue 20 defect 8: every open channel copied all telemetry (positions, status at 10 Hz) into an
    unbounded queue. Now it holds heartbeats and MISSION_* messages only, at most CHANNEL_QUEUE_MAX (the
    oldest dropped)."""
    peer = ready_copter()  # heartbeat, GLOBAL_POSITION_INT, GPS_RAW_INT, SYS_STATUS at 10 Hz
    try:
        with VehicleLink(peer.url) as link:
            link.wait_heartbeat(5.0)
            with link.channel() as channel:
                time.sleep(1.0)
                kinds = []
                while (msg := channel.recv_match(blocking=False)) is not None:
                    kinds.append(msg.get_type())
                assert kinds and set(kinds) == {"HEARTBEAT"}, sorted(set(kinds))
                assert link.telemetry().gps_fix == 3  # the telemetry itself still reaches the link
                for i in range(3 * CHANNEL_QUEUE_MAX):
                    channel.put(mavlink.MAVLink_mission_request_int_message(255, 190, i))
                drained = []
                while (msg := channel.recv_match(blocking=False)) is not None:
                    drained.append(msg)
                assert len(drained) <= CHANNEL_QUEUE_MAX
                assert drained[-1].get_type() == "MISSION_REQUEST_INT" and drained[-1].seq == 3 * CHANNEL_QUEUE_MAX - 1
    finally:
        peer.close()
