"""The one interface between the planner node and its adapters (MCAP recorder, vehicle link).

An adapter is constructed with the node, ``factory(node)``, in the order given to
:class:`~.planner_node.PlannerNode`. This module is the interface only and imports no
implementation: the implementations live in :mod:`.adapters`, and the composition root,
``planner``'s ``main()`` (:mod:`.planner_main`), builds them explicitly (there is no registry of
module names). The node then calls an adapter through :class:`PlannerAdapter`:

- ``on_plan(event)`` on the executor after each new plan is published (hand anything slow to a
  thread of your own);
- ``on_message(record)`` for every message received on the layout topics (the exact serialized
  bytes) and every message published through :meth:`PlannerNode.publish` — by the node *or by
  another adapter*: that is how adapters meet (topics), e.g. the vehicle adapter publishes its
  MAVLink records on ``/mavlink/mission`` and its pose on ``vehicle_pose``, and the recorder
  writes what it sees there, neither knowing the other;
- ``diagnostics()`` for its DiagnosticStatus entries on each ``/diagnostics``;
- ``on_activate()`` / ``on_deactivate()`` of an adapter that also implements :class:`ManagedAdapter`
  (both default adapters do): the node's lifecycle transitions, see below;
- ``close()`` when the node is destroyed (reverse order of construction);
- ``flight_clock()`` of an adapter that also implements :class:`FlightClock`.

Lifecycle. Adapters are constructed with the node (they declare their parameters, services and
publishers then, so that *configure* finds every parameter declared) and closed when it is
destroyed. What they do to the outside world belongs to the state *active*, as in Nav2's
lifecycle servers: the node calls ``on_activate()`` of each :class:`ManagedAdapter` in order of
construction (the recorder first, so that it records what the others do from their start) during
*activate*, before it plans, and ``on_deactivate()`` in reverse order (the recorder last, so that
it records what the others do on their way out) during *deactivate*, after it stopped planning,
and during *shutdown* or error processing from *active*. The MCAP recorder opens a new file on
each activation and finalises it on deactivation (:mod:`~uav_cell_planner.ros.adapters.recorder`); the
vehicle adapter opens its MAVLink link on activation and closes it on deactivation, commanding
LOITER first if a flight is running (:mod:`~uav_cell_planner.ros.adapters.vehicle`). An adapter
that raises in ``on_activate`` fails the transition (the ones already activated are deactivated
again). Adapters without these methods live in every state. Outside the state *active* the node
does not plan, so ``on_plan`` is not called, and no layout is received while it is unconfigured;
``on_message`` and ``diagnostics()`` are called in every state.

What an adapter may use of the node: the rclpy ``Node`` API (parameters, services, publishers,
guard conditions, logger, clock), ``node.settings``, ``node.last_plan``, ``node.publish(...)``,
``node.publish_diagnostics()`` and ``node.run_file(suffix)`` (a file of this run next to its flight
log), plus the helpers of this module (:class:`ParamSpec`, :func:`diagnostic_status`). Adapters
never set attributes on the node and never import each other.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Callable, Protocol, runtime_checkable

from .conversions import diagnostic_status
from .parameters import ParamSpec

if TYPE_CHECKING:
    from diagnostic_msgs.msg import DiagnosticStatus

    from .planning import FlightTime

    from .events import MessageRecord, PlanEvent
    from .planner_node import PlannerNode


@runtime_checkable
class PlannerAdapter(Protocol):
    """What the node calls on an adapter (see the module docstring)."""

    def on_plan(self, event: "PlanEvent") -> None: ...

    def on_message(self, record: "MessageRecord") -> None: ...

    def diagnostics(self) -> list["DiagnosticStatus"]: ...

    def close(self) -> None: ...


@runtime_checkable
class ManagedAdapter(Protocol):
    """An adapter that takes part in the node's lifecycle (see the module docstring).

    ``on_activate()`` starts what it does to the outside world (open a file, a link); it runs on the
    executor during the transition, so it must not block for long (open, do not wait for a peer).
    ``on_deactivate()`` stops it and returns once it has (a file finalised, a link closed); called
    only after a successful ``on_activate()``.
    """

    def on_activate(self) -> None: ...

    def on_deactivate(self) -> None: ...


@runtime_checkable
class FlightClock(Protocol):
    """An adapter that flies the plans (the vehicle adapter) also tells the node the mission clock.

    ``flight_clock()`` is ``(t_s, plan_sequence, earliest_switch_s)`` (or with a fourth element,
    ``hover_xy_m``: where the vehicle holds at rest when a rest may take over in that hold, which then
    starts there with velocity 0, or None; and a fifth, ``cut``: ``(write_from_s, room_s)``, when the
    rest's write can go out at the earliest and how long after it a rest may begin on the leg the vehicle
    flies, cutting it, or None) while a flight is on its
    mission clock: the mission time now, s, the node's number of the plan being flown, and the
    earliest mission time at which the vehicle can take a new rest over (it keeps the items it is
    flying and the next ones, :func:`~uav_cell_planner.mavlink.flyable.continue_mission`); None
    otherwise. While it is not None the node plans only the rest of the mission, from the flown
    plan's state at the first step boundary after both ``t_s + replan_margin`` and
    ``earliest_switch_s``, or the cut's when that is sooner
    (:func:`~uav_cell_planner.core.replan_state.earliest_cut_s`; doc/model.md, "Replanning the remainder").
    """

    def flight_clock(self) -> "FlightTime | None": ...


@runtime_checkable
class FlyingPlan(Protocol):
    """An adapter that flies the plans may also tell which plan a flight flies or prepares to fly,
    already before its mission clock runs (take-off, run-up): ``flying_plan()`` is that plan's number
    or None. The node keeps that plan's chain however many whole plans it makes meanwhile
    (:meth:`~uav_cell_planner.core.replan_state.ReplanState.keep`), so that the flight's rests continue it."""

    def flying_plan(self) -> int | None: ...


#: Builds an adapter for a node.
AdapterFactory = Callable[["PlannerNode"], PlannerAdapter]


__all__ = ["AdapterFactory", "FlightClock", "FlyingPlan", "ManagedAdapter", "ParamSpec", "PlannerAdapter", "diagnostic_status"]
