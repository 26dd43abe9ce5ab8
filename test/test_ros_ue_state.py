"""Moving UEs over ROS: ``ue_state`` (sensor_msgs/PointCloud2 with x, y, vx, vy) into the planner, over
real rclpy + DDS; the recorder logs it and ``uav-cell-replay --check`` re-plans from it bit for bit."""
from __future__ import annotations

import hashlib
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseArray
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.serialization import serialize_message
from sensor_msgs.msg import PointCloud2, PointField

from ros_helpers import NodeProcess, PlannerGraph, Probe, SilentAdapter, executable
from uav_cell_planner.cli.replay import main as replay_main
from uav_cell_planner.core import (DEFAULT_MISSION, Layout, Planner, Scenario, ScenarioError, joined_trajectory,
                                   random_layout, sample_times)
from uav_cell_planner.core.layout import random_ue_velocities
from uav_cell_planner.log import topics as T
from uav_cell_planner.ros.flight_log.check import check_log
from uav_cell_planner.ros.flight_log import parameter_events
from uav_cell_planner.ros.adapters.recorder import NodeRecorder
from uav_cell_planner.log.reader import read_log
from uav_cell_planner.log.recorder import McapRecorder
from uav_cell_planner.log.topics import topic_qos
from uav_cell_planner.ros import conversions as conv
from uav_cell_planner.ros.interfaces import LATCHED_QOS, PLANNER_NODE, UE_LAYOUT_TOPIC, UE_STATE_TOPIC
from uav_cell_planner.ros.layout_publisher import LayoutPublisher
from uav_cell_planner.ros.planner_node import PlannerNode
from uav_cell_planner.ros.ue_state import layout_time_s, read_ue_state, ue_state_cloud, ue_state_from_cdr
from uav_cell_planner.scenario_file import save_scenario

pytestmark = pytest.mark.timeout(120)

PARAMS_FILE = Path(__file__).resolve().parents[1] / "config" / "planner.yaml"
START_S = 1000.5  # mission_start_time, s (exact in binary)
START_NS = 1_000_500_000_000
TIMEOUT = 20.0
MISSION = DEFAULT_MISSION


def moving_layout(seed: int, speed_mps: float = 3.0) -> Layout:
    """A paper-size layout (4 MBSs, 100 UEs) whose UEs move at ``speed_mps`` in random directions."""
    lay = random_layout(seed, 4, 100, MISSION.area)
    return Layout(mbs_xy=lay.mbs_xy, ue_xy=lay.ue_xy, ue_velocity=random_ue_velocities(seed, 100, speed_mps))


def core_flown(layout: Layout, period_steps: int = 1, cell_stride: int = 1) -> np.ndarray:
    """(S, 2) positions of the core's plan of ``layout`` (pf, bezier; UE snapshots every ``period_steps``,
    knots every ``cell_stride`` cells) at the node's output times."""
    plan = Planner(MISSION, layout).plan("pf", "bezier", period_steps=period_steps, cell_stride=cell_stride)
    return plan.trajectory(sample_times(MISSION.duration, 1.0)).xy_m


# --- the message (no graph) ----------------------------------------------------------------------

def _cloud(names_types_offsets, point_step, rows, big=False, row_pad=0, frame="map"):
    """A PointCloud2 with the given fields, the points ``rows`` (list of rows of dicts name -> value)."""
    msg = PointCloud2()
    msg.header.frame_id = frame
    msg.fields = [PointField(name=n, offset=o, datatype=t, count=1) for n, t, o in names_types_offsets]
    msg.height, msg.width = len(rows), len(rows[0])
    msg.point_step, msg.row_step, msg.is_bigendian = point_step, point_step * len(rows[0]) + row_pad, big
    order = ">" if big else "<"
    kinds = {7: "f4", 8: "f8", 5: "i4"}
    data = bytearray(msg.row_step * msg.height)
    for r, row in enumerate(rows):
        for c, point in enumerate(row):
            for n, t, o in names_types_offsets:
                at = r * msg.row_step + c * point_step + o
                data[at:at + int(kinds[t][1])] = np.array(point.get(n, 0), dtype=order + kinds[t]).tobytes()
    msg.data = bytes(data)
    return msg


