"""The MAVLink adapter in a real planner node (subprocess, DDS) against MAVSDK's autopilot (subprocess):
verified uploads of the core's mission on every plan, the WPL file and the MCAP records, on_service mode,
parameter validation, and no autopilot (a named failure, planning goes on)."""
from __future__ import annotations

import math
import os
import subprocess
import time
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray
from mcap_ros2.reader import read_ros2_messages
from nav_msgs.msg import Path as PathMsg
from pymavlink.dialects.v20 import common as mavlink
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from std_srvs.srv import Trigger

from mavlink_peers import ArduPilotStyleResponder, MavsdkAutopilot, free_port, ready_copter, same_items
from ros_helpers import NodeProcess, PlannerGraph, Probe, executable
from test_mavlink_cli import spy_on_session
from uav_cell_planner.core import DEFAULT_MISSION, Layout, Planner, random_layout
from uav_cell_planner.log import topics as T
from uav_cell_planner.mavlink.geodesy import DEFAULT_ORIGIN
from uav_cell_planner.mavlink.mission import mission_from_plan
from uav_cell_planner.ros.adapters.vehicle import (DIAGNOSTIC_NAME, MAVLINK_PARAMS, WPL_SUFFIX, config_from_values,
                                                    params_yaml_block)
from uav_cell_planner.mavlink.upload import DEFAULT_HEARTBEAT_TIMEOUT_S, DEFAULT_RETRIES, DEFAULT_TIMEOUT_S
from uav_cell_planner.mavlink.wpl import read_wpl
from uav_cell_planner.ros import conversions as conv
from uav_cell_planner.ros.interfaces import (DIAGNOSTICS_QOS, LATCHED_QOS, MBS_LAYOUT_TOPIC, PLANNER_NODE,
                                             UE_LAYOUT_TOPIC)

pytestmark = pytest.mark.timeout(120)

TIMEOUT = 20.0
MBS_XY = random_layout(1, 4, 40, DEFAULT_MISSION.area).mbs_xy  # fixed: a new layout only changes the UEs


def layout(seed: int) -> Layout:
    return Layout(mbs_xy=MBS_XY, ue_xy=random_layout(seed, 4, 40, DEFAULT_MISSION.area).ue_xy)


def core_items(seed: int) -> tuple:
    """The mission the core and the MAVLink library make for layout ``seed`` with the node's defaults."""
    plan = Planner(DEFAULT_MISSION, layout(seed)).plan("pf", smoothing="bezier")
    return mission_from_plan(plan, DEFAULT_ORIGIN).items


CONFIG = Path(__file__).resolve().parents[1] / "config" / "planner.yaml"


def test_defaults_come_from_the_library_and_config_holds_them():
    config = config_from_values({})
    assert not config.enabled and config.mode == "on_plan" and config.home_item
    assert config.origin == DEFAULT_ORIGIN  # the CLI's default origin
    assert (config.timeout_s, config.retries, config.heartbeat_timeout_s) == (
        DEFAULT_TIMEOUT_S, DEFAULT_RETRIES, DEFAULT_HEARTBEAT_TIMEOUT_S)
    assert params_yaml_block() in CONFIG.read_text(), "append: python -m uav_cell_planner.ros.adapters.vehicle"
    assert all(spec.description for spec in MAVLINK_PARAMS)


@pytest.mark.parametrize("values, words", [
    ({"mavlink_url": "udpout:127.0.0.1"}, "udpout:HOST:PORT"),
    ({"mavlink_url": "tcp:127.0.0.1:70000"}, "1..65535"),
    ({"origin_lon": 181.0}, "origin_lon"),
    ({"mavlink_timeout": 0.0}, "timeout_s"),
])
def test_invalid_values_are_refused_naming_them(values, words):
    with pytest.raises(ValueError, match=words):
        config_from_values(values)


