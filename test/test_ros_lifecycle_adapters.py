"""Issue 11 item 4 (the rest): the lifecycle transitions manage the adapters; issue 10 item 19 (one
parameter snapshot at the start of a log); /diagnostics say what the vehicle holds from the read-back.

A real ``planner`` (subprocess, DDS) with its default adapters, a real MAVLink peer
(:class:`mavlink_peers.ArduPilotStyleResponder`, pymavlink) and real MCAP readers (``mcap`` and
``mcap_ros2``): while the node is not active no MAVLink message reaches the peer and no MCAP file is
open; deactivate leaves a finalised file (with its summary) that a reader reads at once, and the
next activate opens the link and a new file again, which holds the layout received while inactive.
"""
from __future__ import annotations

import signal
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray
from lifecycle_msgs.msg import Transition
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages
from rcl_interfaces.msg import ParameterEvent
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.serialization import deserialize_message
from std_srvs.srv import Trigger

from mavlink_peers import ArduPilotStyleResponder
from ros_helpers import NodeProcess, PlannerGraph, Probe, executable
from test_ros_lifecycle import Lifecycle
from uav_cell_planner.core import DEFAULT_MISSION, Layout, random_layout
from uav_cell_planner.log import topics as T
from uav_cell_planner.log.check import check_log
from uav_cell_planner.log.reader import read_log
from uav_cell_planner.ros.adapters import vehicle as node_vehicle
from uav_cell_planner.ros import conversions as conv
from uav_cell_planner.ros.interfaces import DIAGNOSTICS_QOS, DIAGNOSTICS_TOPIC, PLANNER_NODE
from uav_cell_planner.ros.parameters import PLANNER_PARAMS

pytestmark = pytest.mark.timeout(180)

TIMEOUT = 20.0
#: How long "the peer hears nothing" is watched, s (our GCS heartbeat goes out at 1 Hz on an open link).
SILENT_S = 2.5
NODE = f"/{PLANNER_NODE}"
#: Fast protocol timeouts for a peer on 127.0.0.1 (a failed upload ends within a few seconds).
FAST = ["-p", "mavlink_timeout:=0.3", "-p", "mavlink_item_timeout:=0.1", "-p", "mavlink_retries:=1",
        "-p", "mavlink_heartbeat_timeout:=3.0"]


@pytest.fixture
def probe(ros_context):
    p = Probe(ros_context, "lifecycle_adapters_probe")
    yield p
    p.close()