def test_a_cloud_reads_back_bit_exact_whatever_its_field_order_byte_order_and_padding():
    lay = moving_layout(3)
    sent = ue_state_cloud(lay.ue_xy, lay.ue_velocity, "map", 123)
    got = ue_state_from_cdr(serialize_message(sent), "map", "ue_state")
    assert np.array_equal(got.xy, lay.ue_xy) and np.array_equal(got.velocity, lay.ue_velocity)
    assert got.stamp_ns == 123 and got.has_velocity
    assert [(f.name, f.datatype, f.offset) for f in sent.fields] == [("x", 8, 0), ("y", 8, 8), ("vx", 8, 16),
                                                                       ("vy", 8, 24)]
    # Another order, extra fields (z, intensity), padding, two rows with row padding, big endian.
    points = [[{"x": 1.5, "y": 2.25, "vx": -0.5, "vy": 3.0, "z": 9.0}, {"x": 10.0, "y": 20.0, "vx": 0.0, "vy": 1.0}],
              [{"x": 900.125, "y": 0.0, "vx": 2.0, "vy": -2.0}, {"x": 5.0, "y": 6.0, "vx": 7.0, "vy": 8.0}]]
    fields = [("vy", 7, 0), ("intensity", 7, 4), ("x", 8, 8), ("z", 8, 16), ("vx", 7, 24), ("y", 8, 32)]
    for big in (False, True):
        got = read_ue_state(_cloud(fields, 48, points, big=big, row_pad=5), "map", "ue_state")
        flat = [p for row in points for p in row]
        np.testing.assert_array_equal(got.xy, [[p["x"], p["y"]] for p in flat])
        np.testing.assert_array_equal(got.velocity, [[p["vx"], p["vy"]] for p in flat])
    # x, y alone (int32 even): static UEs, zero velocities.
    got = read_ue_state(_cloud([("x", 5, 0), ("y", 5, 4)], 8, [[{"x": 3, "y": 4}]]), "map", "ue_state")
    assert not got.has_velocity and got.xy.tolist() == [[3.0, 4.0]] and got.velocity.tolist() == [[0.0, 0.0]]


def test_layout_time_is_stamp_minus_mission_start_and_stamp_0_is_the_mission_start():
    assert layout_time_s(0, START_NS) == 0.0
    assert layout_time_s(START_NS + 20_500_000_000, START_NS) == 20.5
    assert layout_time_s(START_NS - 1_000_000_000, START_NS) == -1.0


XY = [("x", 8, 0), ("y", 8, 8)]
ONE = [[{"x": 1.0, "y": 2.0, "vx": 1.0, "vy": 1.0}]]


@pytest.mark.parametrize("msg, fragment", [
    (_cloud([("x", 8, 0), ("z", 8, 8)], 16, ONE), "no field 'y' (fields: x, z); x and y are required"),
    (_cloud(XY + [("vx", 8, 16)], 24, ONE), "field 'vx' without 'vy'"),
    (_cloud(XY + [("vx", 8, 16), ("vy", 8, 20)], 32, ONE), "fields 'vx' and 'vy' overlap"),
    (_cloud(XY, 12, ONE), "field 'y' ends at byte 16, beyond point_step 12"),
    (_cloud(XY + [("x", 8, 8)], 16, ONE), "field 'x' appears twice"),
    (_cloud([("x", 8, 0), ("y", 8, 8)], 16, [[{"x": float("nan"), "y": 1.0}]]), "point 0 has a non-finite position"),
    (_cloud(XY + [("vx", 8, 16), ("vy", 8, 24)], 32, [[{"x": 1.0, "y": 1.0, "vx": float("inf"), "vy": 0.0}]]),
     "point 0 has a non-finite velocity"),
    (_cloud(XY, 16, ONE, frame="odom"), "frame_id 'odom' is not the planning frame 'map'"),
])
def test_malformed_clouds_are_refused_by_name(msg, fragment):
    with pytest.raises(ScenarioError, match="^ue_state: .*" + fragment.replace("(", r"\(").replace(")", r"\)")):
        read_ue_state(msg, "map", "ue_state")


