"""The ``planner`` executable over real rclpy + DDS: layouts in, timed Path out, errors kept out.

Each test starts the executables as subprocesses (own process group, private ROS domain,
localhost discovery) and talks to them from a probe node in this process.
"""
from __future__ import annotations

import random
import signal
import threading
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Path as PathMsg
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.serialization import deserialize_message
from std_srvs.srv import Trigger

from ros_helpers import NodeProcess, PlannerGraph, Probe, SilentAdapter, executable
from uav_cell_planner.core import DEFAULT_MISSION, Layout, Mission, Planner, random_layout, sample_times
from uav_cell_planner.ros import conversions as conv
from uav_cell_planner.ros.interfaces import LATCHED_QOS, PLANNED_PATH_TOPIC, PLANNER_NODE, UE_LAYOUT_TOPIC
from uav_cell_planner.ros.planner_node import PlannerNode

pytestmark = pytest.mark.timeout(120)

PARAMS_FILE = Path(__file__).resolve().parents[1] / "config" / "planner.yaml"
START_S = 1000.5  # mission_start_time of the tests, s (exact in binary)
START_NS = 1_000_500_000_000
TIMEOUT = 20.0  # s, for anything that should take well under a second


@pytest.fixture
def probe(ros_context):
    p = Probe(ros_context)
    yield p
    p.close()


Graph = PlannerGraph  # the probe's side of the planner's interfaces (ros_helpers)

def core_flown(mission: Mission, layout: Layout, objective: str = "pf", period_s: float = 1.0):
    planner = Planner(mission, layout)
    plan = planner.plan(objective, "bezier")
    return plan, plan.trajectory(sample_times(mission.duration, period_s))


def check_path(path: PathMsg, mission: Mission, start_ns: int) -> None:
    """The conventions every planned Path must keep."""
    xy, stamps = conv.path_xy(path), conv.path_stamps_ns(path)
    assert path.header.frame_id == "map" and all(p.header.frame_id == "map" for p in path.poses)
    np.testing.assert_allclose(xy[0], mission.start, atol=1e-9)
    np.testing.assert_allclose(xy[-1], mission.goal, atol=1e-9)
    assert stamps[0] == start_ns
    assert stamps[-1] == start_ns + round(mission.duration * 1e9)  # exactly at the deadline
    assert (np.diff(stamps) > 0).all()
    assert conv.max_segment_speed(path) <= mission.v_max + 1e-9
    assert all(p.pose.position.z == mission.uav_height for p in path.poses)


def assert_equals_core(path: PathMsg, trajectory, start_ns: int) -> None:
    np.testing.assert_allclose(conv.path_xy(path), trajectory.xy_m, rtol=0, atol=1e-9)
    expected = start_ns + np.rint(trajectory.times_s * 1e9).astype(np.int64)
    np.testing.assert_array_equal(conv.path_stamps_ns(path), expected)
    heading_error = np.angle(np.exp(1j * (conv.path_yaws(path) - trajectory.headings_rad())))
    assert np.abs(heading_error).max() < 1e-9


