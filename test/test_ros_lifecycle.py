"""Issue 11 item 4: ``planner`` is a lifecycle node, driven through the standard lifecycle_msgs services.

``autostart:=false``: the node starts unconfigured, and a probe in this process drives configure ->
activate -> deactivate -> activate -> cleanup -> shutdown through ``~/change_state``, checking
``~/get_state``, ``~/transition_event`` and what is published in each state. The default
(``autostart`` true: configured and active at once, planning as before) is what every other node
test runs; one test here checks the state it is in.
"""
from __future__ import annotations

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from lifecycle_msgs.msg import State, Transition, TransitionEvent
from lifecycle_msgs.srv import ChangeState, GetState
from nav_msgs.msg import Path as PathMsg
from rclpy.qos import QoSProfile
from std_srvs.srv import Trigger

from ros_helpers import NodeProcess, PlannerGraph, Probe, executable
from uav_cell_planner.core import DEFAULT_MISSION, random_layout
from uav_cell_planner.ros.interfaces import LATCHED_QOS, PLANNED_PATH_TOPIC, PLANNER_NODE, UE_LAYOUT_TOPIC
from uav_cell_planner.ros.planner_node import DIAGNOSTIC_NAME

pytestmark = pytest.mark.timeout(120)

TIMEOUT = 20.0  # s, for anything that should take well under a second
QUIET_S = 1.0  # s: how long "nothing is published" is watched (the node plans within ~30 ms of an input)
NODE = f"/{PLANNER_NODE}"


@pytest.fixture
def probe(ros_context):
    p = Probe(ros_context)
    yield p
    p.close()


class Lifecycle(PlannerGraph):
    """The probe's side: layouts out; paths, diagnostics, transition events in; lifecycle service clients."""

    def __init__(self, probe: Probe) -> None:
        super().__init__(probe)
        node = probe.node
        self.events = probe.collect(TransitionEvent, f"{NODE}/transition_event", QoSProfile(depth=100))
        self.change = node.create_client(ChangeState, f"{NODE}/change_state")
        self.get = node.create_client(GetState, f"{NODE}/get_state")
        self.replan_client = node.create_client(Trigger, f"{NODE}/replan")

    def wait_ready(self) -> None:
        for client in (self.change, self.get, self.replan_client):
            assert client.wait_for_service(TIMEOUT), f"no service {client.srv_name}"
        # the node's transition_event publisher matched, so no event is missed
        assert self.probe.spin_until(
            lambda: self.probe.node.count_publishers(f"{NODE}/transition_event") >= 1, TIMEOUT)

    def state(self) -> str:
        return self.probe.result(self.get.call_async(GetState.Request()), TIMEOUT).current_state.label

    def transition(self, transition_id: int) -> None:
        request = ChangeState.Request(transition=Transition(id=transition_id))
        events = len(self.events)
        assert self.probe.result(self.change.call_async(request), TIMEOUT).success, f"transition {transition_id}"
        # one event into the transition state, one out of it into the goal
        assert self.probe.spin_until(lambda: len(self.events) >= events + 2, TIMEOUT), "no transition events"

    def replan(self) -> Trigger.Response:
        return self.probe.result(self.replan_client.call_async(Trigger.Request()), TIMEOUT)

    def status_values(self, since: int = 0) -> list[tuple[DiagnosticStatus, dict[str, str]]]:
        return [(s, {kv.key: kv.value for kv in s.values})
                for a in self.diagnostics[since:] for s in a.status if s.name == DIAGNOSTIC_NAME]

    def wait_diagnostics(self, since: int, **expected: str) -> DiagnosticStatus:
        def found() -> DiagnosticStatus | None:
            return next((s for s, v in self.status_values(since) if all(v.get(k) == e for k, e in expected.items())),
                        None)
        assert self.probe.spin_until(lambda: found() is not None, TIMEOUT), (
            f"no planner diagnostics with {expected}; got {[v for _, v in self.status_values(since)][-3:]}")
        return found()

    def no_new_paths(self, count: int) -> None:
        self.probe.spin_for(QUIET_S)
        assert len(self.paths) == count and len(self.waypoints) == count, (
            f"{len(self.paths)} planned paths, expected {count}")

    def wait_paths(self, count: int) -> None:
        assert self.probe.spin_until(lambda: len(self.paths) >= count and len(self.waypoints) >= count, TIMEOUT), (
            f"expected {count} planned paths, got {len(self.paths)}")


