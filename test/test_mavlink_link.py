"""The shared vehicle link (:class:`~uav_cell_planner.mavlink.link.VehicleLink`) against a real MAVLink
peer (:class:`mavlink_peers.ArduPilotStyleResponder`, pymavlink on 127.0.0.1): command ACKs reach
every concurrent caller (issue 20 defect 2)."""
from __future__ import annotations

import threading

import pytest
from pymavlink.dialects.v20 import common as mavlink

from mavlink_peers import ArduPilotStyleResponder
from uav_cell_planner.mavlink.link import LinkError, VehicleLink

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

