"""Names and QoS of the planner's ROS interfaces: the one place every node, test and tool asks.

Topics are relative (they follow the node's namespace) except ``/diagnostics``,
which is absolute by ROS convention.
"""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: Node names.
PLANNER_NODE = "uav_cell_planner"
LAYOUT_PUBLISHER_NODE = "layout_publisher"

#: Inputs, geometry_msgs/msg/PoseArray in the map frame (x east, y north, m; z ignored).
UE_LAYOUT_TOPIC = "ue_layout"
MBS_LAYOUT_TOPIC = "mbs_layout"
#: Input, sensor_msgs/msg/PointCloud2: UE positions and velocities (fields x, y, vx, vy; map frame,
#: m and m/s; header.stamp = when the positions hold, 0 = the mission start), see ros/ue_state.py.
#: The latest of ``ue_state`` and ``ue_layout`` is the UE layout (a PoseArray: static UEs).
UE_STATE_TOPIC = "ue_state"
#: Outputs, nav_msgs/msg/Path: the flown (smoothed) trajectory and the raw DP waypoints.
PLANNED_PATH_TOPIC = "planned_path"
WAYPOINT_PATH_TOPIC = "waypoint_path"
#: diagnostic_msgs/msg/DiagnosticArray.
DIAGNOSTICS_TOPIC = "/diagnostics"
#: Names of the planner's and its adapters' DiagnosticStatus entries on /diagnostics.
PLANNER_DIAGNOSTIC = f"{PLANNER_NODE}: planner"
FLIGHT_DIAGNOSTIC = "uav_cell_planner: flight"
#: The in-flight replanning policy's decisions (ros/replan_diagnostics.py).
REPLAN_DIAGNOSTIC = f"{PLANNER_NODE}: replanning"
#: std_srvs/srv/Trigger, private to the node (``/uav_cell_planner/replan``).
REPLAN_SERVICE = "~/replan"

#: Layouts and paths: reliable, transient local, depth 1 ("latched"), so a late joiner
#: (a planner started after the layout, RViz, Foxglove, a mission bridge) gets the last one.
LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

#: The node's services: reliable, keep all. The default service QoS keeps the last 10 requests,
#: so a burst of calls (several clients, a script) lost the others and their callers waited forever.
SERVICE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_ALL,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: /diagnostics as diagnostic_updater publishes it: reliable, volatile.
DIAGNOSTICS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