def test_bad_sizes_types_and_bytes_are_refused_by_name():
    msg = _cloud(XY, 16, ONE)
    msg.data = bytes(msg.data)[:-1]
    with pytest.raises(ScenarioError, match="15 data bytes do not fit width 1, height 1, point_step 16"):
        read_ue_state(msg, "map", "ue_state")
    msg = _cloud(XY, 16, ONE)
    msg.fields[1].datatype = 9
    with pytest.raises(ScenarioError, match="field 'y' has unknown PointField datatype 9"):
        read_ue_state(msg, "map", "ue_state")
    msg = _cloud(XY, 16, ONE)
    msg.fields[0].count = 2
    with pytest.raises(ScenarioError, match="field 'x' has count 2"):
        read_ue_state(msg, "map", "ue_state")
    empty = ue_state_cloud(np.zeros((0, 2)), np.zeros((0, 2)), "map", 0)
    with pytest.raises(ScenarioError, match=r"empty cloud \(width 0 x height 1\)"):
        read_ue_state(empty, "map", "ue_state")
    with pytest.raises(ScenarioError, match="not a valid sensor_msgs/msg/PointCloud2"):
        ue_state_from_cdr(b"\x00\x01\x00\x00\x05", "map", "ue_state")


# --- the planner node over DDS ---------------------------------------------------------------------

@pytest.fixture
def probe(ros_context):
    p = Probe(ros_context)
    yield p
    p.close()