def test_planner_node_plans_keeps_good_plans_and_refuses_bad_input(probe, tmp_path):
    graph = Graph(probe)
    layout_a = random_layout(11, 4, 100, DEFAULT_MISSION.area)
    layout_b = random_layout(12, 5, 80, DEFAULT_MISSION.area)
    graph.publish(layout_a)  # before the planner exists: only transient local QoS can deliver it
    # A 100 ms coalescing window (default 20 ms) keeps "one plan per burst" true on a loaded machine.
    command = [executable("planner"), "--ros-args", "--params-file", str(PARAMS_FILE),
               "-p", f"mission_start_time:={START_S}", "-p", "coalesce_delay:=0.1"]
    with NodeProcess(command, tmp_path) as planner:
        # --- the layout published before the start is planned on
        graph.wait_paths(1)
        mission = DEFAULT_MISSION
        plan_a, flown_a = core_flown(mission, layout_a)
        path_a = graph.paths[0]
        check_path(path_a, mission, START_NS)
        assert len(path_a.poses) == 241  # every output_period = 1 s over 240 s
        assert_equals_core(path_a, flown_a, START_NS)
        waypoints = graph.waypoints[0]
        check_path(waypoints, mission, START_NS)
        np.testing.assert_allclose(conv.path_xy(waypoints), plan_a.waypoints_xy, atol=1e-9)
        np.testing.assert_array_equal(conv.path_stamps_ns(waypoints) - START_NS,
                                      np.arange(mission.n_steps + 1) * 8 * 10**9)
        ok = graph.wait_status(0, DiagnosticStatus.OK, "plan 1")
        values = conv.diagnostic_values(ok)
        assert float(values["J"]) == pytest.approx(plan_a.objective_value, rel=1e-12)
        assert values["objective"] == "pf" and values["poses"] == "241" and values["last_error"] == ""
        evaluation = Planner(mission, layout_a).evaluate(plan_a.trajectory())
        assert float(values["smooth_capacity"]) == pytest.approx(evaluation.capacity, rel=1e-12)
        assert float(values["smooth_outage"]) == pytest.approx(evaluation.outage, rel=1e-12)
        assert 0 < float(values["planning_time_s"]) < 1.0

        # --- a new layout (a burst on both topics) gives one new plan, the core's
        graph.publish(layout_b)
        graph.wait_paths(2)
        probe.spin_for(0.3)
        assert len(graph.paths) == 2, "a burst of two layout messages must give one plan"
        _, flown_b = core_flown(mission, layout_b)
        assert_equals_core(graph.paths[1], flown_b, START_NS)
        assert not np.allclose(conv.path_xy(graph.paths[1]), conv.path_xy(path_a))

        # --- bad layouts: the node stays up, reports a WARN (plan B is still held and latched), keeps plan B
        nan_layout = conv.xy_to_pose_array(np.array([[10.0, 20.0], [np.nan, 5.0]]), 2.0, "map", 0)
        bad = [
            (conv.xy_to_pose_array(layout_b.ue_xy, 2.0, "odom", 0), "'odom'"),
            (nan_layout, "pose 1 has a non-finite position"),
            (conv.xy_to_pose_array(np.array([[500.0, 500.0], [1200.0, 10.0]]), 2.0, "map", 0), "outside the area"),
            (conv.xy_to_pose_array(np.zeros((0, 2)), 2.0, "map", 0), "empty PoseArray"),
        ]
        for msg, fragment in bad:
            since = len(graph.diagnostics)
            graph.ue_pub.publish(msg)
            status = graph.wait_status(since, DiagnosticStatus.WARN, fragment)
            assert fragment in conv.diagnostic_values(status)["last_error"]
            assert planner.alive
        probe.spin_for(0.3)
        assert len(graph.paths) == 2, "a rejected layout must not replace the plan"
        late = probe.collect(PathMsg, PLANNED_PATH_TOPIC, LATCHED_QOS)  # a fresh late subscriber
        assert probe.spin_until(lambda: late, TIMEOUT)
        assert_equals_core(late[0], flown_b, START_NS)
        assert "layout rejected" in planner.output()

        # --- an infeasible or invalid parameter change is refused with its reason, nothing applied
        client = AsyncParameterClient(probe.node, PLANNER_NODE)
        assert client.wait_for_services(TIMEOUT)
        refused = probe.result(client.set_parameters_atomically([Parameter("duration", value=72.0)]), TIMEOUT)
        assert not refused.result.successful
        assert "infeasible" in refused.result.reason and "72" in refused.result.reason
        refused = probe.result(client.set_parameters_atomically(
            [Parameter("duration", value=160.0), Parameter("delta", value=7.0)]), TIMEOUT)
        assert not refused.result.successful and "not a multiple of delta" in refused.result.reason
        refused = probe.result(client.set_parameters([Parameter("grid_step", value="abc")]), TIMEOUT)
        assert not refused.results[0].successful and "grid_step must be a number" in refused.results[0].reason
        current = probe.result(client.get_parameters(["duration", "delta", "grid_step"]), TIMEOUT)
        assert [v.double_value for v in current.values] == [240.0, 8.0, 100.0]
        described = probe.result(client.describe_parameters(["grid_step"]), TIMEOUT)  # `ros2 param describe`
        assert described.descriptors[0].type == Parameter.Type.DOUBLE.value, "a refused string changed the type"
        probe.spin_for(0.3)
        assert len(graph.paths) == 2, "a refused parameter change must not replan"

        # --- a valid change (an integer for a double is fine) replans, reusing the layout
        accepted = probe.result(client.set_parameters_atomically(
            [Parameter("duration", value=160), Parameter("objective", value="sum_rate")]), TIMEOUT)
        assert accepted.result.successful, accepted.result.reason
        types = probe.result(client.get_parameter_types(["duration"]), TIMEOUT)
        assert list(types.types) == [Parameter.Type.DOUBLE.value], "an integer set made duration an integer"
        graph.wait_paths(3)
        short = mission.replace(duration=160.0)
        _, flown_short = core_flown(short, layout_b, "sum_rate")
        check_path(graph.paths[2], short, START_NS)
        assert_equals_core(graph.paths[2], flown_short, START_NS)

        # --- ~/replan answers and republishes the same (deterministic) plan
        replan = probe.node.create_client(Trigger, f"/{PLANNER_NODE}/replan")
        assert replan.wait_for_service(TIMEOUT)
        answer = probe.result(replan.call_async(Trigger.Request()), TIMEOUT)
        assert answer.success and "sum_rate" in answer.message
        graph.wait_paths(4)
        assert_equals_core(graph.paths[3], flown_short, START_NS)

        # --- SIGINT ends it cleanly
        assert planner.stop(signal.SIGINT) == 0
        assert "Traceback" not in planner.output()


