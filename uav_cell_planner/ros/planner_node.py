"""The ROS 2 node ``uav_cell_planner``: layouts in, a timed nav_msgs/Path out.

Graph (names in :mod:`uav_cell_planner.ros.interfaces`, parameters in
:mod:`uav_cell_planner.ros.parameters`, conversions in :mod:`uav_cell_planner.ros.conversions`):

- subscribes ``ue_layout`` and ``mbs_layout`` (geometry_msgs/PoseArray, map frame, latched QoS) and
  ``ue_state`` (sensor_msgs/PointCloud2: UE positions and velocities, :mod:`.ue_state`; the latest of
  ``ue_state`` and ``ue_layout`` is the UE layout, a PoseArray meaning static UEs);
- publishes ``planned_path`` (the flown, smoothed trajectory every ``output_period`` s) and
  ``waypoint_path`` (the DP waypoints, one per ``delta``), nav_msgs/Path, latched QoS, every pose
  stamped with mission start + t, z = ``uav_height``, orientation = heading of travel;
- publishes ``/diagnostics`` (on every change, every replanning decision and every second): the planner's
  status and the replanning policy's (:mod:`.replan_diagnostics`);
- serves ``~/replan`` (std_srvs/Trigger).

It plans when both layouts are known and again after each layout or parameter change; changes
within ``coalesce_delay`` of each other give one plan. While a flight is on its mission clock, each
change is first put to the replanning policy (:mod:`uav_cell_planner.core.replan_policy`, parameters
``replan_min_gain`` and ``replan_min_interval``): the rest is published only if it is worth a rewrite;
a change skipped for the interval is judged again once it has passed (a steady timer looks every
:data:`PENDING_POLL_PERIOD_S`). ``~/replan`` is a request, not a change: it always replans. With ``use_sim_time:=true`` and the mission
starting at the time of planning, it waits for the first ``/clock`` message (WARN on /diagnostics).
A rejected layout (other frame, NaN/inf, outside the area, empty) is dropped with a log line and a
WARN on /diagnostics (ERROR if the node holds no plan yet); the node keeps its last good layout and
its last plan stays latched. Planning runs on the executor thread (about 2 ms
for the paper scenario, 0.5 s for 1,000 UEs on a 101 x 101 grid); the core does all the work, and
the paths are published as CDR bytes written with numpy (:mod:`uav_cell_planner.ros.cdr`), since
building them as Python message objects would cost more than the planning.
The Planner (radio model and reward tables) is kept while the layout and the grid/radio parameters
stay the same, so a change of duration, delta, v_max, start, goal or objective only reruns the DP
(:mod:`.planning`: also the rest of a flight, on the core's replanning state; the layouts held are
:mod:`.layout_inputs`, the plan and message events handed to the adapters :mod:`.events`).

Adapters (the MCAP recorder, the vehicle link) are given to the node as factories and called
through one interface, :class:`~.adapter.PlannerAdapter` (see :mod:`.adapter`): each new plan,
each message received or published (:meth:`PlannerNode.publish`), their diagnostics, close.

Lifecycle: the node is a managed node (:class:`rclpy.lifecycle.LifecycleNode`, the standard
``lifecycle_msgs`` services ``~/change_state``, ``~/get_state``, ``~/get_available_states``,
``~/get_available_transitions``, ``~/get_transition_graph`` and the topic ``~/transition_event``).
Constructed (unconfigured), it has its parameters (the adapters' too), the ``~/replan`` service,
the /diagnostics heartbeat and its adapters (constructed with the node, closed when it is
destroyed). *configure* creates the layout subscriptions and the ``planned_path``/``waypoint_path``
publishers (lifecycle publishers) with an empty planner state; *activate* activates the adapters
(:class:`~.adapter.ManagedAdapter`, in order: the MCAP recorder opens its file, the vehicle adapter
its MAVLink link), enables the publishers and plans (at once if both layouts are known, then on
every change); *deactivate* stops planning and publishing, deactivates the adapters in reverse
order (the link is closed, the MCAP file finalised) and keeps the layouts, the Planner and the
last plan (layouts received meanwhile are kept and planned on at the next activate); *cleanup* and *shutdown* drop the layouts, plans
and subscriptions and destroy the path publishers (so their latched plan goes too). Plan numbers
keep counting across cleanups. Outside *active* the node does not plan (``~/replan`` answers
``success=False``), so adapters get no plans; /diagnostics keeps publishing in every state, with
the key ``lifecycle_state``. Parameter ``autostart`` (read-only, default true, as
nav2_lifecycle_manager's) configures and activates the node at construction, which is how it ran
before it was a lifecycle node.
"""
from __future__ import annotations

