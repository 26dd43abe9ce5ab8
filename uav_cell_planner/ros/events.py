"""What the planner node tells its listeners: each plan published (:class:`PlanEvent`) and each message
received or published (:class:`MessageRecord`).

Handed to the adapters (:class:`~.adapter.PlannerAdapter`'s ``on_plan`` and ``on_message``) by
:class:`~.planner_node.PlannerNode`; times are ROS times, ns, mission times s (doc/ros.md).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

from nav_msgs.msg import Path
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message

from ..core import Evaluation, Plan, Planner, Trajectory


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
    :param sequence: 1 for the node's first plan, then counting up (also across lifecycle cleanups).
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
    #: A rest replanned in flight: the number of the plan whose flight it continues (0: a first plan).
    continues: int = 0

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
