"""layout_publisher ue_motion:=random_waypoint: random-waypoint UEs streamed on ue_state, on the mission clock.

The stream is received over real DDS from the ``layout_publisher`` executable (its own process group, the
module's ROS domain) and compared bit for bit with the core model; the timing rule is checked on its own.
"""
from __future__ import annotations

import time

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import PointCloud2

from ros_helpers import NodeProcess, Probe, executable
from uav_cell_planner.core import DEFAULT_MISSION, ScenarioError
from uav_cell_planner.core.ue_motion import random_waypoint_network
from uav_cell_planner.ros.interfaces import UE_STATE_TOPIC
from uav_cell_planner.ros.layout_publisher import LayoutPublisher, layout_source
from uav_cell_planner.ros.ue_state import read_ue_state
from uav_cell_planner.ros.ue_state_stream import StreamTiming, UeStateStream

S = 1_000_000_000
#: Keeps every cloud of a short stream (the publisher's QoS is reliable, transient local, depth 1).
DEEP = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def test_cloud_i_is_due_at_start_plus_i_over_rate_and_a_late_call_sends_the_newest():
    net = random_waypoint_network(2, 4, 10, DEFAULT_MISSION.area, 1.5)
    start = 1_000 * S
    stream = UeStateStream(net, StreamTiming(rate_hz=2.0, duration_s=3.0, start_ns=start), now_ns=start - 50 * S)
    first = stream.due(start - 50 * S)  # a start ahead: mission time 0 at once
    assert first[0] == 0 and first[3] == start
    np.testing.assert_array_equal(first[1], net.state_at(0.0)[0])
    assert stream.due(start + S // 2 - 1) is None  # 0.5 s not reached
    assert stream.due(start + S // 2)[0] == 1
    index, xy, velocity, stamp = stream.due(start + int(2.7 * S))  # late: clouds 2..4 due, only 5 (t = 2.5 s) sent
    assert (index, stamp) == (5, start + int(2.5 * S))
    np.testing.assert_array_equal(velocity, net.state_at(2.5)[1])
    assert not stream.done and stream.due(start + 99 * S)[0] == 6 and stream.done  # t = 3 s: the duration
    assert stream.due(start + 200 * S) is None


@pytest.mark.parametrize("values, fragment", [
    ({"ue_motion": "random_waypoint"}, "ue_speed must be > 0 m/s with ue_motion random_waypoint"),
    ({"ue_motion": "random_waypoint", "ue_speed": 1.5, "scenario": "/nonexistent.yaml"}, "cannot read scenario"),
])
def test_bad_streams_are_refused_by_name(values, fragment):
    with pytest.raises(ScenarioError, match=fragment):
        layout_source(values)


def test_parameters_are_refused_by_name_on_the_node(ros_context):
    node = LayoutPublisher(context=ros_context)
    try:
        for name, value, fragment in (("stream_rate", 0.0, "stream_rate"), ("ue_motion", "brownian", "ue_motion"),
                                      ("ue_pause", -1.0, "ue_pause"), ("stream_duration", 0.0, "stream_duration")):
            result = node.set_parameters([Parameter(name, value=value)])[0]
            assert not result.successful and fragment in result.reason, (name, result.reason)
    finally:
        node.destroy_node()


def test_the_executable_streams_the_core_model_on_the_mission_clock(ros_context, tmp_path):
    start_s = time.time() + 6.0  # the planner's mission_start_time: ROS time of mission time 0 (after start-up)
    args = ["-p", "ue_motion:=random_waypoint", "-p", "seed:=3", "-p", "ues:=20", "-p", "ue_speed:=1.5",
            "-p", "ue_pause:=2.0", "-p", "stream_rate:=5.0", "-p", "stream_duration:=4.0",
            "-p", f"stream_start_time:={start_s!r}"]
    probe = Probe(ros_context)
    clouds = probe.collect(PointCloud2, UE_STATE_TOPIC, DEEP)
    try:
        with NodeProcess([executable("layout_publisher"), "--ros-args", *args], tmp_path) as proc:
            assert probe.spin_until(lambda: any(c.header.stamp.sec * S + c.header.stamp.nanosec
                                                >= int(round(start_s * 1e9)) + 4 * S for c in clouds), 40.0), \
                proc.output()
            probe.spin_for(0.3)
            assert probe.spin_until(lambda: "stream ended: 21 clouds" in proc.output(), 5.0), proc.output()
    finally:
        probe.close()
    net = random_waypoint_network(3, 4, 20, DEFAULT_MISSION.area, 1.5, 2.0)
    start_ns = int(round(start_s * 1e9))
    stamps = [c.header.stamp.sec * S + c.header.stamp.nanosec for c in clouds]
    indices = [round((s - start_ns) / (S / 5)) for s in stamps]
    # cloud 0 (mission time 0) latched ahead of the start, then each one as the clock reaches it
    assert indices == list(range(indices[0], 21)) and indices[0] <= 5, indices
    for cloud, i, stamp in zip(clouds, indices, stamps):
        assert stamp == start_ns + int(round(i / 5.0 * S))  # stamp = mission start + t_i, exactly
        state = read_ue_state(cloud, "map", UE_STATE_TOPIC)
        xy, velocity = net.state_at(i / 5.0)
        np.testing.assert_array_equal(state.xy, xy)  # FLOAT64: the model's doubles bit for bit
        np.testing.assert_array_equal(state.velocity, velocity)