import time
import pathlib
from typing import Any, Callable, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Path
from sensor_msgs.msg import PointCloud2
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, LifecyclePublisher, LifecycleState, TransitionCallbackReturn
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from std_srvs.srv import Trigger

from ..core import ScenarioError
from . import conversions as conv
from .events import MessageRecord, PlanEvent
from .layout_inputs import LayoutInputs
from ..paths import MCAP_PATH_PARAMETER, default_log_path, log_file_for
from .adapter import AdapterFactory, FlightClock, FlyingPlan, ManagedAdapter, PlannerAdapter
from .interfaces import (DIAGNOSTICS_QOS, DIAGNOSTICS_TOPIC, LATCHED_QOS, MBS_LAYOUT_TOPIC, PLANNED_PATH_TOPIC,
                         PLANNER_DIAGNOSTIC, PLANNER_NODE, REPLAN_SERVICE, SERVICE_QOS, UE_LAYOUT_TOPIC,
                         UE_STATE_TOPIC, WAYPOINT_PATH_TOPIC)
from .parameters import PLANNER_PARAMS, ParameterSet, PlannerSettings, settings_from_values
from .planning import FlightTime, NodePlanning, Skipped
from .replan_diagnostics import replan_status

#: Period of the /diagnostics heartbeat, s.
DIAGNOSTICS_PERIOD_S = 1.0
#: Topic of the simulation clock (``use_sim_time:=true``); absolute, as rclpy's TimeSource uses it.
CLOCK_TOPIC = "/clock"
#: How often a plan waiting for the first ``/clock`` message looks again (steady time), s.
CLOCK_POLL_PERIOD_S = 0.05
#: How often a change skipped for the replanning interval looks whether the interval has passed (steady), s.
PENDING_POLL_PERIOD_S = 0.25
#: Parameters of the replanning policy alone: a change of them judges the next change, it plans nothing.
POLICY_PARAMETERS = frozenset({"replan_min_gain", "replan_min_interval"})
#: Name of the planner's DiagnosticStatus.
DIAGNOSTIC_NAME = PLANNER_DIAGNOSTIC
#: Parameter: configure and activate at construction (bool, read-only).
AUTOSTART_PARAMETER = "autostart"
AUTOSTART_DESCRIPTION = ("configure and activate the lifecycle node at start (as nav2_lifecycle_manager's autostart); "
                         "false: it waits unconfigured for ~/change_state (read-only)")