def test_bad_mavlink_parameters_at_start_exit_2_with_one_line(tmp_path):
    done = subprocess.run([executable("planner"), "--ros-args", "-p", "mavlink_url:=serial0", "-p",
                           f"mcap_path:={tmp_path}/x.mcap"], capture_output=True, text=True, timeout=30)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines()[-1].startswith("planner: error: MAVLink URL"), done.stderr


def test_a_burst_of_upload_and_start_calls_is_answered_call_by_call(ros_context, tmp_path):
    """~/upload_mission and ~/start_mission keep every request (SERVICE_QOS), as ~/replan does: with
    the default service QoS (the last 10) the other callers of a burst waited forever."""
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    calls = 30
    burst = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=calls, reliability=ReliabilityPolicy.RELIABLE)
    probe = Probe(ros_context, "service_burst_probe")
    try:
        with NodeProcess([executable("planner"), "--ros-args", "-p", f"mcap_path:={tmp_path}/x.mcap"],
                         tmp_path) as node:
            for service, words in (("upload_mission", "mavlink_url is empty"), ("start_mission", "NO_LINK")):
                client = probe.node.create_client(Trigger, f"/{PLANNER_NODE}/{service}", qos_profile=burst)
                assert client.wait_for_service(TIMEOUT), node.output()
                futures = [client.call_async(Trigger.Request()) for _ in range(calls)]
                assert probe.spin_until(lambda: all(f.done() for f in futures), TIMEOUT), \
                    f"{sum(not f.done() for f in futures)} of {calls} {service} calls unanswered"
                assert all(not f.result().success and words in f.result().message for f in futures)
            assert node.stop() == 0
    finally:
        probe.close()


def test_wpl_path_follows_the_log():
    from uav_cell_planner.paths import log_file_for

    base = log_file_for("/logs/run.mcap", Path("/d/x.mcap"))
    assert base.with_name(base.stem + WPL_SUFFIX) == Path("/logs/run_mission.waypoints")
    assert log_file_for("", Path("/d/x.mcap")) is None


class Graph:
    """Layout publishers (latched) and collectors of the paths and of the adapter's diagnostics."""

    def __init__(self, probe: Probe) -> None:
        self.probe = probe
        node = probe.node
        self.pubs = {t: node.create_publisher(PoseArray, t, LATCHED_QOS) for t in (UE_LAYOUT_TOPIC, MBS_LAYOUT_TOPIC)}
        self.paths = probe.collect(PathMsg, "planned_path", LATCHED_QOS)
        self.statuses: list[tuple[float, object]] = []
        node.create_subscription(DiagnosticArray, T.DIAGNOSTICS, self._on_diagnostics, DIAGNOSTICS_QOS)
        self.upload = node.create_client(Trigger, f"/{PLANNER_NODE}/upload_mission")

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == DIAGNOSTIC_NAME:
                self.statuses.append((time.monotonic(), status))

    def publish(self, seed: int, mbs: bool = True) -> None:
        lay = layout(seed)
        if mbs:
            self.pubs[MBS_LAYOUT_TOPIC].publish(conv.xy_to_pose_array(lay.mbs_xy, 30.0, "map", 0))
        self.pubs[UE_LAYOUT_TOPIC].publish(conv.xy_to_pose_array(lay.ue_xy, 2.0, "map", 0))

    def status(self, state: str, plan: int | None = None):
        """The first diagnostic status in ``state`` (for plan ``plan``), with its arrival time."""
        for t, s in self.statuses:
            values = conv.diagnostic_values(s)
            if values["status"] == state and (plan is None or values["plan"] == str(plan)):
                return t, s, values
        return None

    def wait_status(self, state: str, plan: int | None, node: NodeProcess, timeout: float = TIMEOUT):
        assert self.probe.spin_until(lambda: self.status(state, plan) is not None, timeout), \
            f"no {state} status for plan {plan}: {[conv.diagnostic_values(s) for _, s in self.statuses[-3:]]}\n" \
            f"{node.output()}"
        return self.status(state, plan)