class Vehicle:
    """The probe's view of ``uav_cell_planner: mavlink`` on /diagnostics."""

    def __init__(self, probe: Probe) -> None:
        self.probe = probe
        self.values: list[tuple[str, dict[str, str]]] = []  # (message, values) in arrival order
        probe.node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on, DIAGNOSTICS_QOS)

    def _on(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == node_vehicle.DIAGNOSTIC_NAME:
                self.values.append((status.message, conv.diagnostic_values(status)))

    def wait(self, since: int = 0, **expected: str) -> tuple[str, dict[str, str]]:
        """The first status from index ``since`` on with the ``expected`` values."""
        def found():
            return next(((m, v) for m, v in self.values[since:] if all(v.get(k) == e for k, e in expected.items())),
                        None)
        assert self.probe.spin_until(lambda: found() is not None, TIMEOUT), (
            f"no mavlink diagnostics with {expected}; last: {self.values[-2:]}")
        return found()


def heard_during(peer: ArduPilotStyleResponder, probe: Probe, seconds: float) -> list[str]:
    """The MAVLink message types the peer received while the probe spun for ``seconds``."""
    mark = len(peer.heard)
    probe.spin_for(seconds)
    return [kind for _, kind in peer.heard[mark:]]


def finalised(path: Path) -> dict[str, int]:
    """Read ``path`` with mcap's reader: it must have its summary (a finalised file); messages per topic."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None, f"{path} has no summary: not finalised"
        counts: dict[str, int] = {}
        for _, channel, _ in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    assert sum(counts.values()) == summary.statistics.message_count
    assert len(list(read_ros2_messages(str(path)))) == summary.statistics.message_count  # every message decodes
    return counts


def parameter_snapshots(path: Path) -> list[dict]:
    return [T.event_values(deserialize_message(m.data, ParameterEvent)) for m in read_log(path).on(T.PARAMETERS)]


def all_parameter_names() -> set[str]:
    """Every parameter the planner declares (node, recorder, vehicle adapter)."""
    return ({spec.name for spec in PLANNER_PARAMS} | {s.name for s in node_vehicle.MAVLINK_PARAMS}
            | set(node_vehicle.BOOL_PARAMS) | {"mcap_path", "autostart", "use_sim_time"})


def test_activate_opens_and_deactivate_closes_the_mavlink_link_and_the_mcap_file(probe, tmp_path):
    peer = ArduPilotStyleResponder(heartbeat_hz=5.0)
    graph, vehicle = Lifecycle(probe), Vehicle(probe)
    upload = probe.node.create_client(Trigger, f"{NODE}/upload_mission")
    out = tmp_path / "run.mcap"
    second = tmp_path / "run_2.mcap"
    layout_a = random_layout(31, 4, 40, DEFAULT_MISSION.area)
    layout_b = random_layout(32, 4, 50, DEFAULT_MISSION.area)
    graph.publish(layout_a)
    try:
        with NodeProcess([executable("planner"), "--ros-args", "-p", "autostart:=false", "-p",
                          f"mavlink_url:={peer.url}", "-p", f"mcap_path:={out}", *FAST], tmp_path) as proc:
            graph.wait_ready()
            # unconfigured, then inactive: no MAVLink message, no MCAP file
            assert heard_during(peer, probe, SILENT_S) == [] and not out.exists()
            graph.transition(Transition.TRANSITION_CONFIGURE)
            vehicle.wait(status="inactive", link="closed")
            assert heard_during(peer, probe, SILENT_S) == [] and not out.exists(), proc.output()

            # active: the link opens (heartbeats), plan 1 is uploaded and verified, the file is written
            graph.transition(Transition.TRANSITION_ACTIVATE)
            graph.wait_paths(1)
            vehicle.wait(status="verified", plan="1", vehicle_holds="OURS", link="open")
            assert peer.uploads_completed == 1 and out.exists()
            assert "HEARTBEAT" in heard_during(peer, probe, 1.5)

            # deactivate: the file is finalised when the transition ends; nothing more reaches the peer
            mark = len(vehicle.values)
            graph.transition(Transition.TRANSITION_DEACTIVATE)
            counts = finalised(out)
            assert counts[T.PLAN_INPUTS] == 1 and counts[T.PARAMETERS] == 1
            assert counts[T.MAVLINK_MISSION] >= 3  # items sent, the ACK, the upload result
            size = out.stat().st_size
            vehicle.wait(mark, status="inactive", link="closed")
            graph.publish(layout_b)  # received and kept while inactive
            graph.wait_diagnostics(0, lifecycle_state="inactive", ue_layout_positions="50")
            assert upload.wait_for_service(TIMEOUT)
            answer = probe.result(upload.call_async(Trigger.Request()), TIMEOUT)
            assert not answer.success and answer.message.startswith("INACTIVE"), answer.message
            assert heard_during(peer, probe, SILENT_S) == [], "MAVLink traffic while inactive"
            assert out.stat().st_size == size and not second.exists()

            # activate again: the link opens, plan 2 (layout B) is uploaded, a second file is written
            graph.transition(Transition.TRANSITION_ACTIVATE)
            graph.wait_paths(2)
            vehicle.wait(status="verified", plan="2", vehicle_holds="OURS", vehicle_holds_plan="2")
            assert peer.uploads_completed == 2 and second.exists()
            graph.transition(Transition.TRANSITION_DEACTIVATE)
            counts = finalised(second)
            assert heard_during(peer, probe, SILENT_S) == []
            graph.transition(Transition.TRANSITION_CLEANUP)
            graph.transition(Transition.TRANSITION_UNCONFIGURED_SHUTDOWN)
            assert proc.stop(signal.SIGINT) == 0, proc.output()
        log = proc.output()
        assert "Traceback" not in log, log
    finally:
        peer.close()
    # each file checks on its own: file 2 begins with its parameters and the layouts received before it
    # (layout B arrived while inactive), so plan 2's inputs are in it
    for path, plans in ((out, [1]), (second, [2])):
        contents = read_log(path)
        report = check_log(contents)
        assert not contents.truncated and report.ok, report.problems
        assert [p.index for p in report.plans] == plans
        snapshots = parameter_snapshots(path)
        assert len(snapshots) == 1 and set(snapshots[0]) >= all_parameter_names()
    ue = [len(deserialize_message(m.data, PoseArray).poses) for m in read_log(second).on(T.UE_LAYOUT)]
    assert ue[-2:] == [40, 50]  # layout A (held since file 1), then layout B (received while inactive)
    assert counts[T.PLAN_INPUTS] == 1


def test_one_parameter_snapshot_at_the_start_then_one_per_change(probe, tmp_path):
    """Issue 10 item 19: the log began with one snapshot per adapter parameter declared after the
    recorder attached (the first without the mavlink_* parameters)."""
    graph = PlannerGraph(probe)
    out = tmp_path / "params.mcap"
    graph.publish(random_layout(33, 4, 40, DEFAULT_MISSION.area))
    with NodeProcess([executable("planner"), "--ros-args", "-p", f"mcap_path:={out}"], tmp_path) as proc:
        graph.wait_paths(1)
        client = AsyncParameterClient(probe.node, PLANNER_NODE)
        assert client.wait_for_services(TIMEOUT)
        for plans, value in ((2, "p5"), (3, "pf")):
            result = probe.result(client.set_parameters([Parameter("objective", value=value)]), TIMEOUT)
            assert result.results[0].successful
            graph.wait_paths(plans)
        assert proc.stop() == 0, proc.output()
    finalised(out)
    decoded = [m for m in read_ros2_messages(str(out), topics=[T.PARAMETERS])]
    snapshots = parameter_snapshots(out)
    assert len(decoded) == len(snapshots) == 3, [sorted(s) for s in snapshots]
    assert set(snapshots[0]) >= all_parameter_names() and snapshots[0]["objective"] == "pf"
    assert [s["objective"] for s in snapshots] == ["pf", "p5", "pf"]
    assert all(set(s) == set(snapshots[0]) for s in snapshots)  # each one complete


def test_diagnostics_say_what_the_vehicle_holds_from_the_read_back(probe, tmp_path):
    """After a verified upload: plan 1; after a failed upload that was cleaned up: nothing (cleared), as
    the vehicle's own state shows; after one that no read-back answered: unknown."""
    peer = ArduPilotStyleResponder(heartbeat_hz=5.0, store_in_place=True, stall_at_seq=3,
                                   stall_uploads=set(range(2, 1000)))  # every upload but the first stalls
    graph, vehicle = PlannerGraph(probe), Vehicle(probe)
    mbs = random_layout(34, 4, 40, DEFAULT_MISSION.area).mbs_xy

    def publish(seed: int) -> None:
        ue = random_layout(seed, 4, 40, DEFAULT_MISSION.area).ue_xy
        graph.publish(Layout(mbs_xy=mbs, ue_xy=ue))

    try:
        publish(34)
        with NodeProcess([executable("planner"), "--ros-args", "-p", f"mavlink_url:={peer.url}",
                          "-p", "mcap_path:=\"\"", *FAST], tmp_path) as proc:
            message, values = vehicle.wait(status="verified", plan="1")
            assert values["vehicle_holds"] == "OURS" and values["vehicle_holds_plan"] == "1"
            assert values["verified_plan"] == "1" and len(peer.stored) > 3

            publish(35)  # plan 2: the upload stalls at item 3, fails, and the transfer clears the vehicle
            message, values = vehicle.wait(status="failed", plan="2")
            assert peer.stored == []  # what the vehicle really holds
            assert values["vehicle_holds"] == "EMPTY" and values["vehicle_holds_plan"] == "0"
            assert values["verified_plan"] == "0", values  # no longer plan 1
            assert "vehicle holds: nothing (cleared)" in message, message

            peer.mute = True  # plan 3: no answer at all, not even to the cleanup's read-back
            publish(36)
            message, values = vehicle.wait(status="failed", plan="3")
            assert values["vehicle_holds"] == "UNKNOWN" and "vehicle holds: unknown (no read-back)" in message
            assert proc.stop() == 0, proc.output()
    finally:
        peer.close()


@pytest.mark.sitl
@pytest.mark.timeout(300)
def test_deactivate_during_a_flight_commands_loiter_and_ends_the_flight(probe, tmp_path):
    """On the shared ArduCopter SITL: a flight through ~/start_mission, then deactivate. The transition
    succeeds, the vehicle (seen on its second MAVLink port, not through the node) is armed in LOITER, the
    flight status is ``stopped``, the MCAP file is finalised; activate opens the link again."""
    from sitl_support import running_sitl, sitl_or_skip
    from uav_cell_planner.mavlink.link import COPTER_MODES, VehicleLink
    from uav_cell_planner.ros.interfaces import FLIGHT_DIAGNOSTIC

    sitl_or_skip()
    graph, vehicle = Lifecycle(probe), Vehicle(probe)
    flight: list[tuple[int, dict[str, str]]] = []
    probe.node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, lambda m: flight.extend(
        (s.level[0], conv.diagnostic_values(s)) for s in m.status if s.name == FLIGHT_DIAGNOSTIC), DIAGNOSTICS_QOS)
    start = probe.node.create_client(Trigger, f"{NODE}/start_mission")
    graph.publish(random_layout(1, 4, 100, DEFAULT_MISSION.area))
    out = tmp_path / "flight.mcap"
    with running_sitl(tmp_path) as url, NodeProcess(
            [executable("planner"), "--ros-args", "-p", f"mavlink_url:={url}", "-p", "mavlink_mission:=vehicle",
             "-p", "duration:=120.0", "-p", f"mcap_path:={out}"], tmp_path) as proc:
        graph.wait_ready()
        assert start.wait_for_service(TIMEOUT)
        for _ in range(60):  # until the vehicle-timed mission is verified on the vehicle
            response = probe.result(start.call_async(Trigger.Request()), 120.0)
            if response.success or "NO_MISSION" not in response.message:
                break
            probe.spin_for(0.5)
        assert response.success, (response.message, proc.output())
        probe.spin_for(3.0)  # in AUTO, on the mission
        assert flight[-1][1]["status"] == "flying", flight[-1:]

        mark = len(vehicle.values)
        graph.transition(Transition.TRANSITION_DEACTIVATE)
        assert probe.spin_until(lambda: flight and flight[-1][1]["status"] == "stopped", TIMEOUT), flight[-1:]
        assert flight[-1][0] == 1  # WARN
        vehicle.wait(mark, status="inactive", link="closed")
        port = int(url.rsplit(":", 1)[1])
        with VehicleLink(f"tcp:127.0.0.1:{port + 2}") as own:  # SITL's SERIAL1: our own look at the vehicle
            own.wait_heartbeat(10.0)
            seen = own.wait_for(lambda t: t.custom_mode >= 0, 5.0)
            assert seen is not None and seen.armed and seen.custom_mode == COPTER_MODES["LOITER"], seen
        finalised(out)

        mark = len(vehicle.values)
        graph.transition(Transition.TRANSITION_ACTIVATE)
        vehicle.wait(mark, link="open")
        assert proc.stop() == 0, proc.output()
    log = proc.output()
    assert "Traceback" not in log and "LOITER commanded" in log, log