def test_layout_publisher_feeds_the_planner_and_sigterm_ends_both(probe, tmp_path):
    paths = probe.collect(PathMsg, PLANNED_PATH_TOPIC, LATCHED_QOS)
    layout_cmd = [executable("layout_publisher"), "--ros-args", "-p", "seed:=5", "-p", "mbs:=6", "-p", "ues:=50"]
    planner_cmd = [executable("planner"), "--ros-args", "-p", f"mission_start_time:={START_S}",
                   "-p", "objective:=p5", "-p", "output_period:=2.5"]
    with NodeProcess(layout_cmd, tmp_path) as publisher, NodeProcess(planner_cmd, tmp_path) as planner:
        assert probe.spin_until(lambda: paths, TIMEOUT), planner.output()
        _, flown = core_flown(DEFAULT_MISSION, random_layout(5, 6, 50, DEFAULT_MISSION.area), "p5", 2.5)
        assert len(paths[0].poses) == 97  # 0, 2.5, ..., 240 s
        check_path(paths[0], DEFAULT_MISSION, START_NS)
        assert_equals_core(paths[0], flown, START_NS)
        assert planner.stop(signal.SIGTERM) == 0
        assert publisher.stop(signal.SIGTERM) == 0
        assert "Traceback" not in planner.output() + publisher.output()


def test_infeasible_startup_parameters_exit_2_with_one_line(tmp_path, ros_domain):
    with NodeProcess([executable("planner"), "--ros-args", "-p", "duration:=72.0"], tmp_path) as planner:
        assert planner.wait(TIMEOUT) == 2
        lines = planner.output().strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("planner: error: mission infeasible: duration 72 s")


@pytest.mark.parametrize("ros_args, expected", [
    (["--params-file", "/nonexistent.yaml"],
     "bad ROS arguments: couldn't parse params file '--params-file /nonexistent.yaml': Error opening YAML file"),
    (["-p", "x:="], "bad ROS arguments: couldn't parse parameter override rule '-p x:='"),
    (["-r", "__ns:=uav1"], "bad ROS arguments: couldn't parse remap rule '-r __ns:=uav1'"),
    (["--log-level", "loud"], "bad ROS arguments: couldn't parse log level '--log-level loud'"),
])
def test_bad_ros_arguments_exit_2_with_one_line(tmp_path, ros_domain, ros_args, expected):
    """Issue 10 item 4: they ended in rcl's log line and an rclpy traceback, exit 1."""
    with NodeProcess([executable("planner"), "--ros-args", *ros_args], tmp_path) as planner:
        assert planner.wait(TIMEOUT) == 2
        lines = planner.output().strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"planner: error: {expected}"), lines


EXTENSION_SOURCE = '''
attached = []
closed = []

class Probe:
    def __init__(self, node):
        self.node = node
        attached.append(node)
        node.declare_parameter("probe_extension_flag", True)
    def on_plan(self, event):
        pass
    def on_message(self, record):
        pass
    def diagnostics(self):
        return []
    def close(self):
        closed.append(self.node.get_name())
'''


def test_adapter_seams_see_every_plan_and_every_message(probe, ros_context, tmp_path, monkeypatch):
    """In-process: what a MAVLink uploader or an MCAP recorder attached to the node receives."""
    (tmp_path / "probe_extension.py").write_text(EXTENSION_SOURCE)
    monkeypatch.syspath_prepend(str(tmp_path))
    import probe_extension

    node = PlannerNode(adapters=[probe_extension.Probe], context=ros_context,
                       parameter_overrides=[Parameter("mission_start_time", value=START_S)])
    try:
        assert probe_extension.attached == [node] and node.get_parameter("probe_extension_flag").value is True
        probe.executor.add_node(node)
        events, records = [], []
        node.plan_listeners.append(lambda event: 1 / 0)  # a broken adapter must not stop the others
        node.plan_listeners.append(events.append)
        node.message_hooks.append(records.append)
        graph = Graph(probe)
        wire: list[bytes] = []  # what raw subscribers of the probe receive
        probe.node.create_subscription(PoseArray, UE_LAYOUT_TOPIC, wire.append, LATCHED_QOS, raw=True)
        path_wire: list[bytes] = []
        probe.node.create_subscription(PathMsg, PLANNED_PATH_TOPIC, path_wire.append, LATCHED_QOS, raw=True)
        layout = random_layout(21, 4, 40, DEFAULT_MISSION.area)
        graph.publish(layout)
        assert probe.spin_until(lambda: events and graph.paths and wire and path_wire, TIMEOUT)
        event = events[0]
        assert event.sequence == 1 and event.mission_start_ns == START_NS and event.frame_id == "map"
        assert event.path_cdr == path_wire[0]  # the event holds exactly the bytes subscribers get
        assert event.path == graph.paths[0]  # (not serialize_message: rclpy leaves padding bytes unset)
        _, flown = core_flown(DEFAULT_MISSION, layout)
        np.testing.assert_array_equal(event.trajectory.xy_m, flown.xy_m)
        assert event.plan.objective_value == pytest.approx(Planner(DEFAULT_MISSION, layout).plan("pf").objective_value)

        inbound = {r.topic: r for r in records if r.inbound}
        sent_ue = conv.xy_to_pose_array(layout.ue_xy, 2.0, "map", 0)
        assert set(inbound) == {"/ue_layout", "/mbs_layout"}
        assert inbound["/ue_layout"].serialized == wire[0]  # the exact bytes received
        assert inbound["/ue_layout"].message == sent_ue
        assert inbound["/ue_layout"].type_name == "geometry_msgs/msg/PoseArray"
        outbound = [r for r in records if not r.inbound]
        assert {r.topic for r in outbound} >= {"/planned_path", "/waypoint_path", "/diagnostics"}
        for record in outbound:
            assert deserialize_message(record.serialized, type(record.message)) == record.message

        ok, message = node.replan()
        assert ok and len(events) == 2 and events[1].sequence == 2, message
    finally:
        probe.executor.remove_node(node)
        node.destroy_node()
    assert probe_extension.closed == [PLANNER_NODE]


