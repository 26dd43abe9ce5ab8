"""Defects of the node's vehicle adapter found by reading (issue 20 defects 1, 3, 4, 5; issue 19 item 4b),
each shown on a planner node in this process with only that adapter, against an ArduCopter-style peer
(:func:`mavlink_peers.ready_copter`, pymavlink on 127.0.0.1). For a flight the peer accepts GUIDED and
keeps refusing to arm for now (MAV_RESULT_TEMPORARILY_REJECTED, which a ground station retries), so a
started flight stays in its preparation (``preparing``: a flight is running) until it is stopped."""
from __future__ import annotations

import time
from contextlib import contextmanager
from typing import Iterator

import pytest
from pymavlink.dialects.v20 import common as mavlink
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from mavlink_peers import ArduPilotStyleResponder, ready_copter
from ros_helpers import PlannerGraph, Probe
from uav_cell_planner.core import DEFAULT_MISSION, Layout, random_layout
from uav_cell_planner.ros.adapters.vehicle import NodeVehicle
from uav_cell_planner.ros.planner_node import PlannerNode

pytestmark = pytest.mark.timeout(120)

TIMEOUT = 20.0
MBS_XY = random_layout(1, 4, 40, DEFAULT_MISSION.area).mbs_xy
SET_MODE, ARM = mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_CMD_COMPONENT_ARM_DISARM
FAST = [Parameter("mavlink_timeout", value=0.3), Parameter("mavlink_item_timeout", value=0.1)]


def layout(seed: int) -> Layout:
    return Layout(mbs_xy=MBS_XY, ue_xy=random_layout(seed, 4, 40, DEFAULT_MISSION.area).ue_xy)


def copter_that_will_not_arm_yet() -> ArduPilotStyleResponder:
    """Ready, accepts every mode, refuses to arm for now: a flight stays in its preparation."""
    return ready_copter(command_results={SET_MODE: mavlink.MAV_RESULT_ACCEPTED,
                                         ARM: mavlink.MAV_RESULT_TEMPORARILY_REJECTED})


@contextmanager
def planner_with_vehicle(ros_context, tmp_path, monkeypatch, peer: ArduPilotStyleResponder,
                         params: tuple[Parameter, ...] = ()) -> Iterator[tuple[PlannerNode, NodeVehicle, Probe]]:
    """A planner in this process with only the vehicle adapter on ``peer`` (vehicle-timed missions),
    spun by a probe; destroyed at the end unless the test did."""
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path))  # the mission files go next to the default log
    probe = Probe(ros_context, "vehicle_defects_probe")
    vehicles: list[NodeVehicle] = []

    def factory(node):
        vehicles.append(NodeVehicle(node))
        return vehicles[-1]

    node = PlannerNode(adapters=[factory], context=probe.node.context, parameter_overrides=[
        Parameter("mavlink_url", value=peer.url), Parameter("mavlink_mission", value="vehicle"), *FAST, *params])
    destroyed = []
    original_destroy = node.destroy_node

    def destroy() -> None:
        if not destroyed:
            destroyed.append(True)
            probe.executor.remove_node(node)
            original_destroy()

    node.destroy_node = destroy  # type: ignore[method-assign]  # idempotent for the test's own call
    try:
        probe.executor.add_node(node)
        yield node, vehicles[0], probe
    finally:
        destroy()
        probe.close()
        peer.close()


def start_a_flight(vehicle: NodeVehicle, probe: Probe) -> None:
    """Start a flight once the upload of plan 1 is verified; it then prepares (GUIDED, arming...)."""
    PlannerGraph(probe).publish(layout(1))
    problems: list[str] = []

    def started() -> bool:
        problem = vehicle.flight.start()
        problems.append(problem)
        return not problem

    deadline = time.monotonic() + TIMEOUT
    while not started():
        assert "NO_MISSION" in problems[-1] and time.monotonic() < deadline, problems[-1]
        probe.spin_for(0.2)
    assert vehicle.flight.flying


def test_mavlink_mission_cannot_change_during_a_flight(ros_context, tmp_path, monkeypatch):
    """Issue 19 item 4b: ``mavlink_mission`` is not a link field, so it could be changed during a flight
    and the next in-flight plan was then built as a point-mass mission. Now it is refused by name during a
    flight (as ``mavlink_url`` is); other parameters still change, and after the flight it changes again."""
    with planner_with_vehicle(ros_context, tmp_path, monkeypatch, copter_that_will_not_arm_yet()) as (node, vehicle,
                                                                                                       probe):
        start_a_flight(vehicle, probe)
        result = node.set_parameters([Parameter("mavlink_mission", value="point_mass")])[0]
        assert not result.successful, "mavlink_mission changed during a flight"
        assert "mavlink_mission" in result.reason and "during a flight" in result.reason, result.reason
        assert vehicle.config.mission == "vehicle"
        assert node.set_parameters([Parameter("mavlink_tolerance", value=0.5)])[0].successful
        vehicle.on_deactivate()  # LOITER, the link closed: the flight ends
        assert vehicle.flight.wait_ended(TIMEOUT) and not vehicle.flight.flying
        assert node.set_parameters([Parameter("mavlink_mission", value="point_mass")])[0].successful


