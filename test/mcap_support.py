"""Helpers of the MCAP tests: core plans as ROS messages, recorded through the real PlannerLog.

The Path conversion here is a small local one following the log contract
(:func:`uav_cell_planner.core.mission_stamps_ns`, z = UAV height, yaw = heading).
"""
from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import Pose, PoseArray, PoseStamped
from nav_msgs.msg import Path
from rclpy.serialization import serialize_message

from uav_cell_planner.core import Mission, Planner, random_layout, sample_times
from uav_cell_planner.core import mission_stamps_ns
from uav_cell_planner.ros.flight_log.planner_log import PlannerLog
from uav_cell_planner.ros.conversions import time_msg as to_time


def layout_msg(xy: np.ndarray, frame_id: str = "map", stamp_ns: int = 0) -> PoseArray:
    msg = PoseArray()
    msg.header.frame_id = frame_id
    msg.header.stamp = to_time(stamp_ns)
    for x, y in np.asarray(xy, dtype=float):
        pose = Pose()
        pose.position.x, pose.position.y = float(x), float(y)
        pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


def path_msg(traj, uav_height: float, mission_start_ns: int, frame_id: str = "map") -> Path:
    msg = Path()
    msg.header.frame_id = frame_id
    msg.header.stamp = to_time(mission_start_ns)
    stamps = mission_stamps_ns(mission_start_ns, traj.times_s)
    for (x, y), yaw, stamp in zip(traj.xy_m, traj.headings_rad(), stamps):
        pose = PoseStamped()
        pose.header.frame_id = frame_id
        pose.header.stamp = to_time(int(stamp))
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = float(x), float(y), float(uav_height)
        pose.pose.orientation.z, pose.pose.orientation.w = math.sin(yaw / 2.0), math.cos(yaw / 2.0)
        msg.poses.append(pose)
    return msg


def record_core_plans(path, seeds=(1, 2), mission: Mission | None = None, output_period_s: float = 1.0,
                      objective: str = "pf", start_ns: int = 1_800_000_000_000_000_000):
    """Record one plan per seed as the node would; return the layout bytes written (ue, mbs) per plan."""
    mission = mission or Mission()
    log = PlannerLog.open(path)
    log.record_parameters({"objective": objective, "output_period": output_period_s,
                           **{k: v for k, v in mission.to_dict().items()}}, start_ns)
    written = []
    t = start_ns
    for seed in seeds:
        layout = random_layout(seed, 4, 30, mission.area)
        ue = serialize_message(layout_msg(layout.ue_xy, stamp_ns=t))
        mbs = serialize_message(layout_msg(layout.mbs_xy, stamp_ns=t))
        log.record_layout("ue_layout", ue, t)
        log.record_layout("mbs_layout", mbs, t + 1000)
        planner = Planner(mission, layout)
        plan = planner.plan(objective)
        mission_start = t + 5_000_000
        flown = plan.trajectory(sample_times(mission.duration, output_period_s))
        log.record_plan(plan=plan, planner=planner,
                        planned_path=path_msg(flown, mission.uav_height, mission_start),
                        waypoint_path=path_msg(plan.waypoint_trajectory(), mission.uav_height, mission_start),
                        mission_start_ns=mission_start, output_period_s=output_period_s,
                        ue_layout=ue, mbs_layout=mbs, log_time_ns=t + 2_000_000)
        written.append((ue, mbs))
        t += 1_000_000_000
    log.close()
    return written