def test_reward_tables_are_reused_when_only_the_deadline_or_objective_changes(probe, ros_context):
    node = PlannerNode(adapters=(), context=ros_context)  # mission start = time of planning
    try:
        probe.executor.add_node(node)
        events = []
        node.plan_listeners.append(events.append)
        graph = Graph(probe)
        before_ns = node.get_clock().now().nanoseconds
        graph.publish(random_layout(31, 4, 60, DEFAULT_MISSION.area))
        assert probe.spin_until(lambda: events, TIMEOUT)
        assert before_ns <= events[0].mission_start_ns <= node.get_clock().now().nanoseconds
        assert conv.path_stamps_ns(events[0].path)[0] == events[0].mission_start_ns

        changes = [[Parameter("duration", value=160.0)], [Parameter("objective", value="p5")],
                   [Parameter("uav_height", value=150.0)]]
        for change in changes:
            count = len(events)
            assert node.set_parameters_atomically(change).successful
            assert probe.spin_until(lambda: len(events) > count, TIMEOUT)
        first, short, p5, higher = events
        assert short.planner is first.planner and p5.planner is first.planner  # same tables, only the DP reran
        assert higher.planner is not first.planner  # the radio changed: a new planner
        assert short.plan.mission.n_steps == 20 and p5.plan.objective == "p5"
        assert {p.pose.position.z for p in higher.path.poses} == {150.0}
    finally:
        probe.executor.remove_node(node)
        node.destroy_node()


def test_waiting_and_failed_plans_report_and_keep_the_latched_plan(probe, ros_context):
    node = PlannerNode(adapters=(), context=ros_context)
    try:
        ok, message = node.replan()
        assert not ok and message == "waiting for ue_layout and mbs_layout"
        assert node.diagnostic_status().level == DiagnosticStatus.WARN
        probe.executor.add_node(node)
        events = []
        node.plan_listeners.append(events.append)
        graph = Graph(probe)
        graph.publish(random_layout(41, 4, 60, DEFAULT_MISSION.area))
        assert probe.spin_until(lambda: events and graph.paths, TIMEOUT)
        # A smaller area is a valid mission, but the layout no longer fits in it: the plan fails.
        change = [Parameter("area", value=[0.0, 0.0, 500.0, 500.0]), Parameter("goal", value=[500.0, 500.0])]
        assert node.set_parameters_atomically(change).successful
        status = graph.wait_status(0, DiagnosticStatus.WARN, "outside the area")  # a valid plan is still held
        assert "cannot plan, keeping the last plan" in conv.diagnostic_values(status)["last_error"]
        assert not any(s.level == DiagnosticStatus.ERROR for s in graph.planner_statuses())
        assert len(events) == 1 and node.last_plan is events[0]
        late = probe.collect(PathMsg, PLANNED_PATH_TOPIC, LATCHED_QOS)
        assert probe.spin_until(lambda: late, TIMEOUT)
        assert late[0] == events[0].path
    finally:
        probe.executor.remove_node(node)
        node.destroy_node()