class PlannerNode(LifecycleNode):
    """Plans the UAV's mission for the latest layouts and parameters and publishes it (a lifecycle node).

    :param adapters: factories of the adapters to attach, in order (``planner`` passes the recorder
        and the vehicle adapter, :mod:`.planner_main`); none by default.
    :param node_kwargs: passed to :class:`rclpy.node.Node` (e.g. ``context``, ``parameter_overrides``).
    :raises ScenarioError: the initial parameters make no valid mission.
    """

    def __init__(self, adapters: Sequence[AdapterFactory] = (), **node_kwargs: Any) -> None:
        super().__init__(PLANNER_NODE, **node_kwargs)
        self._active = False  # planning and publishing (lifecycle state active)
        self._adapters_active = False  # the managed adapters' on_activate ran (and on_deactivate not yet)
        self.plan_listeners: list[Callable[[PlanEvent], None]] = []
        self.message_hooks: list[Callable[[MessageRecord], None]] = []
        self.diagnostic_providers: list[Callable[[], DiagnosticStatus | list[DiagnosticStatus]]] = []
        self.last_plan: PlanEvent | None = None
        self._layouts = LayoutInputs()
        self._state = ("WARN", "waiting", f"waiting for {UE_LAYOUT_TOPIC} and {MBS_LAYOUT_TOPIC}")
        self._last_error = ""
        self._adapters: list[PlannerAdapter] = []
        #: The Planner kept between plans, the in-flight chains and the plan numbers.
        self._planning = NodePlanning()
        #: The default base of this run's files (flight log, mission files), fixed at start.
        self.default_log_path = default_log_path()

        self.params = ParameterSet(self, PLANNER_PARAMS, settings_from_values, self._on_parameters)
        autostart = bool(self.declare_parameter(
            AUTOSTART_PARAMETER, True, ParameterDescriptor(description=AUTOSTART_DESCRIPTION, read_only=True)).value)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._replan_timer = self.create_timer(self.settings.coalesce_delay, self._on_replan_timer,
                                               clock=steady, autostart=False)
        self._clock_timer = self.create_timer(CLOCK_POLL_PERIOD_S, self._on_clock_timer, clock=steady,
                                              autostart=False)
        self._pending_timer = self.create_timer(PENDING_POLL_PERIOD_S, self._on_pending_timer, clock=steady,
                                                autostart=False)
        #: The number of the plan published for the policy's last decision (0: none).
        self._decision_plan = 0
        # Created by configure, destroyed by cleanup/shutdown:
        self._path_pub: LifecyclePublisher | None = None
        self._waypoint_pub: LifecyclePublisher | None = None
        self._layout_subs: dict[str, Any] = {}
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)
        self.create_service(Trigger, REPLAN_SERVICE, self._on_replan_service, qos_profile=SERVICE_QOS)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics, clock=steady)
        for factory in adapters:
            self.attach(factory(self))
        if autostart:
            for transition in (self.trigger_configure, self.trigger_activate):
                if transition() != TransitionCallbackReturn.SUCCESS:
                    self.get_logger().error(f"autostart: {transition.__name__} failed; the node is "
                                            f"{self.lifecycle_state()}")
                    break
        else:
            self.get_logger().info("unconfigured (autostart is false): waiting for ~/change_state configure")
        self.publish_diagnostics()
        if self._active:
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

    def run_file(self, suffix: str) -> pathlib.Path:
        """``<log base name><suffix>`` next to this run's flight log (parameter ``mcap_path`` when
        an adapter declared it, else the default log path fixed at start), e.g. the mission file."""
        value = self.get_parameter(MCAP_PATH_PARAMETER).value if self.has_parameter(MCAP_PATH_PARAMETER) else ""
        base = log_file_for(str(value), self.default_log_path) or self.default_log_path
        return base.with_name(base.stem + suffix)

    @property
    def settings(self) -> PlannerSettings:
        """The current validated settings (mission, objective, smoothing, output period, frame)."""
        return self.params.settings

    # --- lifecycle ---------------------------------------------------------------------------

    def lifecycle_state(self) -> str:
        """Label of the current lifecycle state (``unconfigured``, ``inactive``, ``active``, ``finalized``,
        or a transition state such as ``configuring``)."""
        return str(self._state_machine.current_state[1])

    def _transition(self, name: str, state: LifecycleState, work: Callable[[], None],
                    base: Callable[[LifecycleState], TransitionCallbackReturn]) -> TransitionCallbackReturn:
        """Run ``work`` then rclpy's default callback (the managed entities: the lifecycle publishers);
        an exception is logged (rclpy would turn it into ERROR without a word) and gives FAILURE."""
        try:
            work()
            result = base(state)
        except Exception as err:
            self.get_logger().error(f"{name} failed: {err!r}")
            return TransitionCallbackReturn.FAILURE
        if result == TransitionCallbackReturn.SUCCESS:
            self.get_logger().info(f"{name}: from {state.label}")
        return result

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Create the path publishers and the layout subscriptions; an empty planner state."""
        def work() -> None:
            try:
                self._drop()
                self._path_pub = self.create_lifecycle_publisher(Path, PLANNED_PATH_TOPIC, LATCHED_QOS)
                self._waypoint_pub = self.create_lifecycle_publisher(Path, WAYPOINT_PATH_TOPIC, LATCHED_QOS)
                self._layout_subs = {
                    topic: self.create_subscription(PoseArray, topic, self._layout_callback(topic), LATCHED_QOS,
                                                    raw=True)
                    for topic in (UE_LAYOUT_TOPIC, MBS_LAYOUT_TOPIC)
                }
                self._layout_subs[UE_STATE_TOPIC] = self.create_subscription(
                    PointCloud2, UE_STATE_TOPIC, self._layout_callback(UE_STATE_TOPIC), LATCHED_QOS, raw=True)
            except Exception:
                self._drop()
                raise
            self._set_state("WARN", "waiting", f"waiting for {UE_LAYOUT_TOPIC} and {MBS_LAYOUT_TOPIC}")
        return self._transition("configure", state, work, super().on_configure)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Activate the adapters (recorder first), enable the publishers; plan at once if both layouts
        are known (and on every change from now on)."""
        def work() -> None:
            self._activate_adapters()
            self._active = True
        result = self._transition("activate", state, work, super().on_activate)
        if result == TransitionCallbackReturn.SUCCESS:
            self._schedule_replan()  # waiting for layouts: replan() says so on /diagnostics
        else:
            self._active = False
            self._deactivate_adapters()
        return result

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop planning and publishing, deactivate the adapters (recorder last); keep the layouts,
        the Planner and the last plan."""
        def work() -> None:
            self._stop_planning()
            self._deactivate_adapters()
        return self._transition("deactivate", state, work, super().on_deactivate)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Drop the layouts, the plans, the subscriptions and the path publishers (back to unconfigured)."""
        return self._transition("cleanup", state, self._drop, super().on_cleanup)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """As cleanup, from any state; from active the adapters are deactivated first (finalized: the
        adapters stay until the node is destroyed)."""
        def work() -> None:
            self._stop_planning()
            self._deactivate_adapters()
            self._drop()
        return self._transition("shutdown", state, work, super().on_shutdown)

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """A transition raised: drop everything and go back to unconfigured."""
        self.get_logger().error(f"lifecycle error in {state.label}: dropping the planner state")
        try:
            self._stop_planning()
            self._deactivate_adapters()
            self._drop()
        except Exception as err:
            self.get_logger().error(f"error processing failed: {err!r}")
            return TransitionCallbackReturn.FAILURE
        return TransitionCallbackReturn.SUCCESS

    def _activate_adapters(self) -> None:
        """``on_activate()`` of the managed adapters in order; if one raises, those before it are
        deactivated again and the error goes on (the transition fails)."""
        done: list[ManagedAdapter] = []
        try:
            for managed in self._managed_adapters():
                managed.on_activate()
                done.append(managed)
        except Exception:
            for managed in reversed(done):
                self._call_adapter(managed.on_deactivate)
            raise
        self._adapters_active = True

    def _deactivate_adapters(self) -> None:
        """``on_deactivate()`` of the managed adapters in reverse order (the recorder last), once per activation."""
        if not self._adapters_active:
            return
        self._adapters_active = False
        for managed in reversed(self._managed_adapters()):
            self._call_adapter(managed.on_deactivate)

    def _managed_adapters(self) -> list[ManagedAdapter]:
        """The adapters that take part in the lifecycle, in order of construction."""
        return [adapter for adapter in self._adapters if isinstance(adapter, ManagedAdapter)]

    def _call_adapter(self, call: Callable[[], None]) -> None:
        try:
            call()
        except Exception as err:  # one adapter's bug must not keep the others active
            self.get_logger().error(f"{call!r} failed: {err!r}")

    def _stop_planning(self) -> None:
        self._active = False
        self._replan_timer.cancel()
        self._clock_timer.cancel()
        self._pending_timer.cancel()

    def _drop(self) -> None:
        """Destroy the layout subscriptions and the path publishers; forget layouts and plans."""
        for sub in self._layout_subs.values():
            self.destroy_subscription(sub)
        self._layout_subs = {}
        for pub in (self._path_pub, self._waypoint_pub):
            if pub is not None:
                self.destroy_lifecycle_publisher(pub)
        self._path_pub = self._waypoint_pub = None
        self._layouts.clear()
        self._planning.forget()
        self.last_plan = None
        self._last_error = ""
        self._state = ("WARN", "waiting", f"waiting for {UE_LAYOUT_TOPIC} and {MBS_LAYOUT_TOPIC}")

    # --- inputs ------------------------------------------------------------------------------

    def _layout_callback(self, topic: str) -> Callable[[bytes], None]:
        def callback(data: bytes) -> None:
            self._on_layout(topic, data)
        return callback

    def _on_layout(self, topic: str, data: bytes) -> None:
        sub = self._layout_subs.get(topic)
        if sub is None:  # taken just before cleanup destroyed the subscription
            return
        self._emit(sub.topic_name, sub.msg_type, data, inbound=True, qos=LATCHED_QOS)
        settings = self.settings
        try:
            xy, changed = self._layouts.accept(topic, data, settings.frame_id, settings.mission.area)
        except ScenarioError as err:
            self._fail(f"layout rejected, keeping the last good one: {err}")
            return
        if not changed:  # a republished layout (a periodic publisher, a relay): no new plan
            self.get_logger().debug(f"{topic}: {xy.shape[0]} positions, unchanged: not replanning")
            return
        self.get_logger().info(f"{topic}: {xy.shape[0]} positions")
        self._schedule_replan()

    def _on_parameters(self, settings: PlannerSettings, changed: list[str]) -> None:
        self.get_logger().info(f"parameters changed: {', '.join(changed)}")
        if not set(changed) <= POLICY_PARAMETERS:  # the policy's own thresholds judge the next change
            self._schedule_replan()

    def _schedule_replan(self) -> None:
        """(Re)start the coalescing timer: one plan after the last change of a burst (only while active)."""
        if self._active:
            self._replan_timer.reset()

    def _on_replan_timer(self) -> None:
        self._replan_timer.cancel()
        self.replan(requested=False)

    def _on_pending_timer(self) -> None:
        """A change skipped for the replanning interval: judged again (the latest inputs) once it has passed."""
        if not self._active or not self._planning.policy.pending:
            self._pending_timer.cancel()
        elif self._planning.pending_due(self._flight_clock()):
            self._pending_timer.cancel()
            self.replan(requested=False)

    def _waiting_for_clock(self) -> bool:
        """True while ``use_sim_time`` is on and no ``/clock`` message has set the ROS time yet (it reads 0)."""
        clock = self.get_clock()
        return bool(getattr(clock, "ros_time_is_active", False)) and clock.now().nanoseconds == 0

    def _on_clock_timer(self) -> None:
        if not self._waiting_for_clock():
            self._clock_timer.cancel()
            self.replan(requested=False)

    def _on_replan_service(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success, response.message = self.replan()
        return response

    # --- planning ------------------------------------------------------------------------------

    def replan(self, requested: bool = True) -> tuple[bool, str]:
        """Plan for the current layouts and settings now and publish; returns (success, message).

        Only in the lifecycle state active; otherwise ``(False, "not active ...")`` and nothing happens.
        In flight, a change (``requested`` False: the node's timers) is put to the replanning policy first:
        a rest it skips is not published (``(False, "skipped: ...")``, the decision on /diagnostics); a
        request (``~/replan``, a direct call) always plans the rest."""
        self._replan_timer.cancel()
        if not self._active or self._path_pub is None or self._waypoint_pub is None:
            return False, f"not active (lifecycle state {self.lifecycle_state()}): not planning"
        ue, mbs = self._layouts.ue, self._layouts.mbs
        if ue is None or mbs is None:
            missing = " and ".join(self._layouts.missing())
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
        self._keep_flown_plan()
        flight = self._flight_clock()
        decisions = self._planning.policy.decisions
        try:
            planned = self._planning.plan(settings, mbs, ue, self._layouts.ue_motion, flight,
                                          self.get_clock().now().nanoseconds, requested=requested)
        except ScenarioError as err:
            if self._planning.policy.decisions > decisions:  # a refused rest: the decision goes with the error
                self._decision_plan = 0
            message = f"cannot plan, keeping the last plan: {err}"
            self._fail(message)
            return False, message
        except MemoryError:
            grid = mission.grid
            message = (f"cannot plan, keeping the last plan: out of memory for a {grid.nx} x {grid.ny} grid "
                       f"and {ue.shape[0]} UEs")
            self._fail(message)
            return False, message
        except Exception as err:  # a defect must not end the node: named on /diagnostics, the last plan kept
            message = f"cannot plan, keeping the last plan: {type(err).__name__}: {err}"
            self._fail(message)
            return False, message
        if isinstance(planned, Skipped):
            decision = planned.decision
            self._decision_plan = 0
            self.get_logger().info(f"replanning decision {decision.number}: {decision.message}")
            if decision.pending and self._pending_timer.is_canceled():
                self._pending_timer.reset()
            self.publish_diagnostics()
            return False, decision.message
        start_ns = planned.start_ns if planned.start_ns is not None else self.get_clock().now().nanoseconds
        event = self._planning.event(planned, settings, start_ns, began)
        plan, sequence, flown_eval = event.plan, event.sequence, event.flown
        self.last_plan = event
        self._decision_plan = sequence
        switch = (f" (in flight: the rest from step {plan.first_step}, t = {plan.start_time_s:g} s; "
                  f"{planned.decision.message})" if planned.chain else "")
        message = (f"plan {sequence}{switch}: {plan.objective} J={plan.objective_value:.6g}, capacity "
                   f"{flown_eval.capacity:.4g} bps/Hz, outage {flown_eval.outage:.3g}, {event.pose_count} poses "
                   f"over {mission.duration:g} s, planned in {plan.plan_seconds * 1e3:.1f} ms")
        self._set_state("OK", "planned", message)
        self.get_logger().info(message)
        for listener in list(self.plan_listeners):
            try:
                listener(event)
            except Exception as err:  # an adapter's bug must not stop planning
                self.get_logger().error(f"plan listener {listener!r} failed: {err!r}")
        # Published after the listeners have the plan: a subscriber never sees a path that the log (a
        # listener) did not get first, even when a stop signal follows at once.
        self.publish(self._path_pub, event.path_cdr, LATCHED_QOS)
        self.publish(self._waypoint_pub, event.waypoint_path_cdr, LATCHED_QOS)
        return True, message

    def _keep_flown_plan(self) -> None:
        """The plan an adapter's flight flies or prepares to fly stays held, whatever is planned meanwhile."""
        for adapter in self._adapters:
            if isinstance(adapter, FlyingPlan):
                sequence = adapter.flying_plan()
                if sequence is not None:
                    self._planning.flights.keep(sequence)

    def _flight_clock(self) -> FlightTime | None:
        """(mission time s, plan number, earliest switch s) of the flight an adapter is flying, or None."""
        for adapter in self._adapters:
            if isinstance(adapter, FlightClock):
                clock = adapter.flight_clock()
                if self._planning.flies(clock):
                    return clock
        return None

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
        lifecycle = self.lifecycle_state()
        if not self._active:  # not planning on purpose: OK, unless the last input was refused
            held = f" (plan {self.last_plan.sequence} stays latched)" if self.last_plan is not None else ""
            level = "WARN" if status == "error" else "OK"
            message = f"{lifecycle}: not planning{held}" + (f"; {message}" if status == "error" else "")
            status = lifecycle
        values: dict[str, object] = {"status": status, "lifecycle_state": lifecycle}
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
        for topic, xy in self._layouts.xy.items():
            values[f"{topic}_positions"] = 0 if xy is None else xy.shape[0]
        values["last_error"] = self._last_error
        return conv.diagnostic_status(level, DIAGNOSTIC_NAME, message, self.get_fully_qualified_name(), values)

    def publish_diagnostics(self) -> None:
        """Publish /diagnostics now: the planner's status and those of the diagnostic providers."""
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [self.diagnostic_status(), replan_status(self._planning.policy, self._planning.last_decision,
                                                              self._decision_plan, self.get_fully_qualified_name())]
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
        thread (rclpy's publish is thread-safe; ``on_message`` runs on the caller's thread).
        A lifecycle publisher that is not activated publishes nothing (and adapters see nothing)."""
        if isinstance(publisher, LifecyclePublisher) and not publisher.is_activated:
            return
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