def test_a_new_mavlink_url_while_active_switches_the_link_at_once(probe, tmp_path):
    """mavlink_url changed while active: the old link stayed open, and the new vehicle heard nothing,
    until the next upload. Now the link switches at once (an empty URL closes it), with no upload."""
    first, second = ArduPilotStyleResponder(heartbeat_hz=5.0), ArduPilotStyleResponder(heartbeat_hz=5.0)
    vehicle = Vehicle(probe)
    params = AsyncParameterClient(probe.node, NODE)
    try:
        with NodeProcess([executable("planner"), "--ros-args", "-p", f"mavlink_url:={first.url}",
                          "-p", "mavlink_upload:=on_service", "-p", "mcap_path:=\"\"", *FAST], tmp_path) as proc:
            vehicle.wait(link="open")
            assert "HEARTBEAT" in heard_during(first, probe, 1.5), proc.output()
            assert params.wait_for_services(TIMEOUT)
            mark = len(vehicle.values)
            assert probe.result(params.set_parameters([Parameter("mavlink_url", value=second.url)]),
                                TIMEOUT).results[0].successful
            vehicle.wait(mark, link="open")
            assert "HEARTBEAT" in heard_during(second, probe, 1.5), proc.output()
            assert heard_during(first, probe, SILENT_S) == [], "the old link is still open"
            assert first.uploads_completed == second.uploads_completed == 0  # no upload was needed for it
            mark = len(vehicle.values)
            assert probe.result(params.set_parameters([Parameter("mavlink_url", value="")]),
                                TIMEOUT).results[0].successful
            vehicle.wait(mark, status="disabled")
            probe.spin_for(0.5)
            assert heard_during(second, probe, SILENT_S) == [], "an empty mavlink_url must close the link"
            assert proc.stop() == 0
    finally:
        first.close()
        second.close()