def test_setting_an_unchanged_value_does_not_replan(probe, ros_context):
    """Issue 10 item 5: `ros2 param set ... duration 240.0` on 240 replanned with a new mission start."""
    node = PlannerNode(adapters=(), context=ros_context)  # mission start = time of planning
    try:
        probe.executor.add_node(node)
        events = []
        node.plan_listeners.append(events.append)
        Graph(probe).publish(random_layout(51, 4, 40, DEFAULT_MISSION.area))
        assert probe.spin_until(lambda: events, TIMEOUT)
        for change in ([Parameter("duration", value=240)], [Parameter("duration", value=240.0)],
                       [Parameter("objective", value="pf")], [Parameter("area", value=[0, 0, 1000, 1000])],
                       [Parameter("duration", value=240.0), Parameter("delta", value=8)]):
            assert node.set_parameters_atomically(change).successful
        probe.spin_for(0.3)  # 15 coalescing delays
        assert len(events) == 1, "a parameter set to the value it has must not replan"
        assert node.set_parameters_atomically([Parameter("duration", value=160)]).successful
        assert probe.spin_until(lambda: len(events) == 2, TIMEOUT)
        assert events[1].plan.mission.duration == 160.0
    finally:
        probe.executor.remove_node(node)
        node.destroy_node()


def test_a_rejected_input_is_an_error_only_while_no_plan_is_held(probe, ros_context):
    """Issue 10 item 8 / issue 11 item 6: ERROR while a valid plan was still held; WARN is the convention."""
    node = PlannerNode(adapters=(), context=ros_context)
    try:
        probe.executor.add_node(node)
        graph = Graph(probe)
        odom = conv.xy_to_pose_array(np.array([[10.0, 20.0]]), 2.0, "odom", 0)
        graph.ue_pub.publish(odom)  # no plan yet: nothing valid is held
        status = graph.wait_status(0, DiagnosticStatus.ERROR, "'odom'")
        assert conv.diagnostic_values(status)["plans"] == "0"
        graph.publish(random_layout(61, 4, 40, DEFAULT_MISSION.area))
        graph.wait_status(0, DiagnosticStatus.OK, "plan 1")
        since = len(graph.diagnostics)
        graph.ue_pub.publish(odom)
        status = graph.wait_status(since, DiagnosticStatus.WARN, "'odom'")
        assert "layout rejected, keeping the last good one" in conv.diagnostic_values(status)["last_error"]
        assert node.last_plan is not None
    finally:
        probe.executor.remove_node(node)
        node.destroy_node()


