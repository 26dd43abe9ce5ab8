"""Over real DDS: a layout received raw is recorded byte for byte; recorded messages have the DDS payload's bytes."""
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseArray
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader

from mcap_support import layout_msg, path_msg
from ros_helpers import Probe
from uav_cell_planner.core import Mission, Planner, random_layout
from uav_cell_planner.log import topics as T
from uav_cell_planner.ros.cdr import serialize_exact
from uav_cell_planner.ros.flight_log import codec, parameter_events
from uav_cell_planner.ros.flight_log.planner_log import PlannerLog
from uav_cell_planner.ros.flight_log.visuals import layout_markers, sir_map

TIMEOUT = 10.0


@pytest.fixture
def probe(ros_context):
    p = Probe(ros_context, "mcap_dds")
    yield p
    p.close()


def test_raw_layout_from_dds_is_recorded_byte_identical(probe, tmp_path):
    layout = random_layout(7, 5, 50, Mission().area)
    original = layout_msg(layout.ue_xy, stamp_ns=123_456_789)
    received: list[bytes] = []
    probe.node.create_subscription(PoseArray, T.UE_LAYOUT, received.append, codec.qos_profile(T.LATCHED), raw=True)
    pub = probe.node.create_publisher(PoseArray, T.UE_LAYOUT, codec.qos_profile(T.LATCHED))
    pub.publish(original)
    assert probe.spin_until(lambda: received, TIMEOUT)
    out = tmp_path / "layout.mcap"
    log = PlannerLog.open(out)
    log.record_layout("ue_layout", received[0], 1)
    log.close()
    with AnyReader([out]) as reader:
        (stored,) = [bytes(raw) for c, _, raw in reader.messages() if c.topic == T.UE_LAYOUT]
    assert stored == received[0]
    # serialize_message of the original: the same bytes up to its uninitialised padding and tail
    assert stored == serialize_exact(original)
    assert len(serialize_message(original)) >= len(stored)


def test_write_message_bytes_have_the_dds_payload_size_for_every_logged_type(probe):
    mission = Mission()
    layout = random_layout(2, 4, 20, mission.area)
    plan = Planner(mission, layout).plan("pf")
    status = DiagnosticStatus(name="n", message="m", values=[KeyValue(key="J", value="-1.5")])
    samples = [
        layout_msg(layout.mbs_xy), path_msg(plan.trajectory(), 120.0, 10**18), DiagnosticArray(status=[status]),
        parameter_events.snapshot_event({"a": 1, "b": [1.0, 2.5], "c": "x", "d": True, "e": [1, 2], "f": ["u", "vw"]}, "/n", 5),
        layout_markers(mission, layout, 5), sir_map(mission, layout, 5),
    ]
    got: dict[str, list[bytes]] = {}
    pubs = []
    for i, msg in enumerate(samples):
        topic = f"/mcap_dds_{i}"
        got[topic] = []
        probe.node.create_subscription(type(msg), topic, got[topic].append, codec.qos_profile(T.LATCHED), raw=True)
        pubs.append(probe.node.create_publisher(type(msg), topic, codec.qos_profile(T.LATCHED)))
        pubs[-1].publish(msg)
    assert probe.spin_until(lambda: all(got.values()), TIMEOUT)
    for i, msg in enumerate(samples):
        assert serialize_exact(msg) == got[f"/mcap_dds_{i}"][0], type(msg).__name__
