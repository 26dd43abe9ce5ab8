"""Issue 10 item 20: ``uav-cell-replay --publish`` delivers a recorded burst to a subscriber that is
discovered late, and says so (exit 6) when nobody subscribes in time.

Real parts: a log written by the node's PlannerLog, the replay CLI as a subprocess, DDS, an rclpy
subscriber in this process that appears seconds after the replay started (slow discovery).
"""
import subprocess
import time

import pytest
from geometry_msgs.msg import PoseArray
from rcl_interfaces.msg import ParameterEvent
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from mcap_support import layout_msg
from ros_helpers import Probe, executable
from rclpy.serialization import serialize_message
from uav_cell_planner.cli.replay import EXIT_NO_SUBSCRIBER
from uav_cell_planner.log import topics as T
from uav_cell_planner.ros.flight_log.planner_log import PlannerLog
from uav_cell_planner.log.reader import read_log

BURST = 40  # messages per topic, recorded 10 us apart (the node's start-up snapshots came 11 ms apart)
START_NS = 1_800_000_000_000_000_000
#: A subscriber that wants every message: reliable, latched (to match the recorded offer), deep.
WANT_ALL = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


@pytest.fixture(scope="module")
def burst_log(tmp_path_factory):
    """A log with a burst of parameter snapshots and of UE layouts, both recorded latched with depth 1."""
    path = tmp_path_factory.mktemp("publish") / "burst.mcap"
    log = PlannerLog.open(path)
    for i in range(BURST):
        t = START_NS + i * 20_000
        log.record_parameters({"duration": 100.0 + i, "objective": "pf"}, t)
        log.record_layout("ue_layout", serialize_message(layout_msg([[float(i), 2.0 * i]], stamp_ns=t)), t + 10_000)
    log.close()
    contents = read_log(path)
    recorded = {t: [m.data for m in contents.on(t)] for t in (T.PARAMETERS, T.UE_LAYOUT)}
    assert all(len(v) == BURST for v in recorded.values())
    return path, recorded


def _replay(path, *args):
    return subprocess.Popen([executable("uav-cell-replay"), str(path), "--publish", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


@pytest.mark.parametrize("subscriber_after_s", [0.0, 3.0])
def test_burst_reaches_a_late_subscriber_whole_and_in_order(burst_log, ros_context, subscriber_after_s):
    """Before: depth 1 and no wait for subscribers; a subscriber discovered 3 s late got only the last
    latched message of each topic, and one present from the start could lose part of the burst."""
    path, recorded = burst_log
    proc = _replay(path, "--topics", T.PARAMETERS, T.UE_LAYOUT, "--wait", "20", "--hold", "0")
    try:
        time.sleep(subscriber_after_s)
        probe = Probe(ros_context, "burst_probe")
        got: dict[str, list[bytes]] = {T.PARAMETERS: [], T.UE_LAYOUT: []}
        probe.node.create_subscription(ParameterEvent, T.PARAMETERS, got[T.PARAMETERS].append, WANT_ALL, raw=True)
        probe.node.create_subscription(PoseArray, T.UE_LAYOUT, got[T.UE_LAYOUT].append, WANT_ALL, raw=True)
        try:
            probe.spin_until(lambda: all(len(v) >= BURST for v in got.values()) or proc.poll() is not None, 30.0)
            probe.spin_for(0.3)  # anything still on the way
        finally:
            probe.close()
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0 and "Traceback" not in stderr, stderr
    assert f"published {2 * BURST} messages" in stdout
    for topic in got:
        assert [bytes(b) for b in got[topic]] == recorded[topic], f"{topic}: {len(got[topic])} of {BURST}"


def test_nobody_subscribing_is_exit_6_with_one_line_and_nothing_published(burst_log, ros_domain):
    path, _ = burst_log
    began = time.monotonic()
    proc = _replay(path, "--topics", T.UE_LAYOUT, "--wait", "1")
    stdout, stderr = proc.communicate(timeout=30)
    assert proc.returncode == EXIT_NO_SUBSCRIBER, (stdout, stderr)
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "no subscriber matched on /ue_layout within 1 s" in lines[0], stderr
    assert "published" not in stdout
    assert time.monotonic() - began < 15.0  # bounded (start-up of rclpy included)


def test_without_topics_any_subscriber_starts_the_replay(burst_log, ros_context):
    """With all topics and no --topics, one subscribed topic is enough (a viewer subscribes to some)."""
    path, recorded = burst_log
    probe = Probe(ros_context, "any_probe")
    got: list[bytes] = []
    probe.node.create_subscription(PoseArray, T.UE_LAYOUT, got.append, WANT_ALL, raw=True)
    proc = _replay(path, "--wait", "20", "--hold", "0")
    try:
        probe.spin_until(lambda: len(got) >= BURST or proc.poll() is not None, 30.0)
        probe.spin_for(0.3)
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        probe.close()
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stderr
    assert [bytes(b) for b in got] == recorded[T.UE_LAYOUT]
