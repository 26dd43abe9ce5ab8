"""The recorder on a real planner node over DDS: layouts byte-identical, --check passes, SIGKILL loses < 1 s,
and a --publish replay into a fresh planner gives the same Path."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray
from mcap_ros2.reader import read_ros2_messages
from nav_msgs.msg import Path as PathMsg
from rcl_interfaces.msg import ParameterEvent
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader

from ros_helpers import NodeProcess, Probe, executable
from uav_cell_planner.core import DEFAULT_MISSION, random_layout
from uav_cell_planner.log import topics as T
from uav_cell_planner.ros.flight_log.check import check_log
from uav_cell_planner.ros.flight_log import parameter_events
from uav_cell_planner.log.reader import read_log
from uav_cell_planner.ros.flight_log.summary import summary_lines
from uav_cell_planner.ros import conversions as conv
from uav_cell_planner.ros.interfaces import DIAGNOSTICS_QOS, LATCHED_QOS

SCRIPT = Path(__file__).with_name("mcap_planner.py")
START_S = 1000.5
TIMEOUT = 20.0


@pytest.fixture
def probe(ros_context):
    p = Probe(ros_context, "mcap_probe")
    yield p
    p.close()


class Inputs:
    """Layout publishers plus raw collectors of what DDS delivers on the layout topics and the paths."""

    def __init__(self, probe: Probe) -> None:
        node = probe.node
        self.probe = probe
        self.pubs = {t: node.create_publisher(PoseArray, t, LATCHED_QOS) for t in (T.UE_LAYOUT, T.MBS_LAYOUT)}
        self.raw: dict[str, list[bytes]] = {t: [] for t in self.pubs}
        for topic in self.pubs:
            node.create_subscription(PoseArray, topic, self.raw[topic].append, LATCHED_QOS, raw=True)
        self.paths = probe.collect(PathMsg, T.PLANNED_PATH, LATCHED_QOS)
        self.diagnostics = probe.collect(DiagnosticArray, T.DIAGNOSTICS, DIAGNOSTICS_QOS)

    def publish(self, seed: int, frame_id: str = "map") -> None:
        layout = random_layout(seed, 4, 40, DEFAULT_MISSION.area)
        self.pubs[T.MBS_LAYOUT].publish(conv.xy_to_pose_array(layout.mbs_xy, 30.0, frame_id, 0))
        self.pubs[T.UE_LAYOUT].publish(conv.xy_to_pose_array(layout.ue_xy, 2.0, frame_id, 0))

    def wait(self, condition, what: str) -> None:
        assert self.probe.spin_until(condition, TIMEOUT), what


def _recording_planner(out: Path, log_dir: Path) -> NodeProcess:
    return NodeProcess([sys.executable, str(SCRIPT), "--ros-args", "-p", f"mcap_path:={out}",
                        "-p", f"mission_start_time:={START_S}"], log_dir)


@pytest.fixture(scope="module")
def recorded_run(ros_context, tmp_path_factory):
    """A recorded node run: layout A (before the node starts), a rejected layout, layout B; SIGINT."""
    tmp = tmp_path_factory.mktemp("node")
    probe = Probe(ros_context, "mcap_recorder_probe")
    inputs = Inputs(probe)
    out = tmp / "run.mcap"
    try:
        inputs.publish(1)
        with _recording_planner(out, tmp) as node:
            inputs.wait(lambda: len(inputs.paths) >= 1, f"no first plan: {node.output()}")
            inputs.publish(2, frame_id="odom")  # rejected by the node, still recorded
            inputs.wait(lambda: len(inputs.raw[T.UE_LAYOUT]) >= 2, "bad layout not seen")
            probe.spin_for(0.3)
            inputs.publish(3)
            inputs.wait(lambda: len(inputs.paths) >= 2, f"no second plan: {node.output()}")
            probe.spin_for(0.3)
            assert node.stop(signal.SIGINT) == 0, node.output()
            output = node.output()
    finally:
        raw = {t: list(v) for t, v in inputs.raw.items()}
        paths = list(inputs.paths)
        probe.close()
    return out, raw, paths, output


def test_node_log_read_by_rosbags_and_mcap_ros2_with_layouts_byte_identical(recorded_run):
    out, raw, _, output = recorded_run
    assert "Traceback" not in output and "recording the flight log to" in output
    recorded: dict[str, list[bytes]] = {}
    with AnyReader([out]) as reader:
        for connection, _, data in reader.messages():
            reader.deserialize(data, connection.msgtype)
            recorded.setdefault(connection.topic, []).append(bytes(data))
    for topic in (T.UE_LAYOUT, T.MBS_LAYOUT):
        assert recorded[topic] == raw[topic]  # what DDS delivered, byte for byte, including the rejected one
        assert len(raw[topic]) == 3
    decoded = [m for m in read_ros2_messages(str(out))]
    assert len(decoded) == sum(len(v) for v in recorded.values())
    assert {m.channel.topic for m in decoded} >= {T.UE_LAYOUT, T.PLANNED_PATH, T.DIAGNOSTICS, T.SIR_MAP,
                                                  T.LAYOUT_MARKERS, T.PARAMETERS, T.PLAN_INPUTS}


def test_node_log_passes_check_and_holds_the_published_paths(recorded_run):
    out, _, paths, _ = recorded_run
    contents = read_log(out)
    assert not contents.truncated  # SIGINT closed the file
    report = check_log(contents)
    # two plans (A, B), or one more if the node planned between B's two layouts under load
    assert report.ok and len(report.plans) >= 2, [p.describe() for p in report.plans] + report.problems
    recorded = [deserialize_message(m.data, PathMsg) for m in contents.on(T.PLANNED_PATH)]
    assert len(recorded) == len(report.plans)

    def key(path):
        return conv.path_stamps_ns(path).tobytes() + conv.path_xy(path).tobytes()
    assert {key(p) for p in paths} <= {key(p) for p in recorded}  # every path a subscriber got is in the log
    assert key(paths[-1]) == key(recorded[-1])
    params = [parameter_events.event_values(deserialize_message(m.data, ParameterEvent)) for m in contents.on(T.PARAMETERS)]
    assert params and params[0]["mission_start_time"] == START_S and params[0]["mcap_path"] == str(out)
    plan_lines = [line for line in summary_lines(contents) if line.strip().startswith("plan ")]
    assert len(plan_lines) == len(report.plans) and all("; diagnostics: J=" in line for line in plan_lines)


def test_plans_are_numbered_in_the_log_as_the_node_numbers_them(recorded_run):
    """Issue 10 item 8: the node logged "plan 1" for the record with plan_index 0."""
    out, _, _, output = recorded_run
    import re

    logged = [int(n) for n in re.findall(r"\] \[uav_cell_planner\]: plan (\d+): ", output)]
    recorded = [int(parameter_events.event_values(deserialize_message(m.data, ParameterEvent))["plan_index"])
                for m in read_log(out).on(T.PLAN_INPUTS)]
    assert logged and recorded == logged == list(range(1, len(logged) + 1))


def test_publish_start_offset_and_rate(recorded_run):
    out, _, _, _ = recorded_run
    records = read_log(out).on(T.PLAN_INPUTS)
    gap_s = (records[1].log_time_ns - records[0].log_time_ns) / 1e9
    base = [executable("uav-cell-replay"), str(out), "--publish", "--topics", T.PLAN_INPUTS, "--hold", "0",
            "--wait", "0"]  # nobody subscribes
    began = time.monotonic()
    run = subprocess.run(base + ["--rate", "0.5"], capture_output=True, text=True, timeout=60)
    elapsed = time.monotonic() - began
    assert run.returncode == 0 and f"published {len(records)} messages" in run.stdout, run.stderr
    assert elapsed >= gap_s / 0.5  # recorded spacing stretched by 1 / rate
    run = subprocess.run(base + ["--start-offset", f"{gap_s - 1e-3:.6f}"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0 and f"published {len(records) - 1} messages" in run.stdout, run.stderr


def test_publish_replay_into_a_fresh_planner_gives_the_same_path(recorded_run, probe, tmp_path):
    out, _, _, _ = recorded_run
    contents = read_log(out)
    last_recorded = deserialize_message(contents.on(T.PLANNED_PATH)[-1].data, PathMsg)
    paths = probe.collect(PathMsg, T.PLANNED_PATH, LATCHED_QOS)
    with NodeProcess([executable("planner"), "--ros-args", "-p", f"mission_start_time:={START_S}"], tmp_path) as node:
        replay = subprocess.run([executable("uav-cell-replay"), str(out), "--publish", "--rate", "4",
                                 "--topics", T.UE_LAYOUT, T.MBS_LAYOUT],  # waits for the planner
                                capture_output=True, text=True, timeout=60)
        assert replay.returncode == 0, replay.stderr
        assert "published 6 messages" in replay.stdout

        def same() -> bool:
            return bool(paths) and np.array_equal(conv.path_xy(paths[-1]), conv.path_xy(last_recorded))
        assert probe.spin_until(same, TIMEOUT), node.output()
        np.testing.assert_array_equal(conv.path_stamps_ns(paths[-1]), conv.path_stamps_ns(last_recorded))
        assert node.stop(signal.SIGINT) == 0


def test_sigkilled_node_keeps_everything_older_than_one_second(probe, tmp_path):
    inputs = Inputs(probe)
    out = tmp_path / "killed.mcap"
    inputs.publish(5)
    with _recording_planner(out, tmp_path) as node:
        inputs.wait(lambda: len(inputs.paths) >= 1, f"no plan: {node.output()}")
        probe.spin_for(2.2)  # diagnostics heartbeats at 1 Hz
        killed_ns = time.time_ns()
        assert node.stop(signal.SIGKILL) == -signal.SIGKILL
    contents = read_log(out)
    assert contents.truncated
    recorded_stamps = {conv.time_ns(deserialize_message(m.data, DiagnosticArray).header.stamp)
                       for m in contents.on(T.DIAGNOSTICS)}
    # The recorder records while the node is active (doc/ros.md, lifecycle): what it published
    # before its activation (autostart) is not in the file, by design.
    active = [d for d in inputs.diagnostics if any(conv.diagnostic_values(s).get("lifecycle_state") == "active"
                                                   for s in d.status)]
    seen_old = [conv.time_ns(d.header.stamp) for d in active if conv.time_ns(d.header.stamp) < killed_ns - 1_000_000_000]
    assert len(seen_old) >= 2
    assert set(seen_old) <= recorded_stamps
    assert len(contents.on(T.PLANNED_PATH)) == 1 and check_log(contents).ok


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_publish_loop_ends_cleanly_on_a_signal(recorded_run, ros_domain, sig):
    out, _, _, _ = recorded_run
    proc = subprocess.Popen([executable("uav-cell-replay"), str(out), "--publish", "--loop", "--rate", "20",
                             "--wait", "0", "--verbose"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline()  # the replay is publishing (under load its start takes seconds)
        time.sleep(0.5)
        os.killpg(proc.pid, sig)
        stdout, stderr = proc.communicate(timeout=10)
        stdout = first + stdout
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0 and "Traceback" not in stderr, stderr
    assert int(stdout.split("published ")[1].split()[0]) > 0