def test_planner_plans_moving_ues_from_ue_state_and_check_replans_them_bit_exact(probe, tmp_path, capsys):
    graph = PlannerGraph(probe)
    state_pub = probe.node.create_publisher(PointCloud2, UE_STATE_TOPIC, LATCHED_QOS)
    moving = moving_layout(11)
    mcap = tmp_path / "run.mcap"
    command = [executable("planner"), "--ros-args", "--params-file", str(PARAMS_FILE),
               "-p", f"mission_start_time:={START_S}", "-p", "coalesce_delay:=0.1", "-p", f"mcap_path:={mcap}"]
    with NodeProcess(command, tmp_path) as planner:
        # 1. positions at the mission start (stamp 0), with velocities: the core's plan of that Layout, bit for bit
        graph.mbs_pub.publish(conv.xy_to_pose_array(moving.mbs_xy, 30.0, "map", 0))
        state_pub.publish(ue_state_cloud(moving.ue_xy, moving.ue_velocity, "map", 0))
        graph.wait_paths(1)
        got = conv.path_xy(graph.paths[0])
        np.testing.assert_array_equal(got, core_flown(moving))
        assert not np.array_equal(got, core_flown(moving.frozen())), "the velocities must change the plan"
        assert conv.diagnostic_values(graph.wait_status(0, DiagnosticStatus.OK, "plan 1"))["ue_layout_positions"] == "100"

        # 2. the same UEs stamped 40 s into the mission: positions hold at mission time 40 s
        later = Layout(mbs_xy=moving.mbs_xy, ue_xy=moving.ue_xy, ue_velocity=moving.ue_velocity, time_s=40.0)
        state_pub.publish(ue_state_cloud(moving.ue_xy, moving.ue_velocity, "map", START_NS + 40_000_000_000))
        graph.wait_paths(2)
        np.testing.assert_array_equal(conv.path_xy(graph.paths[1]), core_flown(later))

        # 2b. ue_snapshot_steps and ue_cell_stride: the core's plan on UE snapshots every 5 steps with knots
        # every 2 cells (not the exact one), recorded
        params = AsyncParameterClient(probe.node, PLANNER_NODE)
        assert params.wait_for_services(TIMEOUT)
        for name in ("ue_snapshot_steps", "ue_cell_stride"):
            refused = probe.result(params.set_parameters([Parameter(name, value=0)]), TIMEOUT).results[0]
            assert not refused.successful and name in refused.reason, refused.reason
        assert probe.result(params.set_parameters_atomically(
            [Parameter("ue_snapshot_steps", value=5), Parameter("ue_cell_stride", value=2)]), TIMEOUT).result.successful
        graph.wait_paths(3)
        np.testing.assert_array_equal(conv.path_xy(graph.paths[2]), core_flown(later, period_steps=5, cell_stride=2))
        assert not np.array_equal(conv.path_xy(graph.paths[2]), conv.path_xy(graph.paths[1]))
        assert probe.result(params.set_parameters_atomically(
            [Parameter("ue_snapshot_steps", value=1), Parameter("ue_cell_stride", value=1)]), TIMEOUT).result.successful
        graph.wait_paths(4)
        np.testing.assert_array_equal(conv.path_xy(graph.paths[3]), core_flown(later))

        # 3. a malformed cloud is refused by name; the plan stays
        since = len(graph.diagnostics)
        bad = _cloud([("x", 8, 0), ("vx", 8, 8), ("vy", 8, 16)], 24, ONE)
        state_pub.publish(bad)
        status = graph.wait_status(since, DiagnosticStatus.WARN, "no field 'y'")
        assert "layout rejected, keeping the last good one: ue_state: no field 'y'" in status.message
        probe.spin_for(0.5)
        assert len(graph.paths) == 4

        # 4. a PoseArray on ue_layout is the latest UE layout: static UEs, the core's static plan
        static = random_layout(12, 4, 100, MISSION.area)
        graph.ue_pub.publish(conv.xy_to_pose_array(static.ue_xy, 2.0, "map", 0))
        graph.wait_paths(5)
        np.testing.assert_array_equal(
            conv.path_xy(graph.paths[4]), core_flown(Layout(mbs_xy=moving.mbs_xy, ue_xy=static.ue_xy)))
        assert planner.stop() == 0

    contents = read_log(mcap)
    recorded = contents.on(T.UE_STATE)
    assert len(recorded) == 3  # every cloud received, the refused one too
    assert np.array_equal(ue_state_from_cdr(recorded[1].data, "map", "").xy, moving.ue_xy)
    assert ue_state_from_cdr(recorded[1].data, "map", "").stamp_ns == START_NS + 40_000_000_000
    inputs = [parameter_events.event_values(check_deserialize(m)) for m in contents.on(T.PLAN_INPUTS)]
    sha = [hashlib.sha256(m.data).hexdigest() for m in recorded[:2]]
    assert [(v["ue_layout_sha256"], v.get("ue_state_sha256")) for v in inputs[:4]] == [
        ("", sha[0]), ("", sha[1]), ("", sha[1]), ("", sha[1])]
    assert [(v.get("ue_snapshot_steps"), v.get("ue_cell_stride")) for v in inputs] == [
        (None, None), (None, None), (5, 2), (None, None), (None, None)]  # recorded where not exact
    assert "ue_state_sha256" not in inputs[4] and inputs[4]["ue_layout_sha256"]
    report = check_log(contents)
    assert report.ok and len(report.plans) == 5, [p.describe() for p in report.plans] + report.problems
    capsys.readouterr()
    assert replay_main([str(mcap), "--check"]) == 0
    assert "check: 5 of 5 plans reproduced exactly" in capsys.readouterr().out

    # A real MCAP reader decodes /ue_state with the recorded ros2msg schema.
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(mcap, "rb") as f:
        decoded = [(schema.name, m) for schema, _, _, m in make_reader(f, decoder_factories=[DecoderFactory()])
                   .iter_decoded_messages(topics=[T.UE_STATE])]
    assert [name for name, _ in decoded] == ["sensor_msgs/msg/PointCloud2"] * 3
    first = decoded[0][1]
    assert [f.name for f in first.fields] == ["x", "y", "vx", "vy"] and first.width == 100
    assert np.array_equal(np.frombuffer(bytes(first.data), "<f8").reshape(-1, 4)[:, :2], moving.ue_xy)