def test_transitions_through_the_lifecycle_services_and_what_each_state_publishes(probe, tmp_path):
    graph = Lifecycle(probe)
    layout_a = random_layout(21, 4, 60, DEFAULT_MISSION.area)
    layout_b = random_layout(22, 5, 70, DEFAULT_MISSION.area)
    graph.publish(layout_a)  # latched: waiting before the node starts
    with NodeProcess([executable("planner"), "--ros-args", "-p", "autostart:=false"], tmp_path) as proc:
        graph.wait_ready()
        assert graph.state() == "unconfigured"
        # unconfigured: no layout subscriptions, no plan; /diagnostics says so
        status = graph.wait_diagnostics(0, lifecycle_state="unconfigured", ue_layout_positions="0")
        assert status.level == DiagnosticStatus.OK and status.message.startswith("unconfigured: not planning")
        assert probe.node.count_subscribers(UE_LAYOUT_TOPIC) == 0
        answer = graph.replan()
        assert not answer.success and "not active (lifecycle state unconfigured)" in answer.message
        graph.no_new_paths(0)

        # configure: subscribed, the latched layout is received and held, still no plan
        since = len(graph.diagnostics)
        graph.transition(Transition.TRANSITION_CONFIGURE)
        assert graph.state() == "inactive"
        graph.wait_diagnostics(since, lifecycle_state="inactive", ue_layout_positions="60", mbs_layout_positions="4")
        assert not graph.replan().success
        graph.no_new_paths(0)

        # activate: plans at once on the layouts it holds
        graph.transition(Transition.TRANSITION_ACTIVATE)
        assert graph.state() == "active"
        graph.wait_paths(1)
        status = graph.wait_diagnostics(since, lifecycle_state="active", status="planned", plans="1")
        assert status.level == DiagnosticStatus.OK

        # deactivate: a new layout is received and kept, but not planned on
        graph.transition(Transition.TRANSITION_DEACTIVATE)
        assert graph.state() == "inactive"
        since = len(graph.diagnostics)
        graph.publish(layout_b)
        status = graph.wait_diagnostics(since, lifecycle_state="inactive", ue_layout_positions="70", plans="1")
        assert "plan 1 stays latched" in status.message
        assert not graph.replan().success
        graph.no_new_paths(1)

        # activate again: plans on the layout received while inactive
        graph.transition(Transition.TRANSITION_ACTIVATE)
        graph.wait_paths(2)
        graph.wait_diagnostics(since, lifecycle_state="active", status="planned", plans="2",
                               ue_layout_positions="70", mbs_layout_positions="5")
        assert graph.replan().success  # ~/replan plans while active
        graph.wait_paths(3)

        # cleanup (from active: deactivate first): layouts, plans, subscriptions and the path publishers go
        graph.transition(Transition.TRANSITION_DEACTIVATE)
        graph.transition(Transition.TRANSITION_CLEANUP)
        assert graph.state() == "unconfigured"
        since = len(graph.diagnostics)
        graph.wait_diagnostics(since, lifecycle_state="unconfigured", ue_layout_positions="0", plans="0")
        assert probe.spin_until(lambda: probe.node.count_publishers(PLANNED_PATH_TOPIC) == 0
                                and probe.node.count_subscribers(UE_LAYOUT_TOPIC) == 0, TIMEOUT)
        late = probe.collect(PathMsg, PLANNED_PATH_TOPIC, LATCHED_QOS)  # nothing latched any more
        graph.publish(layout_a)
        graph.no_new_paths(3)
        assert late == []

        # shutdown: finalized, and the process still ends cleanly on SIGINT
        graph.transition(Transition.TRANSITION_UNCONFIGURED_SHUTDOWN)
        assert graph.state() == "finalized"
        graph.wait_diagnostics(len(graph.diagnostics), lifecycle_state="finalized")
        graph.no_new_paths(3)

        goals = [e.goal_state.id for e in graph.events if e.goal_state.id < State.TRANSITION_STATE_CONFIGURING]
        assert goals == [State.PRIMARY_STATE_INACTIVE, State.PRIMARY_STATE_ACTIVE, State.PRIMARY_STATE_INACTIVE,
                         State.PRIMARY_STATE_ACTIVE, State.PRIMARY_STATE_INACTIVE, State.PRIMARY_STATE_UNCONFIGURED,
                         State.PRIMARY_STATE_FINALIZED], [e.goal_state.label for e in graph.events]
        # rcl's events name the states (the transition field is left empty): each primary state, then the
        # transition state entered from it
        steps = [(e.start_state.id, e.goal_state.id) for e in graph.events
                 if e.goal_state.id >= State.TRANSITION_STATE_CONFIGURING]
        assert steps == [(State.PRIMARY_STATE_UNCONFIGURED, State.TRANSITION_STATE_CONFIGURING),
                         (State.PRIMARY_STATE_INACTIVE, State.TRANSITION_STATE_ACTIVATING),
                         (State.PRIMARY_STATE_ACTIVE, State.TRANSITION_STATE_DEACTIVATING),
                         (State.PRIMARY_STATE_INACTIVE, State.TRANSITION_STATE_ACTIVATING),
                         (State.PRIMARY_STATE_ACTIVE, State.TRANSITION_STATE_DEACTIVATING),
                         (State.PRIMARY_STATE_INACTIVE, State.TRANSITION_STATE_CLEANINGUP),
                         (State.PRIMARY_STATE_UNCONFIGURED, State.TRANSITION_STATE_SHUTTINGDOWN)], steps
        assert proc.stop() == 0, proc.output()
    log = proc.output()
    assert "Traceback" not in log and "failed" not in log, log


def test_autostart_default_is_active_at_once(probe, tmp_path):
    graph = Lifecycle(probe)
    graph.publish(random_layout(23, 3, 40, DEFAULT_MISSION.area))
    with NodeProcess([executable("planner")], tmp_path) as proc:
        graph.wait_ready()
        graph.wait_paths(1)
        assert graph.state() == "active"
        graph.wait_diagnostics(0, lifecycle_state="active", status="planned")
        # configured and activated in the constructor: which of those transition events the probe sees
        # depends on how quickly discovery matched it, so they are not checked here
        assert proc.stop() == 0, proc.output()