def test_shutdown_during_a_flight_stops_it_and_its_thread_ends_before_the_node_is_destroyed(ros_context, tmp_path,
                                                                                           monkeypatch):
    """Issue 20 defect 4: destroying the node during a flight reported the flight ``failed`` (the link
    closed under it) and the flight thread went on calling the destroyed node. Now the flight ends
    ``stopped`` (the node is shutting down; LOITER commanded) and its thread has ended when the node is
    destroyed."""
    peer = copter_that_will_not_arm_yet()
    with planner_with_vehicle(ros_context, tmp_path, monkeypatch, peer) as (node, vehicle, probe):
        start_a_flight(vehicle, probe)
        probe.spin_for(0.5)
        mark = len(peer.commands)
        node.destroy_node()
        assert vehicle.flight.wait_ended(0.0), "the flight thread outlived the node"
        status, message = vehicle.flight.status()
        assert status == "stopped" and "shutting down" in message, message
        assert (SET_MODE, (1.0, 5.0, 0.0, 0.0, 0.0, 0.0, 0.0)) in peer.commands[mark:]  # LOITER (custom mode 5)


def test_upload_service_is_answered_when_the_node_is_deactivated_while_the_worker_builds_its_mission(
        ros_context, tmp_path, monkeypatch):
    """Issue 20 defect 1: ``~/upload_mission`` could hang forever: deactivating while the worker built the
    job's mission returned without answering (the cancel path only cancelled jobs still waiting). Here the
    build reads the vehicle's limits from a slow vehicle (0.7 s a parameter) and the node is deactivated
    meanwhile: the call is answered, CANCELLED."""
    peer = ready_copter(param_delay_s=0.7)
    params = (Parameter("mavlink_upload", value="on_service"), Parameter("mavlink_mission", value="point_mass"))
    with planner_with_vehicle(ros_context, tmp_path, monkeypatch, peer, params) as (node, vehicle, probe):
        PlannerGraph(probe).publish(layout(1))
        assert probe.spin_until(lambda: node.last_plan is not None, TIMEOUT)
        probe.spin_for(0.5)  # plan 1 built (point mass, no link needed) and not uploaded: on_service
        assert node.set_parameters([Parameter("mavlink_mission", value="vehicle")])[0].successful
        upload = probe.node.create_client(Trigger, f"{node.get_fully_qualified_name()}/upload_mission")
        assert upload.wait_for_service(TIMEOUT)
        mark = len(peer.param_requests)
        answer = upload.call_async(Trigger.Request())
        assert probe.spin_until(lambda: len(peer.param_requests) > mark, TIMEOUT)  # the worker reads the limits
        node.trigger_deactivate()
        assert probe.spin_until(answer.done, 10.0), "~/upload_mission was never answered"
        response = answer.result()
        assert not response.success and "CANCELLED" in response.message and "deactivated" in response.message, \
            response.message


def test_mavlink_records_that_cannot_be_published_are_counted_on_diagnostics_and_logged(ros_context, tmp_path,
                                                                                        monkeypatch):
    """Issue 20 defect 5: a failure to publish a MAVLink record on ``mavlink/mission`` was dropped
    (``except Exception: pass``): the record vanished from the log unseen. Here the topic's publisher is
    gone (destroyed under the adapter, as when the node is torn down): the upload still succeeds, and
    ``records_not_published`` on /diagnostics counts what was lost (WARN), with one error logged."""
    from uav_cell_planner.ros import conversions as conv

    peer = ready_copter()
    with planner_with_vehicle(ros_context, tmp_path, monkeypatch, peer,
                              (Parameter("mavlink_mission", value="point_mass"),)) as (node, vehicle, probe):
        assert node.destroy_publisher(vehicle.outputs._pub)
        PlannerGraph(probe).publish(layout(1))
        assert probe.spin_until(lambda: conv.diagnostic_values(vehicle.diagnostic_status())["status"]
                                in ("verified", "failed"), TIMEOUT), vehicle.diagnostic_status().message
        status = vehicle.diagnostic_status()
        values = conv.diagnostic_values(status)
        assert values["status"] == "verified", status.message
        assert int(values["records_not_published"]) >= 3, values  # the items, the ACK, the upload's result
        assert status.level == b"\x01"  # WARN: the log misses records


def test_deactivating_during_a_flight_with_a_silent_vehicle_returns_within_the_bound(ros_context, tmp_path,
                                                                                     monkeypatch):
    """Issue 20 defect 3: deactivation blocked the executor for up to 3 x 2 + 10 + 10 s (LOITER's ACK, the
    worker, the flight thread). Here the vehicle goes silent during the flight (it still sends heartbeats
    but answers nothing, not even LOITER): deactivate still returns within DEACTIVATE_TIMEOUT_S, with
    LOITER sent, the link closed and the flight ended ``stopped``; that bound is at most 3 s."""
    from uav_cell_planner.ros import conversions as conv
    from uav_cell_planner.ros.adapters.vehicle import DEACTIVATE_TIMEOUT_S

    peer = copter_that_will_not_arm_yet()
    with planner_with_vehicle(ros_context, tmp_path, monkeypatch, peer) as (node, vehicle, probe):
        start_a_flight(vehicle, probe)
        probe.spin_for(0.5)
        peer.mute = True
        mark = len(peer.heard)
        began = time.monotonic()
        vehicle.on_deactivate()
        took = time.monotonic() - began
        assert took <= min(DEACTIVATE_TIMEOUT_S, 3.0) + 0.5, f"deactivate took {took:.1f} s"
        assert "COMMAND_LONG" in [kind for _, kind in peer.heard[mark:]]  # LOITER was sent
        assert conv.diagnostic_values(vehicle.diagnostic_status())["link"] == "closed"
        assert vehicle.flight.wait_ended(1.0)
        status, message = vehicle.flight.status()
        assert status == "stopped" and "deactivated" in message, message