def test_a_layout_equal_to_the_one_held_does_not_replan(probe, tmp_path):
    """A publisher that repeats its layouts (or a relay) gave a new plan per message: a new mission start,
    in flight a rewrite of the mission. Only a change replans: the same positions from the other UE topic,
    or a ue_state with another stamp or other velocities."""
    graph = PlannerGraph(probe)
    state_pub = probe.node.create_publisher(PointCloud2, UE_STATE_TOPIC, LATCHED_QOS)
    moving = moving_layout(13)
    command = [executable("planner"), "--ros-args", "--params-file", str(PARAMS_FILE),
               "-p", f"mission_start_time:={START_S}", "-p", "coalesce_delay:=0.0",
               "-p", f"mcap_path:={tmp_path / 'run.mcap'}"]

    def plans_after(publish, count: int) -> None:
        publish()
        if count > len(graph.paths):
            graph.wait_paths(count)
        probe.spin_for(1.0)  # and no other plan comes
        assert len(graph.paths) == count, f"{len(graph.paths)} plans, expected {count}"

    with NodeProcess(command, tmp_path) as planner:
        static = Layout(mbs_xy=moving.mbs_xy, ue_xy=moving.ue_xy)
        plans_after(lambda: graph.publish(static), 1)
        plans_after(lambda: graph.publish(static), 1)  # both layouts again, bit for bit: no plan
        cloud = ue_state_cloud(moving.ue_xy, moving.ue_velocity, "map", START_NS)
        plans_after(lambda: state_pub.publish(cloud), 2)  # the same positions, now moving
        plans_after(lambda: state_pub.publish(cloud), 2)
        later = ue_state_cloud(moving.ue_xy, moving.ue_velocity, "map", START_NS + 8_000_000_000)
        plans_after(lambda: state_pub.publish(later), 3)  # another stamp: the positions hold 8 s later
        faster = ue_state_cloud(moving.ue_xy, 2.0 * moving.ue_velocity, "map", START_NS + 8_000_000_000)
        plans_after(lambda: state_pub.publish(faster), 4)
        plans_after(lambda: graph.ue_pub.publish(conv.xy_to_pose_array(moving.ue_xy, 2.0, "map", 0)), 5)  # static
        np.testing.assert_array_equal(conv.path_xy(graph.paths[4]), conv.path_xy(graph.paths[0]))
        moved = moving.mbs_xy.copy()
        moved[0, 0] += 1e-3
        plans_after(lambda: graph.mbs_pub.publish(conv.xy_to_pose_array(moved, 30.0, "map", 0)), 6)
        assert "unchanged" not in planner.output()  # a debug line, not an info one
        assert planner.stop() == 0


def check_deserialize(msg):
    from uav_cell_planner.ros.flight_log.codec import deserialize
    return deserialize(msg)


@contextmanager
def _planner_in_process(probe, mcap: Path, adapters: list) -> Iterator[tuple[PlannerNode, list, PlannerGraph]]:
    """A planner node with ``adapters`` on the probe's executor (mission start START_S, recording to
    ``mcap``): yields (node, the plan events it makes, the probe's graph); destroyed at the end."""
    node = PlannerNode(adapters=adapters, context=probe.node.context, parameter_overrides=[
        Parameter("mission_start_time", value=START_S), Parameter("mcap_path", value=str(mcap))])
    try:
        probe.executor.add_node(node)
        events: list = []
        node.plan_listeners.append(events.append)
        yield node, events, PlannerGraph(probe)
    finally:
        probe.executor.remove_node(node)
        node.destroy_node()


def test_check_names_a_missing_ue_state(tmp_path, probe, capsys):
    """--check fails by name when the ue_state cloud a plan used is not in the log."""
    moving = moving_layout(5)
    mcap = tmp_path / "run.mcap"
    with _planner_in_process(probe, mcap, [NodeRecorder]) as (_node, events, graph):
        graph.mbs_pub.publish(conv.xy_to_pose_array(moving.mbs_xy, 30.0, "map", 0))
        probe.node.create_publisher(PointCloud2, UE_STATE_TOPIC, LATCHED_QOS).publish(
            ue_state_cloud(moving.ue_xy, moving.ue_velocity, "map", 0))
        assert probe.spin_until(lambda: events, TIMEOUT)
    contents = read_log(mcap)
    assert check_log(contents).ok
    cut = tmp_path / "no_state.mcap"  # the same log without its /ue_state message
    qos = topic_qos(contents)
    rec = McapRecorder().open(cut)
    for topic, type_name in contents.topics().items():
        rec.add_topic(topic, type_name, qos[topic])
    for msg in contents.messages:
        if msg.topic != T.UE_STATE:
            rec.write(msg.topic, msg.type_name, msg.data, msg.log_time_ns, msg.publish_time_ns)
    rec.close()
    report = check_log(read_log(cut))
    assert not report.ok
    assert "ue_state of the plan not found in the log (sha256 mismatch)" in report.plans[0].describe()


class FlyingClock(SilentAdapter):
    """An adapter that says a flight of plan 1 is on its mission clock at ``t_s`` (the vehicle adapter's
    :class:`~uav_cell_planner.ros.adapter.FlightClock` role, without a vehicle): the node plans remainders."""

    def __init__(self, node):
        self.t_s: float | None = None

    def flight_clock(self):
        return None if self.t_s is None else (self.t_s, 1, 0.0)