def test_use_sim_time_without_a_clock_waits_for_it_and_says_so(probe, ros_context):
    """Issue 10 item 3: with use_sim_time:=true and no /clock the node planned at once with mission start 0."""
    from builtin_interfaces.msg import Time
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    node = PlannerNode(adapters=(), context=ros_context, parameter_overrides=[Parameter("use_sim_time", value=True)])
    clock_pub = probe.node.create_publisher(Clock, "/clock",
                                            QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
    try:
        probe.executor.add_node(node)
        events = []
        node.plan_listeners.append(events.append)
        graph = Graph(probe)
        graph.publish(random_layout(71, 4, 40, DEFAULT_MISSION.area))
        status = graph.wait_status(0, DiagnosticStatus.WARN, "waiting for /clock")
        assert "use_sim_time is true" in status.message
        probe.spin_for(0.5)
        assert not events, "planned without a clock: the mission would start at ROS time 0"
        ok, message = node.replan()  # ~/replan says the same
        assert not ok and message.startswith("waiting for /clock")
        sim_ns = 1_234 * 10**9
        assert probe.spin_until(lambda: clock_pub.publish(Clock(clock=Time(sec=1_234))) or events, TIMEOUT)
        assert events[0].mission_start_ns == sim_ns
        assert conv.path_stamps_ns(events[0].path)[0] == sim_ns
        graph.wait_status(0, DiagnosticStatus.OK, "plan 1")
    finally:
        probe.executor.remove_node(node)
        node.destroy_node()
        probe.node.destroy_publisher(clock_pub)


def _handles_sigterm(pid: int) -> bool:
    """True once process ``pid`` catches SIGTERM (its SigCgt mask): the entry point's first line has run."""
    try:
        with open(f"/proc/{pid}/status") as status:
            mask = next(int(line.split()[1], 16) for line in status if line.startswith("SigCgt:"))
    except (OSError, StopIteration):
        return False
    return bool(mask & (1 << (signal.SIGTERM - 1)))


def test_sigint_or_sigterm_at_any_moment_exits_0_without_traceback(probe, tmp_path):
    """Issue 10 item 1: a stop while publishing on the invalidated context, or while spin built its wait set,
    raised RCLError (exit 1); one during the imports gave a KeyboardInterrupt traceback or a kill by SIGTERM.

    Stops at random moments from the entry point's first line (before that, only the interpreter's own
    start-up runs, ~30 ms, which no program can handle) through the imports, rclpy.init, the node's
    construction, the first plans, while layouts keep arriving every 30 ms (MCAP log recording); then
    the same signal again while it shuts down (NodeProcess.stop), as a second Ctrl-C would.
    """
    graph = Graph(probe)
    layouts = [random_layout(80 + k, 4, 200, DEFAULT_MISSION.area) for k in range(3)]
    done = threading.Event()

    def feed() -> None:  # a new layout every 30 ms: the node plans again and again while it is stopped
        k = 0
        while not done.wait(0.03):
            graph.publish(layouts[k % len(layouts)])
            k += 1

    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    def command(log: str) -> list[str]:
        return [executable("planner"), "--ros-args", "-p", "coalesce_delay:=0.0", "-p", f"mcap_path:={tmp_path / log}"]

    try:
        with NodeProcess(command("warm_up.mcap"), tmp_path) as warm_up:  # time to the first plan, here and now
            began = time.monotonic()
            assert probe.spin_until(lambda: "plan 1:" in warm_up.output(), TIMEOUT), warm_up.output()
            first_plan_s = time.monotonic() - began
            assert warm_up.stop(signal.SIGTERM) == 0
        rng = random.Random(1)
        phases = {"before ready": 0, "after the first plan": 0}
        for run in range(12):  # two planners at a time (more load, half the time): 24 stops
            planners = [NodeProcess(command(f"run{run}_{k}.mcap"), tmp_path) for k in range(2)]
            stops, after_plan = [], []
            for k, planner in enumerate(planners):
                deadline = time.monotonic() + TIMEOUT
                while not _handles_sigterm(planner.process.pid) and planner.alive:
                    assert time.monotonic() < deadline, "the entry point never installed its handlers"
                    time.sleep(0.001)
                sig = (signal.SIGINT, signal.SIGTERM)[(run + k) % 2]
                stops.append((time.monotonic() + rng.uniform(0.0, min(1.5 * first_plan_s, 2.0)), sig, planner))
                if run % 3 == 2 and k == 1:  # this one while it plans on: however slow the machine is today
                    after_plan.append(stops.pop())
            for when, sig, planner in sorted(stops, key=lambda s: s[0]):
                time.sleep(max(0.0, when - time.monotonic()))
                planner._signal_group(sig)
            for _when, sig, planner in after_plan:
                assert probe.spin_until(lambda: "plan 1:" in planner.output(), TIMEOUT), planner.output()
                time.sleep(rng.uniform(0.0, 0.3))
                planner._signal_group(sig)
            stops += after_plan
            for _when, sig, planner in stops:
                code, output = planner.stop(sig), planner.output()
                assert code == 0 and "Traceback" not in output, (
                    f"run {run}: {sig.name} at a random moment: exit {code}\n{output[-3000:]}")
                phases["before ready"] += "ready:" not in output
                phases["after the first plan"] += "plan 1:" in output
        assert all(phases.values()), f"the stops did not cover the phases: {phases}"
    finally:
        done.set()
        feeder.join(5.0)


def test_under_a_namespace_the_params_file_applies_and_the_log_records_the_resolved_topics(probe, tmp_path):
    """Issue 10 item 6: under -r __ns:=/uav1 config/planner.yaml (keyed by the node name) was silently not
    applied, and the log recorded the topics under the root namespace."""
    from uav_cell_planner.cli.replay import main as replay
    from uav_cell_planner.log import topics as T
    from uav_cell_planner.log.reader import read_log

    params = tmp_path / "planner.yaml"  # the shipped file with one value changed
    text = PARAMS_FILE.read_text()
    assert "\n    output_period: 1.0\n" in text
    params.write_text(text.replace("\n    output_period: 1.0\n", "\n    output_period: 2.5\n"))
    log = tmp_path / "uav1.mcap"
    ue_pub = probe.node.create_publisher(PoseArray, "/uav1/ue_layout", LATCHED_QOS)
    mbs_pub = probe.node.create_publisher(PoseArray, "/uav1/mbs_layout", LATCHED_QOS)
    paths = probe.collect(PathMsg, "/uav1/planned_path", LATCHED_QOS)
    layout = random_layout(91, 4, 40, DEFAULT_MISSION.area)
    mbs_pub.publish(conv.xy_to_pose_array(layout.mbs_xy, 30.0, "map", 0))
    ue_pub.publish(conv.xy_to_pose_array(layout.ue_xy, 2.0, "map", 0))
    command = [executable("planner"), "--ros-args", "-r", "__ns:=/uav1", "--params-file", str(params),
               "-p", f"mission_start_time:={START_S}", "-p", f"mcap_path:={log}"]
    with NodeProcess(command, tmp_path) as planner:
        assert probe.spin_until(lambda: paths, TIMEOUT), planner.output()
        assert len(paths[0].poses) == 97, "output_period 2.5 s of the params file was not applied"
        assert planner.stop(signal.SIGINT) == 0
    contents = read_log(log)
    recorded = set(contents.topics())
    assert {"/uav1/ue_layout", "/uav1/mbs_layout", "/uav1/planned_path", "/uav1/waypoint_path",
            "/uav1/uav_cell_planner/parameters", "/uav1/uav_cell_planner/plan_inputs", "/diagnostics",
            "/uav1/layout_markers", "/uav1/sir_map", "/uav1/mavlink/mission", "/uav1/vehicle_pose",
            "/uav1/planned_pose", "/uav1/flight_progress"} == recorded
    assert contents.topic(T.PLANNED_PATH) == "/uav1/planned_path" and len(contents.on(T.PLANNED_PATH)) == 1
    assert replay([str(log), "--check"]) == 0


def test_the_layouts_held_change_only_on_a_different_layout_or_origin():
    """The node's layout inputs on their own (no node): a republished layout changes nothing; the same UE
    positions from ``ue_state`` (moving) or after it from ``ue_layout`` (static) do; a bad one is refused."""
    from rclpy.serialization import serialize_message

    from uav_cell_planner.core import ScenarioError
    from uav_cell_planner.ros.interfaces import MBS_LAYOUT_TOPIC, UE_STATE_TOPIC
    from uav_cell_planner.ros.layout_inputs import LayoutInputs
    from uav_cell_planner.ros.ue_state import ue_state_cloud

    area = DEFAULT_MISSION.area
    layout = random_layout(7, 3, 10, area)
    poses = serialize_message(conv.xy_to_pose_array(layout.ue_xy, 30.0, "map", 0))
    velocity = np.full((10, 2), 1.5)
    state = serialize_message(ue_state_cloud(layout.ue_xy, velocity, "map", 5))
    held = LayoutInputs()
    assert held.missing() == [UE_LAYOUT_TOPIC, MBS_LAYOUT_TOPIC] and held.ue is None and held.mbs is None
    for topic, data, changed in [(UE_LAYOUT_TOPIC, poses, True), (UE_LAYOUT_TOPIC, poses, False),
                                 (UE_STATE_TOPIC, state, True), (UE_STATE_TOPIC, state, False),
                                 (UE_LAYOUT_TOPIC, poses, True)]:
        xy, did = held.accept(topic, data, "map", area)
        assert did is changed
        np.testing.assert_array_equal(held.ue, layout.ue_xy)
        np.testing.assert_array_equal(xy, layout.ue_xy)
        moving = topic == UE_STATE_TOPIC
        assert (held.ue_motion is not None and held.ue_motion[0] is held.ue) is moving
    later = serialize_message(ue_state_cloud(layout.ue_xy, velocity, "map", 6))  # another stamp: a change
    assert held.accept(UE_STATE_TOPIC, later, "map", area)[1] and held.ue_motion[2] == 6
    mbs = serialize_message(conv.xy_to_pose_array(layout.mbs_xy, 30.0, "map", 0))
    assert held.accept(MBS_LAYOUT_TOPIC, mbs, "map", area)[1] and held.missing() == []
    before = held.ue
    with pytest.raises(ScenarioError):
        held.accept(UE_LAYOUT_TOPIC, serialize_message(conv.xy_to_pose_array(layout.ue_xy, 30.0, "odom", 0)),
                    "map", area)
    outside = layout.ue_xy + [area[2] + 1.0, 0.0]
    with pytest.raises(ScenarioError):
        held.accept(UE_LAYOUT_TOPIC, serialize_message(conv.xy_to_pose_array(outside, 30.0, "map", 0)), "map", area)
    assert held.ue is before
    held.clear()
    assert held.missing() == [UE_LAYOUT_TOPIC, MBS_LAYOUT_TOPIC] and held.ue_motion is None


class SettableFlightClock(SilentAdapter):
    """An adapter in the vehicle adapter's FlightClock role: ``clock`` is what ``flight_clock()`` says."""

    def __init__(self, node):
        self.clock = None
        self.flying = None  # what flying_plan() says: the plan a flight prepares or flies

    def flight_clock(self):
        return self.clock

    def flying_plan(self):
        return self.flying


@contextmanager
def node_with_flight_clock(probe, ros_context, seed: int) -> Iterator[tuple[PlannerNode, SettableFlightClock, list]]:
    """A planner on the probe's executor whose only adapter is a :class:`SettableFlightClock`, its first
    plan (of ``random_layout(seed, 4, 40)``) received: yields (node, its flight clock, the plan events)."""
    clocks = []

    def factory(node):
        clocks.append(SettableFlightClock(node))
        return clocks[-1]

    node = PlannerNode(adapters=[factory], context=ros_context,
                       parameter_overrides=[Parameter("mission_start_time", value=START_S)])
    try:
        probe.executor.add_node(node)
        events: list = []
        node.plan_listeners.append(events.append)
        Graph(probe).publish(random_layout(seed, 4, 40, DEFAULT_MISSION.area))
        assert probe.spin_until(lambda: events, TIMEOUT)
        yield node, clocks[0], events
    finally:
        probe.executor.remove_node(node)
        node.destroy_node()


def test_in_flight_rests_chain_on_the_flown_plans_clock_through_the_core_replanning_state(probe, ros_context):
    """Rests of rests: each continues the plan the flight says it flies, from the first step boundary after
    now + replan_margin and the earliest switch, and after that plan's first step; planned_path joins them."""
    from uav_cell_planner.core import joined_trajectory

    with node_with_flight_clock(probe, ros_context, 41) as (node, flight, events):
        margin, delta = node.settings.replan_margin, DEFAULT_MISSION.delta
        first_rest = int(np.ceil((50.0 + margin) / delta - 1e-9))
        for clock, continues, step in [
            ((50.0, 1, 0.0), 1, first_rest),  # plan 2: a rest of plan 1
            ((50.0, 2, 0.0), 2, first_rest + 1),  # plan 3: plan 2 swapped in early: after its first step
            ((60.0, 2, 130.0), 2, 17),  # plan 4: the earliest switch (130 s) comes after now + margin
        ]:
            flight.clock = clock
            ok, message = node.replan()
            assert ok, message
            event = events[-1]
            assert event.continues == continues and event.plan.first_step == step, message
            assert event.mission_start_ns == START_NS and f"the rest from step {step}" in message
        chain = (events[0].plan, events[1].plan, events[3].plan)  # plan 4 continues plan 2's chain
        times = sample_times(DEFAULT_MISSION.duration, node.settings.output_period)
        np.testing.assert_array_equal(events[3].trajectory.xy_m, joined_trajectory(chain, times).xy_m)
        flight.clock = (239.0, 2, 0.0)
        ok, message = node.replan()
        assert not ok and "past the deadline T = 240 s" in message and node.last_plan is events[3]
        flight.clock = (50.0, 99, 0.0)  # a plan the node does not hold: a whole new mission
        ok, message = node.replan()
        assert ok and events[-1].continues == 0 and events[-1].plan.first_step == 0, message


def test_the_planner_diagnostic_name_of_the_interfaces_is_the_one_the_node_publishes(ros_context):
    """Issue 20 defect 9: ``PLANNER_DIAGNOSTIC`` in ros/interfaces.py was unused and said
    ``uav_cell_planner`` while the node published ``uav_cell_planner: planner``."""
    from uav_cell_planner.ros.interfaces import PLANNER_DIAGNOSTIC

    node = PlannerNode(adapters=(), context=ros_context)
    try:
        assert node.diagnostic_status().name == PLANNER_DIAGNOSTIC == "uav_cell_planner: planner"
    finally:
        node.destroy_node()


def test_a_flight_of_plan_1_is_continued_however_many_plans_come_before_a_swap(probe, ros_context):
    """Issue 19 item 4: the node holds PLAN_HISTORY plans; after that many rests planned while plan 1 still
    flies (none swapped in), plan 1's chain was forgotten and the node silently planned a whole new mission
    from step 0 while the vehicle flew plan 1. Now every rest continues plan 1, on its mission clock."""
    from uav_cell_planner.core.replan_state import PLAN_HISTORY

    with node_with_flight_clock(probe, ros_context, 42) as (node, flight, events):
        flight.clock = (50.0, 1, 0.0)  # plan 1 flies; no rest is ever swapped in
        for _ in range(PLAN_HISTORY + 3):
            ok, message = node.replan()
            assert ok, message
            event = events[-1]
            assert event.continues == 1 and event.plan.first_step > 0, (event.sequence, message)
            assert event.mission_start_ns == START_NS


def test_the_plan_a_flight_started_on_is_continued_after_many_whole_plans_in_its_run_up(probe, ros_context):
    """Issue 19, found with a 1 Hz stream: while a flight of plan 1 prepares (no mission clock yet),
    every new layout makes a whole plan; more than PLAN_HISTORY of them forgot plan 1, and once the
    clock ran the node planned whole missions (``no_flight``) while the vehicle flew plan 1. The
    flight's plan (``flying_plan()``) is now kept, so its rests continue it."""
    from uav_cell_planner.core.replan_state import PLAN_HISTORY

    with node_with_flight_clock(probe, ros_context, 42) as (node, flight, events):
        flight.flying = 1  # plan 1 is being prepared: take-off and run-up, no mission clock
        for _ in range(PLAN_HISTORY + 3):
            ok, message = node.replan()
            assert ok, message
            assert events[-1].continues == 0  # whole plans: no flight clock yet
        flight.clock = (50.0, 1, 0.0)  # the mission clock runs, on plan 1
        ok, message = node.replan()
        assert ok, message
        assert events[-1].continues == 1 and events[-1].plan.first_step > 0, message
