"""What the planner's log holds: topic names, standard types and QoS, and the parameter records.

Every topic uses a standard ROS 2 type, so ``ros2 bag play`` and Foxglove need nothing of ours.

=============================== ===================================== ==========================
topic                           type                                  QoS (offered)
=============================== ===================================== ==========================
``/ue_layout``                  ``geometry_msgs/msg/PoseArray``       reliable, transient local, 1
``/mbs_layout``                 ``geometry_msgs/msg/PoseArray``       reliable, transient local, 1
``/planned_path``               ``nav_msgs/msg/Path``                 reliable, transient local, 1
``/waypoint_path``              ``nav_msgs/msg/Path``                 reliable, transient local, 1
``/diagnostics``                ``diagnostic_msgs/msg/DiagnosticArray`` reliable, volatile, 10
``/uav_cell_planner/parameters``  ``rcl_interfaces/msg/ParameterEvent`` reliable, transient local, 1
``/uav_cell_planner/plan_inputs`` ``rcl_interfaces/msg/ParameterEvent`` reliable, transient local, 1
``/mavlink/mission``            ``diagnostic_msgs/msg/DiagnosticArray`` reliable, volatile, 100
``/layout_markers``             ``visualization_msgs/msg/MarkerArray`` reliable, transient local, 1
``/sir_map``                    ``nav_msgs/msg/OccupancyGrid``        reliable, transient local, 1
``/vehicle_pose``               ``geometry_msgs/msg/PoseStamped``     reliable, volatile, 10
``/planned_pose``               ``geometry_msgs/msg/PoseStamped``     reliable, volatile, 10
``/flight_progress``            ``std_msgs/msg/Float64MultiArray``    reliable, volatile, 10
=============================== ===================================== ==========================

``/ue_state`` (``sensor_msgs/msg/PointCloud2``, reliable, transient local, 1: moving UEs) is recorded
too, its channel added with its first message (:data:`ON_FIRST_MESSAGE`).
``/mavlink/mission`` and the last three are what the vehicle adapter publishes; the recorder
writes every message published there (it does not know the vehicle adapter).

The names above are those of a node ``/uav_cell_planner`` in the root namespace: a log records
every topic as the node resolves it (namespace and remaps applied: under ``-r __ns:=/uav1`` the
layouts are ``/uav1/ue_layout``, the parameter records ``/uav1/uav_cell_planner/parameters``;
``/diagnostics`` stays absolute), and names the mapping in a metadata record
(:data:`METADATA_NAME`), by which readers find each topic (:meth:`~.reader.LogContents.topic`).

Parameter records are ``ParameterEvent`` snapshots (``node`` = the planner's node name, every
value in ``new_parameters``) on private topics, not on ``/parameter_events``, so that replaying a
log never injects parameter events into a live graph.
"""
from __future__ import annotations

import math
from typing import Any, Callable, Mapping

from .rosbag2_format import Qos

UE_LAYOUT = "/ue_layout"
MBS_LAYOUT = "/mbs_layout"
UE_STATE = "/ue_state"
PLANNED_PATH = "/planned_path"
WAYPOINT_PATH = "/waypoint_path"
DIAGNOSTICS = "/diagnostics"
PARAMETERS = "/uav_cell_planner/parameters"
PLAN_INPUTS = "/uav_cell_planner/plan_inputs"
MAVLINK_MISSION = "/mavlink/mission"
LAYOUT_MARKERS = "/layout_markers"
SIR_MAP = "/sir_map"
VEHICLE_POSE = "/vehicle_pose"
PLANNED_POSE = "/planned_pose"
FLIGHT_PROGRESS = "/flight_progress"