def test_a_ue_state_in_flight_replans_the_rest_on_the_flown_mission_clock(probe, tmp_path, capsys):
    clocks: list[FlyingClock] = []
    mcap = tmp_path / "flight.mcap"

    def clock_factory(node):
        clocks.append(FlyingClock(node))
        return clocks[-1]

    first, second = moving_layout(21), moving_layout(22, speed_mps=5.0)
    with _planner_in_process(probe, mcap, [NodeRecorder, clock_factory]) as (node, events, graph):
        state_pub = probe.node.create_publisher(PointCloud2, UE_STATE_TOPIC, LATCHED_QOS)
        graph.mbs_pub.publish(conv.xy_to_pose_array(first.mbs_xy, 30.0, "map", 0))
        state_pub.publish(ue_state_cloud(first.ue_xy, first.ue_velocity, "map", 0))
        assert probe.spin_until(lambda: events, TIMEOUT)

        clocks[0].t_s = 50.0  # flying plan 1, 50 s into the mission; the UEs tracked at t = 50 s
        state_pub.publish(ue_state_cloud(second.ue_xy, second.ue_velocity, "map", START_NS + 50_000_000_000))
        assert probe.spin_until(lambda: len(events) == 2, TIMEOUT)
    rest = events[1]
    assert rest.continues == 1 and rest.mission_start_ns == START_NS
    step = int(np.ceil((50.0 + node.settings.replan_margin) / MISSION.delta - 1e-9))
    assert rest.plan.first_step == step
    # The core's remainder of the same layout, its positions holding at mission time 50 s.
    layout = Layout(mbs_xy=first.mbs_xy, ue_xy=second.ue_xy, ue_velocity=second.ue_velocity, time_s=50.0)
    flown = events[0].plan
    xy, velocity = flown.state_at(step * MISSION.delta)
    expected = Planner(MISSION, layout).plan_remainder("pf", from_step=step, from_cell=flown.cell_at(step),
                                                       start_xy=xy, start_velocity=velocity, smoothing="bezier",
                                                       mission=MISSION)
    np.testing.assert_array_equal(rest.plan.waypoints_xy, expected.waypoints_xy)
    times = sample_times(MISSION.duration, 1.0)
    np.testing.assert_array_equal(rest.trajectory.xy_m, joined_trajectory((flown, expected), times).xy_m)
    report = check_log(read_log(mcap))
    assert report.ok and len(report.plans) == 2, [p.describe() for p in report.plans] + report.problems


# --- layout_publisher ------------------------------------------------------------------------------

def test_layout_publisher_publishes_scenario_velocities_on_ue_state_and_one_ue_topic_at_a_time(probe, tmp_path):
    moving = moving_layout(7)
    save_scenario(Scenario(MISSION, moving), tmp_path / "moving.yaml")
    save_scenario(Scenario(MISSION, moving.frozen()), tmp_path / "static.yaml")
    node = LayoutPublisher(context=probe.node.context,
                           parameter_overrides=[Parameter("scenario", value=str(tmp_path / "moving.yaml"))])
    try:
        probe.executor.add_node(node)
        clouds = probe.collect(PointCloud2, UE_STATE_TOPIC, LATCHED_QOS)
        poses = probe.collect(PoseArray, UE_LAYOUT_TOPIC, LATCHED_QOS)
        assert probe.spin_until(lambda: clouds, TIMEOUT)
        state = read_ue_state(clouds[0], "map", UE_STATE_TOPIC)
        assert np.array_equal(state.xy, moving.ue_xy) and np.array_equal(state.velocity, moving.ue_velocity)
        assert state.stamp_ns == 0  # the file's positions hold at the mission start
        probe.spin_for(0.5)
        assert not poses, "a moving layout goes on ue_state only"

        assert node.set_parameters([Parameter("scenario", value=str(tmp_path / "static.yaml"))])[0].successful
        assert probe.spin_until(lambda: poses, TIMEOUT)
        np.testing.assert_array_equal(conv.layout_xy(poses[0], "map", UE_LAYOUT_TOPIC), moving.ue_xy)
        late = probe.collect(PointCloud2, UE_STATE_TOPIC, LATCHED_QOS)  # joins after the switch
        probe.spin_for(1.0)
        assert not late, "the moving layout's cloud must not reach a late joiner after the switch"
    finally:
        probe.executor.remove_node(node)
        node.destroy_node()