@pytest.fixture(scope="module")
def peer():
    p = MavsdkAutopilot("udp")
    yield p
    p.stop()


@pytest.fixture(scope="module")
def graph(ros_context):
    probe = Probe(ros_context, "mavlink_node_probe")
    yield Graph(probe)
    probe.close()


@pytest.fixture(scope="module")
def on_plan_run(graph, peer, tmp_path_factory):
    """A recording node in on_plan mode: layout 1 (published before it starts), then layout 2; SIGINT."""
    tmp = tmp_path_factory.mktemp("on_plan")
    mcap = tmp / "run.mcap"
    graph.publish(1)
    marks = [peer.mark()]
    with NodeProcess([executable("planner"), "--ros-args", "-p", f"mavlink_url:={peer.url}",
                      "-p", f"mcap_path:={mcap}"], tmp) as node:
        first = graph.wait_status("verified", 1, node)
        received = [peer.received_after(marks[0])]
        marks.append(peer.mark())
        graph.publish(2, mbs=False)
        assert graph.probe.spin_until(lambda: len(graph.paths) >= 2, TIMEOUT), node.output()
        second = graph.wait_status("verified", 2, node)
        received.append(peer.received_after(marks[1]))
        code = node.stop()
    uploading = [graph.status("uploading", plan) is not None for plan in (1, 2)]
    return {"mcap": mcap, "statuses": [first, second], "received": received, "code": code, "uploading": uploading,
            "output": node.output(), "paths": len(graph.paths)}


def test_every_plan_is_uploaded_and_verified_as_the_core_plans_it(on_plan_run):
    run = on_plan_run
    assert run["code"] == 0, run["output"]
    for seed, (_, status, values), got in zip((1, 2), run["statuses"], run["received"]):
        expected = core_items(seed)
        assert got is not None and same_items(got, expected), f"MAVSDK holds another mission for layout {seed}"
        assert status.level == b"\x00" and "verified" in status.message
        assert values["result"] == "SUCCESS" and values["items"] == str(len(expected)) and values["reason"] == ""
        assert float(values["upload_s"]) < 2.0 and float(values["readback_s"]) < 2.0 and int(values["retries"]) >= 0
    assert run["uploading"] == [True, True]  # shown while in flight
    assert run["paths"] == 2  # one plan per layout, so one upload each


def test_wpl_file_next_to_the_log_is_the_last_mission(on_plan_run):
    wpl = on_plan_run["mcap"].with_name("run" + WPL_SUFFIX)
    assert same_items(read_wpl(wpl), core_items(2))
    assert not list(wpl.parent.glob("*.tmp"))


def test_mcap_log_holds_the_items_sent_and_the_acks_received(on_plan_run):
    records: dict[str, list[dict]] = {}
    for m in read_ros2_messages(str(on_plan_run["mcap"]), topics=[T.MAVLINK_MISSION]):
        for status in m.ros_msg.status:
            records.setdefault(status.name, []).append(conv.diagnostic_values(status))
    sent = {(int(v["seq"]), int(v["x"]), int(v["y"])) for v in records["mavlink/sent/MISSION_ITEM_INT"]}
    for seed in (1, 2):
        assert {(it.seq, it.x, it.y) for it in core_items(seed)} <= sent
    assert any(v["type"] == "0" for v in records["mavlink/received/MISSION_ACK"])  # MAV_MISSION_ACCEPTED
    assert [v["status"] for v in records["mavlink/received/UPLOAD_RESULT"]] == ["SUCCESS", "SUCCESS"]
    assert len(records["mavlink/sent/MISSION_COUNT"]) >= 2 and "mavlink/sent/MISSION_CLEAR_ALL" in records


