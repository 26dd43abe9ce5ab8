"""The one interface between the planner node and its adapters (MCAP recorder, vehicle link).

An adapter is constructed with the node, ``factory(node)``, in the order given to
:class:`~.planner_node.PlannerNode` (``planner``'s ``main()`` passes :data:`DEFAULT_ADAPTERS`
explicitly; there is no registry of module names). The node then calls it through
:class:`PlannerAdapter`:

- ``on_plan(event)`` on the executor after each new plan is published (hand anything slow to a
  thread of your own);
- ``on_message(record)`` for every message received on the layout topics (the exact serialized
  bytes) and every message published through :meth:`PlannerNode.publish` — by the node *or by
  another adapter*: that is how adapters meet (topics), e.g. the vehicle adapter publishes its
  MAVLink records on ``/mavlink/mission`` and its pose on ``vehicle_pose``, and the recorder
  writes what it sees there, neither knowing the other;
- ``diagnostics()`` for its DiagnosticStatus entries on each ``/diagnostics``;
- ``close()`` when the node is destroyed (reverse order of construction);
- ``flight_clock()`` of an adapter that also implements :class:`FlightClock`.

The node is a lifecycle node; adapters do not take part in its transitions: they are constructed
with it and closed when it is destroyed, in whatever state it is. Outside the state *active* the
node does not plan, so ``on_plan`` is not called, and no layout is received while it is unconfigured.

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

    from .planner_node import MessageRecord, PlanEvent, PlannerNode


@runtime_checkable
class PlannerAdapter(Protocol):
    """What the node calls on an adapter (see the module docstring)."""

    def on_plan(self, event: "PlanEvent") -> None: ...

    def on_message(self, record: "MessageRecord") -> None: ...

    def diagnostics(self) -> list["DiagnosticStatus"]: ...

    def close(self) -> None: ...


@runtime_checkable
class FlightClock(Protocol):
    """An adapter that flies the plans (the vehicle adapter) also tells the node the mission clock.

    ``flight_clock()`` is ``(t_s, plan_sequence, earliest_switch_s)`` while a flight is on its
    mission clock: the mission time now, s, the node's number of the plan being flown, and the
    earliest mission time at which the vehicle can take a new rest over (it keeps the items it is
    flying and the next ones, :func:`~uav_cell_planner.mavlink.flyable.continue_mission`); None
    otherwise. While it is not None the node plans only the rest of the mission, from the flown
    plan's state at the first step boundary after both ``t_s + replan_margin`` and
    ``earliest_switch_s`` (doc/model.md, "Replanning the remainder").
    """

    def flight_clock(self) -> tuple[float, int, float] | None: ...


#: Builds an adapter for a node.
AdapterFactory = Callable[["PlannerNode"], PlannerAdapter]


def default_adapters() -> tuple[AdapterFactory, ...]:
    """The adapters of ``planner``, in order: the MCAP recorder first (so that it sees what the
    others publish from their start), then the vehicle link."""
    from ..log.node_recorder import NodeRecorder
    from ..mavlink.node_vehicle import NodeVehicle

    return (NodeRecorder, NodeVehicle)


__all__ = ["AdapterFactory", "FlightClock", "ParamSpec", "PlannerAdapter", "default_adapters", "diagnostic_status"]