#: Each topic as the node names it (resolved against the node's namespace and name, and its remaps).
RELATIVE: dict[str, str] = {
    UE_LAYOUT: "ue_layout",
    MBS_LAYOUT: "mbs_layout",
    UE_STATE: "ue_state",
    PLANNED_PATH: "planned_path",
    WAYPOINT_PATH: "waypoint_path",
    DIAGNOSTICS: "/diagnostics",
    PARAMETERS: "~/parameters",
    PLAN_INPUTS: "~/plan_inputs",
    MAVLINK_MISSION: "mavlink/mission",
    LAYOUT_MARKERS: "layout_markers",
    SIR_MAP: "sir_map",
    VEHICLE_POSE: "vehicle_pose",
    PLANNED_POSE: "planned_pose",
    FLIGHT_PROGRESS: "flight_progress",
}
#: Name of the log's metadata record that maps each topic above to its recorded (resolved) name.
METADATA_NAME = "uav_cell_planner"

LATCHED = Qos(depth=1, reliable=True, transient_local=True)

#: topic -> (type name, offered QoS)
TOPICS: dict[str, tuple[str, Qos]] = {
    UE_LAYOUT: ("geometry_msgs/msg/PoseArray", LATCHED),
    MBS_LAYOUT: ("geometry_msgs/msg/PoseArray", LATCHED),
    PLANNED_PATH: ("nav_msgs/msg/Path", LATCHED),
    WAYPOINT_PATH: ("nav_msgs/msg/Path", LATCHED),
    DIAGNOSTICS: ("diagnostic_msgs/msg/DiagnosticArray", Qos(depth=10)),
    PARAMETERS: ("rcl_interfaces/msg/ParameterEvent", LATCHED),
    PLAN_INPUTS: ("rcl_interfaces/msg/ParameterEvent", LATCHED),
    MAVLINK_MISSION: ("diagnostic_msgs/msg/DiagnosticArray", Qos(depth=100)),
    LAYOUT_MARKERS: ("visualization_msgs/msg/MarkerArray", LATCHED),
    SIR_MAP: ("nav_msgs/msg/OccupancyGrid", LATCHED),
    VEHICLE_POSE: ("geometry_msgs/msg/PoseStamped", Qos(depth=10)),
    PLANNED_POSE: ("geometry_msgs/msg/PoseStamped", Qos(depth=10)),
    FLIGHT_PROGRESS: ("std_msgs/msg/Float64MultiArray", Qos(depth=10)),
}
#: Topics whose channel is added with their first message, not when the log is opened (the
#: channels of :data:`TOPICS`), so that a log of a run without them has exactly the channels it had
#: before they existed: topic -> (type name, offered QoS).
ON_FIRST_MESSAGE: dict[str, tuple[str, Qos]] = {UE_STATE: ("sensor_msgs/msg/PointCloud2", LATCHED)}
#: Every topic a log may hold.
ALL_TOPICS: dict[str, tuple[str, Qos]] = {**TOPICS, **ON_FIRST_MESSAGE}
#: The received layout topics, recorded as the exact bytes received.
LAYOUTS = (UE_LAYOUT, MBS_LAYOUT, UE_STATE)
#: Topics recorded as published (by the node or an adapter), message by message.
RECORDED_AS_PUBLISHED = frozenset({DIAGNOSTICS, MAVLINK_MISSION, VEHICLE_POSE, PLANNED_POSE, FLIGHT_PROGRESS})


def resolved_topics(resolve: Callable[[str], str]) -> dict[str, str]:
    """Each topic of :data:`ALL_TOPICS` -> its name resolved by ``resolve`` (``node.resolve_topic_name``)."""
    return {topic: resolve(RELATIVE[topic]) for topic in ALL_TOPICS}