def test_layout_publisher_feeds_moving_ues_to_the_planner(probe, tmp_path):
    moving = moving_layout(8)
    scenario = tmp_path / "moving.yaml"
    save_scenario(Scenario(MISSION, moving), scenario)
    graph = PlannerGraph(probe)
    with NodeProcess([executable("layout_publisher"), "--ros-args", "-p", f"scenario:={scenario}"], tmp_path) as pub, \
            NodeProcess([executable("planner"), "--ros-args", "--params-file", str(PARAMS_FILE),
                         "-p", "coalesce_delay:=0.2"], tmp_path) as planner:
        graph.wait_paths(1)
        # mission start = time of planning; the cloud's stamp 0 places the UEs at the mission start
        np.testing.assert_array_equal(conv.path_xy(graph.paths[0]), core_flown(moving))
        assert planner.stop() == 0 and pub.stop() == 0


def test_a_random_layout_with_ue_speed_moves_and_keeps_the_seeds_positions(probe):
    from uav_cell_planner.ros.layout_publisher import layout_source

    source = layout_source({"seed": 3, "ues": 20, "ue_speed": 1.5})
    assert np.array_equal(source.layout.ue_xy, random_layout(3, 4, 20, MISSION.area).ue_xy)
    np.testing.assert_allclose(np.hypot(*source.layout.ue_velocity.T), 1.5, rtol=1e-12)
    assert layout_source({"seed": 3, "ues": 20}).layout.ue_velocity is None  # default 0: static, on ue_layout
    node = LayoutPublisher(context=probe.node.context, parameter_overrides=[Parameter("ue_speed", value=2.0)])
    try:
        probe.executor.add_node(node)
        clouds = probe.collect(PointCloud2, UE_STATE_TOPIC, LATCHED_QOS)
        assert probe.spin_until(lambda: clouds, TIMEOUT)
        got = read_ue_state(clouds[0], "map", UE_STATE_TOPIC)
        assert np.array_equal(got.velocity, layout_source({"ue_speed": 2.0}).layout.ue_velocity)
        refused = node.set_parameters([Parameter("ue_speed", value=-1.0)])[0]
        assert not refused.successful and "ue_speed must be >= 0" in refused.reason
    finally:
        probe.executor.remove_node(node)
        node.destroy_node()


def test_a_static_cloud_plans_as_its_posearray_and_checks(probe, tmp_path):
    """A cloud of x, y alone (or all velocities zero), stamped now, mission start = time of planning:
    the static plan of its positions, the mission start taken after planning as for a PoseArray."""
    lay = random_layout(41, 4, 60, MISSION.area)
    mcap = tmp_path / "static.mcap"
    node = PlannerNode(adapters=[NodeRecorder], context=probe.node.context,
                       parameter_overrides=[Parameter("mcap_path", value=str(mcap))])
    try:
        probe.executor.add_node(node)
        events: list = []
        node.plan_listeners.append(events.append)
        graph = PlannerGraph(probe)
        graph.mbs_pub.publish(conv.xy_to_pose_array(lay.mbs_xy, 30.0, "map", 0))
        stamp = node.get_clock().now().nanoseconds
        cloud = _cloud(XY, 16, [[{"x": x, "y": y} for x, y in lay.ue_xy.tolist()]])
        cloud.header.stamp.sec, cloud.header.stamp.nanosec = divmod(stamp, 10**9)
        probe.node.create_publisher(PointCloud2, UE_STATE_TOPIC, LATCHED_QOS).publish(cloud)
        assert probe.spin_until(lambda: events, TIMEOUT)
    finally:
        probe.executor.remove_node(node)
        node.destroy_node()
    assert not events[0].planner.layout.is_moving and events[0].mission_start_ns > stamp
    np.testing.assert_array_equal(events[0].trajectory.xy_m, core_flown(lay))
    report = check_log(read_log(mcap))
    assert report.ok and len(report.plans) == 1, [p.describe() for p in report.plans] + report.problems
