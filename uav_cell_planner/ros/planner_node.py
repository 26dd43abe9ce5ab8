"""The ROS 2 node ``uav_cell_planner``: layouts in, a timed nav_msgs/Path out.

Graph (names in :mod:`uav_cell_planner.ros.interfaces`, parameters in
:mod:`uav_cell_planner.ros.parameters`, conversions in :mod:`uav_cell_planner.ros.conversions`):

- subscribes ``ue_layout`` and ``mbs_layout`` (geometry_msgs/PoseArray, map frame, latched QoS);
- publishes ``planned_path`` (the flown, smoothed trajectory every ``output_period`` s) and
  ``waypoint_path`` (the DP waypoints, one per ``delta``), nav_msgs/Path, latched QoS, every pose
  stamped with mission start + t, z = ``uav_height``, orientation = heading of travel;
- publishes ``/diagnostics`` (on every change and every second);
- serves ``~/replan`` (std_srvs/Trigger).

It plans when both layouts are known and again after each layout or parameter change; changes
within ``coalesce_delay`` of each other give one plan. With ``use_sim_time:=true`` and the mission
starting at the time of planning, it waits for the first ``/clock`` message (WARN on /diagnostics).
A rejected layout (other frame, NaN/inf, outside the area, empty) is dropped with a log line and a
WARN on /diagnostics (ERROR if the node holds no plan yet); the node keeps its last good layout and
its last plan stays latched. Planning runs on the executor thread (about 2 ms
for the paper scenario, 0.5 s for 1,000 UEs on a 101 x 101 grid); the core does all the work, and
the paths are published as CDR bytes written with numpy (:mod:`uav_cell_planner.ros.cdr`), since
building them as Python message objects would cost more than the planning.
The Planner (radio model and reward tables) is kept while the layout and the grid/radio parameters
stay the same, so a change of duration, delta, v_max, start, goal or objective only reruns the DP.

Adapters (the MCAP recorder, the vehicle link) are given to the node as factories and called
through one interface, :class:`~.adapter.PlannerAdapter` (see :mod:`.adapter`): each new plan,
each message received or published (:meth:`PlannerNode.publish`), their diagnostics, close.
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Path
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message, serialize_message
from std_srvs.srv import Trigger

from ..core import Evaluation, Layout, Mission, Plan, Planner, ScenarioError, Trajectory, sample_times
from ..core.layout import check_positions_inside
from . import conversions as conv
from ..paths import MCAP_PATH_PARAMETER, default_log_path, log_file_for
from .adapter import AdapterFactory, PlannerAdapter, default_adapters
from .interfaces import (DIAGNOSTICS_QOS, DIAGNOSTICS_TOPIC, LATCHED_QOS, MBS_LAYOUT_TOPIC, PLANNED_PATH_TOPIC,
                         PLANNER_NODE, REPLAN_SERVICE, UE_LAYOUT_TOPIC, WAYPOINT_PATH_TOPIC)
from .parameters import PLANNER_PARAMS, ParameterSet, PlannerSettings, settings_from_values
from .runner import run_node

#: Period of the /diagnostics heartbeat, s.
DIAGNOSTICS_PERIOD_S = 1.0
#: Topic of the simulation clock (``use_sim_time:=true``); absolute, as rclpy's TimeSource uses it.
CLOCK_TOPIC = "/clock"
#: How often a plan waiting for the first ``/clock`` message looks again (steady time), s.
CLOCK_POLL_PERIOD_S = 0.05
#: Name of the planner's DiagnosticStatus.
DIAGNOSTIC_NAME = f"{PLANNER_NODE}: planner"


@dataclass(frozen=True, eq=False)
class PlanEvent:
    """A plan as published, for plan listeners.

    :param plan: the core plan (mission, DP waypoints, J, planning time).
    :param planner: the planner that made it (radio model, layout, reward tables).
    :param trajectory: the flown trajectory at the published times (what ``planned_path`` holds).
    :param mission_start_ns: ROS time of mission time 0, ns.
    :param path_cdr: ``planned_path`` as published (serialized); ``path`` is the message.
    :param waypoint_path_cdr: ``waypoint_path`` as published; ``waypoint_path`` is the message.
    :param waypoints: capacity/outage of the DP waypoints; ``flown``: of the smoothed trajectory.
    :param node_seconds: wall time in the node from the start of planning until both paths were published, s.
    :param sequence: 1 for the node's first plan, then counting up.
    """

    plan: Plan
    planner: Planner
    trajectory: Trajectory
    mission_start_ns: int
    frame_id: str
    path_cdr: bytes
    waypoint_path_cdr: bytes
    waypoints: Evaluation
    flown: Evaluation
    node_seconds: float
    sequence: int

    @cached_property
    def path(self) -> Path:
        """The published ``planned_path`` message (deserialized on first use)."""
        return deserialize_message(self.path_cdr, Path)

    @cached_property
    def waypoint_path(self) -> Path:
        """The published ``waypoint_path`` message (deserialized on first use)."""
        return deserialize_message(self.waypoint_path_cdr, Path)

    @property
    def pose_count(self) -> int:
        """Number of poses of ``planned_path``."""
        return int(self.trajectory.times_s.shape[0])


@dataclass(frozen=True, eq=False)
class MessageRecord:
    """A message the node received or published, for message hooks (e.g. a recorder).

    :param topic: fully qualified topic name, e.g. ``/ue_layout``.
    :param msg_type: the message class; ``type_name`` e.g. ``geometry_msgs/msg/PoseArray``.
    :param serialized: CDR bytes: exactly as received for inputs, exactly as published for outputs.
    :param inbound: True for a received message.
    :param time_ns: node clock when it was handled, ns.
    """

    topic: str
    msg_type: type
    serialized: bytes
    inbound: bool
    time_ns: int
    qos: QoSProfile

    @property
    def type_name(self) -> str:
        return type_name(self.msg_type)

    @cached_property
    def message(self) -> Any:
        """The message (deserialized on first use)."""
        return deserialize_message(self.serialized, self.msg_type)


def type_name(msg_type: type) -> str:
    """``package/msg/Name`` of a ROS message class."""
    return f"{msg_type.__module__.split('.')[0]}/msg/{msg_type.__name__}"


class PlannerNode(Node):
    """Plans the UAV's mission for the latest layouts and parameters and publishes it.

    :param adapters: factories of the adapters to attach, in order (``planner`` passes
        :func:`~.adapter.default_adapters`); none by default.
    :param node_kwargs: passed to :class:`rclpy.node.Node` (e.g. ``context``, ``parameter_overrides``).
    :raises ScenarioError: the initial parameters make no valid mission.
    """

    def __init__(self, adapters: Sequence[AdapterFactory] = (), **node_kwargs: Any) -> None:
        super().__init__(PLANNER_NODE, **node_kwargs)
        self.plan_listeners: list[Callable[[PlanEvent], None]] = []
        self.message_hooks: list[Callable[[MessageRecord], None]] = []
        self.diagnostic_providers: list[Callable[[], DiagnosticStatus | list[DiagnosticStatus]]] = []
        self.last_plan: PlanEvent | None = None
        self._layouts: dict[str, np.ndarray | None] = {UE_LAYOUT_TOPIC: None, MBS_LAYOUT_TOPIC: None}
        self._planner: tuple[tuple, Planner] | None = None
        self._state = ("WARN", "waiting", f"waiting for {UE_LAYOUT_TOPIC} and {MBS_LAYOUT_TOPIC}")
        self._last_error = ""
        self._adapters: list[PlannerAdapter] = []
        #: The default base of this run's files (flight log, mission files), fixed at start.
        self.default_log_path = default_log_path()

        self.params = ParameterSet(self, PLANNER_PARAMS, settings_from_values, self._on_parameters)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._replan_timer = self.create_timer(self.settings.coalesce_delay, self._on_replan_timer,
                                               clock=steady, autostart=False)
        self._clock_timer = self.create_timer(CLOCK_POLL_PERIOD_S, self._on_clock_timer, clock=steady,
                                              autostart=False)
        self._path_pub = self.create_publisher(Path, PLANNED_PATH_TOPIC, LATCHED_QOS)
        self._waypoint_pub = self.create_publisher(Path, WAYPOINT_PATH_TOPIC, LATCHED_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)
        self._layout_subs = {
            topic: self.create_subscription(PoseArray, topic, self._layout_callback(topic), LATCHED_QOS, raw=True)
            for topic in (UE_LAYOUT_TOPIC, MBS_LAYOUT_TOPIC)
        }
        self.create_service(Trigger, REPLAN_SERVICE, self._on_replan_service)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics, clock=steady)
        for factory in adapters:
            self.attach(factory(self))
        self.publish_diagnostics()
        self.get_logger().info(f"ready: waiting for {UE_LAYOUT_TOPIC} and {MBS_LAYOUT_TOPIC} in frame "
                               f"{self.settings.frame_id!r}")

    def attach(self, adapter: PlannerAdapter) -> None:
        """Call ``adapter`` from now on (plans, messages, diagnostics; closed with the node)."""
        if not isinstance(adapter, PlannerAdapter):
            raise TypeError(f"{adapter!r} is not a PlannerAdapter (on_plan, on_message, diagnostics, close)")
        self._adapters.append(adapter)
        self.plan_listeners.append(adapter.on_plan)
        self.message_hooks.append(adapter.on_message)
        self.diagnostic_providers.append(adapter.diagnostics)

    def run_file(self, suffix: str) -> Path:
        """``<log base name><suffix>`` next to this run's flight log (parameter ``mcap_path`` when
        an adapter declared it, else the default log path fixed at start), e.g. the mission file."""
        value = self.get_parameter(MCAP_PATH_PARAMETER).value if self.has_parameter(MCAP_PATH_PARAMETER) else ""
        base = log_file_for(str(value), self.default_log_path) or self.default_log_path
        return base.with_name(base.stem + suffix)

    @property
    def settings(self) -> PlannerSettings:
        """The current validated settings (mission, objective, smoothing, output period, frame)."""
        return self.params.settings

    # --- inputs ------------------------------------------------------------------------------

    def _layout_callback(self, topic: str) -> Callable[[bytes], None]:
        def callback(data: bytes) -> None:
            self._on_layout(topic, data)
        return callback

    def _on_layout(self, topic: str, data: bytes) -> None:
        self._emit(self._layout_subs[topic].topic_name, PoseArray, data, inbound=True, qos=LATCHED_QOS)
        settings = self.settings
        try:
            xy = conv.layout_xy_from_cdr(data, settings.frame_id, topic)
            check_positions_inside(f"{topic}:", xy, settings.mission.area)
        except ScenarioError as err:
            self._fail(f"layout rejected, keeping the last good one: {err}")
            return
        self._layouts[topic] = xy
        self.get_logger().info(f"{topic}: {xy.shape[0]} positions")
        self._schedule_replan()

    def _on_parameters(self, settings: PlannerSettings, changed: list[str]) -> None:
        self.get_logger().info(f"parameters changed: {', '.join(changed)}")
        self._schedule_replan()

    def _schedule_replan(self) -> None:
        """(Re)start the coalescing timer: one plan after the last change of a burst."""
        self._replan_timer.reset()

    def _on_replan_timer(self) -> None:
        self._replan_timer.cancel()
        self.replan()

    def _waiting_for_clock(self) -> bool:
        """True while ``use_sim_time`` is on and no ``/clock`` message has set the ROS time yet (it reads 0)."""
        clock = self.get_clock()
        return bool(getattr(clock, "ros_time_is_active", False)) and clock.now().nanoseconds == 0

    def _on_clock_timer(self) -> None:
        if not self._waiting_for_clock():
            self._clock_timer.cancel()
            self.replan()

    def _on_replan_service(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success, response.message = self.replan()
        return response

    # --- planning ------------------------------------------------------------------------------

    def replan(self) -> tuple[bool, str]:
        """Plan for the current layouts and settings now and publish; returns (success, message)."""
        self._replan_timer.cancel()
        ue, mbs = self._layouts[UE_LAYOUT_TOPIC], self._layouts[MBS_LAYOUT_TOPIC]
        if ue is None or mbs is None:
            missing = " and ".join(t for t, xy in ((UE_LAYOUT_TOPIC, ue), (MBS_LAYOUT_TOPIC, mbs)) if xy is None)
            self._set_state("WARN", "waiting", f"waiting for {missing}")
            return False, f"waiting for {missing}"
        settings = self.settings
        if settings.mission_start_ns is None and self._waiting_for_clock():
            # The mission starts at the time of planning, and simulated time has not started: a plan
            # now would start at ROS time 0. Plan when the first /clock message arrives.
            message = f"waiting for {CLOCK_TOPIC} (use_sim_time is true and no clock message has arrived)"
            self._set_state("WARN", "waiting", message)
            if self._clock_timer.is_canceled():  # first time: log once, then poll until the clock runs
                self.get_logger().warning(message)
                self._clock_timer.reset()
            return False, message
        began = time.perf_counter()
        mission = settings.mission
        try:
            planner = self._planner_for(mission, Layout(mbs_xy=mbs, ue_xy=ue))
            plan = planner.plan(settings.objective, settings.smoothing, mission=mission)
        except ScenarioError as err:
            message = f"cannot plan, keeping the last plan: {err}"
            self._fail(message)
            return False, message
        except MemoryError:
            grid = mission.grid
            message = (f"cannot plan, keeping the last plan: out of memory for a {grid.nx} x {grid.ny} grid "
                       f"and {ue.shape[0]} UEs")
            self._fail(message)
            return False, message
        start_ns = settings.mission_start_ns
        if start_ns is None:
            start_ns = self.get_clock().now().nanoseconds
        flown = plan.trajectory(sample_times(mission.duration, settings.output_period))
        path = conv.trajectory_to_path_cdr(flown, mission.uav_height, settings.frame_id, start_ns)
        waypoint_path = conv.trajectory_to_path_cdr(plan.waypoint_trajectory(), mission.uav_height,
                                                    settings.frame_id, start_ns)
        self.publish(self._path_pub, path, LATCHED_QOS)
        self.publish(self._waypoint_pub, waypoint_path, LATCHED_QOS)
        node_seconds = time.perf_counter() - began
        waypoints_eval = planner.evaluate(plan.waypoint_trajectory())
        flown_eval = planner.evaluate(plan.trajectory())
        sequence = 1 if self.last_plan is None else self.last_plan.sequence + 1
        event = PlanEvent(plan=plan, planner=planner, trajectory=flown, mission_start_ns=start_ns,
                          frame_id=settings.frame_id, path_cdr=path, waypoint_path_cdr=waypoint_path,
                          waypoints=waypoints_eval, flown=flown_eval,
                          node_seconds=node_seconds, sequence=sequence)
        self.last_plan = event
        message = (f"plan {sequence}: {plan.objective} J={plan.objective_value:.6g}, capacity "
                   f"{flown_eval.capacity:.4g} bps/Hz, outage {flown_eval.outage:.3g}, {event.pose_count} poses "
                   f"over {mission.duration:g} s, planned in {plan.plan_seconds * 1e3:.1f} ms")
        self._set_state("OK", "planned", message)
        self.get_logger().info(message)
        for listener in list(self.plan_listeners):
            try:
                listener(event)
            except Exception as err:  # an adapter's bug must not stop planning
                self.get_logger().error(f"plan listener {listener!r} failed: {err!r}")
        return True, message

    def _planner_for(self, mission: Mission, layout: Layout) -> Planner:
        """The cached Planner when only :data:`~uav_cell_planner.core.PER_PLAN_FIELDS` changed, else a new one."""
        key = (mission.planner_key(), layout.mbs_xy.tobytes(), layout.ue_xy.tobytes(), layout.mbs_xy.shape,
               layout.ue_xy.shape)
        if self._planner is None or self._planner[0] != key:
            self._planner = None  # release the old tables before building the new ones
            self._planner = (key, Planner(mission, layout))
        return self._planner[1]

    # --- outputs ---------------------------------------------------------------------------------

    def _fail(self, message: str) -> None:
        """A rejected input or failed plan: WARN while a valid plan is still held (it stays latched), else ERROR."""
        self._last_error = message
        self.get_logger().error(message)
        self._set_state("WARN" if self.last_plan is not None else "ERROR", "error", message)

    def _set_state(self, level: str, status: str, message: str) -> None:
        self._state = (level, status, message)
        self.publish_diagnostics()

    def diagnostic_status(self) -> DiagnosticStatus:
        """The planner's status: state, the latched plan's figures, and the last error."""
        level, status, message = self._state
        values: dict[str, object] = {"status": status}
        last = self.last_plan
        if last is not None:
            values |= conv.plan_values(last.plan, last.waypoints, last.flown)
            values |= {
                "node_time_s": last.node_seconds,
                "mission_start_s": last.mission_start_ns / conv.NS_PER_S,
                "poses": last.pose_count,
                "waypoints": last.plan.mission.n_steps + 1,
                "plans": last.sequence,
            }
        else:
            values["plans"] = 0
        for topic, xy in self._layouts.items():
            values[f"{topic}_positions"] = 0 if xy is None else xy.shape[0]
        values["last_error"] = self._last_error
        return conv.diagnostic_status(level, DIAGNOSTIC_NAME, message, self.get_fully_qualified_name(), values)

    def publish_diagnostics(self) -> None:
        """Publish /diagnostics now: the planner's status and those of the diagnostic providers."""
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [self.diagnostic_status()]
        for provider in list(self.diagnostic_providers):
            try:
                status = provider()
                msg.status.extend(status if isinstance(status, list) else [status])
            except Exception as err:
                self.get_logger().error(f"diagnostic provider {provider!r} failed: {err!r}")
        self.publish(self._diag_pub, msg, DIAGNOSTICS_QOS)

    def publish(self, publisher: Any, msg: Any, qos: QoSProfile) -> None:
        """Publish a message object or its serialized bytes on ``publisher`` (created with ``qos``)
        and show it to every adapter's ``on_message``. Adapters publish through this, from any
        thread (rclpy's publish is thread-safe; ``on_message`` runs on the caller's thread)."""
        publisher.publish(msg)
        if self.message_hooks:
            data = msg if isinstance(msg, bytes) else serialize_message(msg)
            self._emit(publisher.topic_name, publisher.msg_type, data, inbound=False, qos=qos,
                       message=None if isinstance(msg, bytes) else msg)

    def _emit(self, topic: str, msg_type: type, data: bytes, inbound: bool, qos: QoSProfile,
              message: Any = None) -> None:
        if not self.message_hooks:
            return
        record = MessageRecord(topic=topic, msg_type=msg_type, serialized=bytes(data), inbound=inbound,
                               time_ns=self.get_clock().now().nanoseconds, qos=qos)
        if message is not None:
            record.__dict__["message"] = message  # the cached_property's value: no round trip
        for hook in list(self.message_hooks):
            try:
                hook(record)
            except Exception as err:
                self.get_logger().error(f"message hook {hook!r} failed: {err!r}")

    def destroy_node(self) -> None:
        """Close the attached adapters (last attached first), then destroy the node."""
        try:
            for adapter in reversed(self._adapters):
                try:
                    adapter.close()
                except Exception as err:  # one adapter's bug must not keep the others open
                    self.get_logger().error(f"closing adapter {adapter!r} failed: {err!r}")
        finally:
            self._adapters = []
            super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Entry point of ``planner``: spin until SIGINT/SIGTERM (exit 0); bad parameters exit 2 with one line."""
    return run_node(lambda: PlannerNode(adapters=default_adapters()), "planner", args)


if __name__ == "__main__":
    sys.exit(main())