def test_on_service_mode_then_no_autopilot(graph, peer, on_plan_run, tmp_path):
    """on_service: nothing goes out until ~/upload_mission, which answers with the verified result. Then the
    URL is pointed at a port without an autopilot: a named failure within the heartbeat bound, planning goes on."""
    env_log = tmp_path / "ros_log"
    env = dict(os.environ, ROS_LOG_DIR=str(env_log), PYTHONUNBUFFERED="1")
    with NodeProcess([executable("planner"), "--ros-args", "-p", f"mavlink_url:={peer.url}",
                      "-p", "mavlink_upload:=on_service", "-p", "mcap_path:=\"\""], tmp_path, env=env) as node:
        graph.statuses.clear()
        paths_before = len(graph.paths)
        mark = peer.mark()
        assert graph.probe.spin_until(lambda: len(graph.paths) > paths_before, TIMEOUT), node.output()
        def waiting() -> list[dict]:
            return [v for _, s in graph.statuses if (v := conv.diagnostic_values(s))["latest_plan"] == "1"]

        assert graph.probe.spin_until(waiting, TIMEOUT), node.output()
        assert waiting()[0]["status"] == "idle" and waiting()[0]["verified_plan"] == "0"
        graph.probe.spin_for(1.0)
        assert not [e for e in peer.events[mark:] if e["event"] in ("mission", "clear_all")], "uploaded unasked"
        assert graph.status("uploading", None) is None

        # the service uploads the last plan and answers with the result
        assert graph.upload.wait_for_service(TIMEOUT)
        response = graph.probe.result(graph.upload.call_async(Trigger.Request()), TIMEOUT)
        assert response.success and "verified" in response.message, response.message
        assert same_items(peer.received_after(mark), core_items(2))
        wpl = list((env_log / "uav_cell_planner").glob("*" + WPL_SUFFIX))  # next to where the log would be
        assert len(wpl) == 1 and same_items(read_wpl(wpl[0]), core_items(2))

        # parameters are validated as a whole, refused with the reason
        params = AsyncParameterClient(graph.probe.node, PLANNER_NODE)
        assert params.wait_for_services(TIMEOUT)
        for bad, words in (([Parameter("mavlink_url", value="serial:/dev/ttyUSB0")], "udpout:HOST:PORT"),
                           ([Parameter("origin_lat", value=91.0)], "origin_lat"),
                           ([Parameter("mavlink_upload", value="always")], "on_plan"),
                           ([Parameter("mavlink_retries", value=1.5)], "integer")):
            refused = graph.probe.result(params.set_parameters_atomically(bad), TIMEOUT).result
            assert not refused.successful and words in refused.reason, refused.reason

        # a vehicle that refuses the mission: the service answers with the named reason
        vehicle = ArduPilotStyleResponder(nack=mavlink.MAV_MISSION_NO_SPACE)
        try:
            assert graph.probe.result(params.set_parameters_atomically(
                [Parameter("mavlink_url", value=vehicle.url)]), TIMEOUT).result.successful
            response = graph.probe.result(graph.upload.call_async(Trigger.Request()), TIMEOUT)
            assert not response.success and "ERROR_ACK:MAV_MISSION_NO_SPACE" in response.message, response.message
            _, status, values = graph.wait_status("failed", 1, node, timeout=5.0)
            assert status.level == b"\x02" and values["reason"] == "ERROR_ACK:MAV_MISSION_NO_SPACE"
        finally:
            vehicle.close()

        # no autopilot at the address: NO_HEARTBEAT within the configured bound, planning goes on (the
        # point-mass mission named: with auto the heartbeat is waited for while building, see below)
        dead = f"udpout:127.0.0.1:{free_port()}"
        accepted = graph.probe.result(params.set_parameters_atomically(
            [Parameter("mavlink_url", value=dead), Parameter("mavlink_upload", value="on_plan"),
             Parameter("mavlink_heartbeat_timeout", value=1.0), Parameter("mavlink_mission", value="point_mass")]),
            TIMEOUT).result
        assert accepted.successful, accepted.reason
        paths_before = len(graph.paths)
        graph.publish(3, mbs=False)
        assert graph.probe.spin_until(lambda: len(graph.paths) > paths_before, TIMEOUT), node.output()
        planned_at = time.monotonic()
        t_failed, status, values = graph.wait_status("failed", 2, node, timeout=5.0)  # this node's 2nd plan
        assert status.level == b"\x02" and values["reason"] == "NO_HEARTBEAT" and "NO_HEARTBEAT" in status.message
        assert t_failed - planned_at < 1.0 + 1.0, "failure reported later than the heartbeat bound + 1 s"
        assert not math.isnan(float(values["total_s"])) and float(values["total_s"]) < 1.5

        # still planning; a newer plan cancels the upload in flight (reported once, as cancelled)
        for seed in (4, 5):
            paths_before = len(graph.paths)
            graph.publish(seed, mbs=False)
            assert graph.probe.spin_until(lambda: len(graph.paths) > paths_before, TIMEOUT), node.output()
        _, status, values = graph.wait_status("failed", 4, node, timeout=5.0)
        assert values["uploads_cancelled"] == "1" and values["uploads_failed"] == "3", values  # + ERROR_ACK
        assert node.alive

        # an empty URL disables uploading
        assert graph.probe.result(params.set_parameters_atomically([Parameter("mavlink_url", value="")]),
                                  TIMEOUT).result.successful
        graph.wait_status("disabled", None, node, timeout=5.0)
        response = graph.probe.result(graph.upload.call_async(Trigger.Request()), TIMEOUT)
        assert not response.success and "disabled" in response.message
        assert node.stop() == 0