def to_time(stamp_ns: int) -> Any:
    """``builtin_interfaces/Time`` of ``stamp_ns`` (ns since the epoch, >= 0)."""
    from builtin_interfaces.msg import Time

    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def from_time(stamp: Any) -> int:
    """ns of a ``builtin_interfaces/Time``."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _parameter_value(name: str, value: Any) -> Any:
    """``rcl_interfaces/ParameterValue`` of a Python value (bool, int, float, str or list of one of them)."""
    from rcl_interfaces.msg import ParameterType, ParameterValue

    out = ParameterValue()
    if isinstance(value, bool):
        out.type, out.bool_value = ParameterType.PARAMETER_BOOL, value
    elif isinstance(value, int):
        out.type, out.integer_value = ParameterType.PARAMETER_INTEGER, value
    elif isinstance(value, float):
        out.type, out.double_value = ParameterType.PARAMETER_DOUBLE, value
    elif isinstance(value, str):
        out.type, out.string_value = ParameterType.PARAMETER_STRING, value
    elif isinstance(value, (bytes, bytearray)):
        out.type, out.byte_array_value = ParameterType.PARAMETER_BYTE_ARRAY, [bytes([b]) for b in value]
    elif value is None:
        out.type = ParameterType.PARAMETER_NOT_SET
    else:
        items = list(value)
        if all(isinstance(v, bool) for v in items) and items:
            out.type, out.bool_array_value = ParameterType.PARAMETER_BOOL_ARRAY, items
        elif all(isinstance(v, int) and not isinstance(v, bool) for v in items) and items:
            out.type, out.integer_array_value = ParameterType.PARAMETER_INTEGER_ARRAY, items
        elif all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in items):
            out.type, out.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, [float(v) for v in items]
        elif all(isinstance(v, str) for v in items):
            out.type, out.string_array_value = ParameterType.PARAMETER_STRING_ARRAY, items
        else:
            raise TypeError(f"parameter {name!r}: cannot record value {value!r}")
    return out


def _python_value(value: Any) -> Any:
    """Python value of an ``rcl_interfaces/ParameterValue`` (lists for arrays)."""
    from rcl_interfaces.msg import ParameterType as T

    return {
        T.PARAMETER_NOT_SET: lambda: None,
        T.PARAMETER_BOOL: lambda: bool(value.bool_value),
        T.PARAMETER_INTEGER: lambda: int(value.integer_value),
        T.PARAMETER_DOUBLE: lambda: float(value.double_value),
        T.PARAMETER_STRING: lambda: str(value.string_value),
        T.PARAMETER_BYTE_ARRAY: lambda: b"".join(bytes(b) for b in value.byte_array_value),
        T.PARAMETER_BOOL_ARRAY: lambda: [bool(v) for v in value.bool_array_value],
        T.PARAMETER_INTEGER_ARRAY: lambda: [int(v) for v in value.integer_array_value],
        T.PARAMETER_DOUBLE_ARRAY: lambda: [float(v) for v in value.double_array_value],
        T.PARAMETER_STRING_ARRAY: lambda: [str(v) for v in value.string_array_value],
    }[value.type]()


def snapshot_event(values: Mapping[str, Any], node_name: str, stamp_ns: int) -> Any:
    """A ``ParameterEvent`` whose ``new_parameters`` hold every entry of ``values`` (sorted by name).

    Values may also be ``rclpy.parameter.Parameter`` objects (their ``.value`` is used).
    """
    from rcl_interfaces.msg import Parameter, ParameterEvent

    event = ParameterEvent(node=node_name, stamp=to_time(stamp_ns))
    for name in sorted(values):
        value = values[name]
        value = getattr(value, "value", value) if not isinstance(value, (str, bytes, list, tuple)) else value
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"parameter {name!r}: non-finite value {value!r} cannot be replayed")
        event.new_parameters.append(Parameter(name=name, value=_parameter_value(name, value)))
    return event


def event_values(event: Any) -> dict[str, Any]:
    """The ``new_parameters`` and ``changed_parameters`` of a ``ParameterEvent`` as a dict."""
    out: dict[str, Any] = {}
    for param in list(event.new_parameters) + list(event.changed_parameters):
        out[param.name] = _python_value(param.value)
    return out
