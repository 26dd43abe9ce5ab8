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
- ``close()`` when the node is destroyed (reverse order of construction).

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


#: Builds an adapter for a node.
AdapterFactory = Callable[["PlannerNode"], PlannerAdapter]


def default_adapters() -> tuple[AdapterFactory, ...]:
    """The adapters of ``planner``, in order: the MCAP recorder first (so that it sees what the
    others publish from their start), then the vehicle link."""
    from ..log.node_recorder import NodeRecorder
    from ..mavlink.node_vehicle import NodeVehicle

    return (NodeRecorder, NodeVehicle)


__all__ = ["AdapterFactory", "ParamSpec", "PlannerAdapter", "default_adapters", "diagnostic_status"]