def test_the_node_flies_through_the_vehicle_session(ros_context, tmp_path, monkeypatch):
    """The node's vehicle adapter is a thin user of the same VehicleSession as the CLI (test_mavlink_cli.py):
    a planner in this process with only that adapter builds the vehicle-timed mission through the
    session, submits it (verified: the vehicle holds it), and ~/start_mission flies it through
    VehicleSession.fly, which reads it back again before the vehicle refuses GUIDED (named in the answer)."""
    from uav_cell_planner.mavlink.session import VehicleSession
    from uav_cell_planner.ros.adapters.vehicle import NodeVehicle
    from uav_cell_planner.ros.planner_node import PlannerNode

    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path))  # the mission files go next to the default log
    calls = spy_on_session(monkeypatch)
    peer = ready_copter()
    probe = Probe(ros_context, "session_probe")
    node = PlannerNode(adapters=[NodeVehicle], context=probe.node.context, parameter_overrides=[
        Parameter("mavlink_url", value=peer.url), Parameter("mavlink_mission", value="vehicle"),
        Parameter("mavlink_timeout", value=0.3), Parameter("mavlink_item_timeout", value=0.1)])
    try:
        probe.executor.add_node(node)
        graph = PlannerGraph(probe)
        graph.publish(layout(1))
        start = probe.node.create_client(Trigger, f"{node.get_fully_qualified_name()}/start_mission")
        assert start.wait_for_service(TIMEOUT)
        assert probe.spin_until(lambda: peer.uploads_completed >= 1, TIMEOUT), calls
        deadline = time.monotonic() + TIMEOUT
        while True:  # until the upload's read-back has verified it
            answer = probe.result(start.call_async(Trigger.Request()), TIMEOUT)
            if "NO_MISSION" not in answer.message or time.monotonic() > deadline:
                break
            probe.spin_for(0.2)
        assert not answer.success and "MODE_DENIED" in answer.message and "GUIDED" in answer.message, answer.message
        assert {cls for _, cls in calls} == {VehicleSession}
        names = [name for name, _ in calls if name != "limits"]
        assert names[:2] == ["build", "submit"] and names[-1] == "fly", names
        assert peer.request_lists == 2  # read back after the upload, and again by the flight
        wpl = list((tmp_path / "uav_cell_planner").glob("*" + WPL_SUFFIX))
        assert len(wpl) == 1 and same_items(peer.received, read_wpl(wpl[0]))  # the vehicle holds the mission built
    finally:
        probe.executor.remove_node(node)
        node.destroy_node()
        probe.close()
        peer.close()
