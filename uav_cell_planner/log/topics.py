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
(:data:`METADATA_NAME`), by which readers find each topic (:meth:`~.contents.LogContents.topic`).

Parameter records are ``ParameterEvent`` snapshots (``node`` = the planner's node name, every
value in ``new_parameters``) on private topics, not on ``/parameter_events``, so that replaying a
log never injects parameter events into a live graph; they are built and read on the ROS side
(:mod:`uav_cell_planner.ros.flight_log.parameter_events`): this module names topics, types and QoS only.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Callable

from .rosbag2_format import Qos, parse_offered_qos_profiles

if TYPE_CHECKING:
    from .contents import LogContents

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


def topic_qos(contents: "LogContents") -> dict[str, Qos]:
    """Topic -> the first offered QoS recorded for it in a log (default QoS if none)."""
    out: dict[str, Qos] = {}
    for channel in contents.channels.values():
        profiles = parse_offered_qos_profiles(channel.metadata.get("offered_qos_profiles", ""))
        out[channel.topic] = profiles[0] if profiles else Qos()
    return out
