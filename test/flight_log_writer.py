"""A planner node's MCAP log of one flight, written call by call as the node writes it (``PlannerLog``: parameters,
the MBS layout, every ``ue_state`` cloud received, the plan with its inputs and paths, ``vehicle_pose`` at 5 Hz of
node time, ``flight_progress``), with the vehicle exactly on the plan (or offset from it): the input of the
``score-flight`` tests, and of the example in doc/study.md::

    .venv/bin/python test/flight_log_writer.py /tmp/flight.mcap
    .venv/bin/uav-cell-reproduce score-flight /tmp/flight.mcap
"""
from __future__ import annotations

import sys

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from mcap_support import layout_msg, path_msg
from uav_cell_planner.core import DEFAULT_MISSION, Planner, sample_times
from uav_cell_planner.core.ue_motion import random_waypoint_network
from uav_cell_planner.ros.flight_log.planner_log import PlannerLog
from uav_cell_planner.ros.ue_state import ue_state_cloud

START_NS = 1_800_000_000_000_000_000
MISSION = DEFAULT_MISSION  # T = 240 s, delta = 8 s
PROGRESS_FIELDS = ("t_s", "late_s", "behind_m", "error_m", "cross_m", "speed_cmd_mps", "predicted_arrival_s",
                   "mission_seq", "ground_speed_mps")  # ros/adapters/flight.py, in this order


def mission_ns(t_s: float) -> int:
    """ROS time, ns, of mission time ``t_s`` (s)."""
    return START_NS + int(round(t_s * 1e9))


def write_flight_log(path, *, stream: bool = True, speedup: float = 1.0, offset_m=(0.0, 0.0), poses: bool = True,
                     seed: int = 4):
    """A node log of one flight of the plan on the first ``ue_state`` cloud's positions (random-waypoint UEs at
    1.5 m/s, 1 Hz); the vehicle at the plan's position (plus ``offset_m``) every 0.2 s of node time; the mission clock
    (``flight_progress`` t_s) running ``speedup`` times node time. Returns (plan, RWP network)."""
    net = random_waypoint_network(seed, 4, 60, MISSION.area, 1.5, 5.0)
    log = PlannerLog.open(path)
    log.record_parameters({"objective": "pf", "smoothing": "bezier", "replan_margin": 4.0, "output_period": 1.0,
                           **MISSION.to_dict()}, START_NS - 10**10)
    mbs = serialize_message(layout_msg(net.mbs_xy, stamp_ns=START_NS - 10**10))
    log.record_layout("mbs_layout", mbs, START_NS - 10**10)
    first = net.layout_at(0.0)
    cloud0 = serialize_message(ue_state_cloud(first.ue_xy, first.ue_velocity, "map", START_NS))
    ue_layout = serialize_message(layout_msg(first.ue_xy, stamp_ns=START_NS - 10**10))
    if stream:
        log.record_layout("ue_state", cloud0, START_NS - 9 * 10**9)
    else:
        log.record_layout("ue_layout", ue_layout, START_NS - 9 * 10**9)
    planner = Planner(MISSION, first.frozen())  # as the study's plan-once: the UEs where they are at t = 0
    plan = planner.plan("pf", "bezier")
    planned = plan.trajectory(sample_times(MISSION.duration, 1.0))
    log.record_plan(plan=plan, planner=planner, planned_path=path_msg(planned, MISSION.uav_height, START_NS),
                    waypoint_path=path_msg(plan.waypoint_trajectory(), MISSION.uav_height, START_NS),
                    mission_start_ns=START_NS, output_period_s=1.0, ue_layout=ue_layout, mbs_layout=mbs,
                    log_time_ns=START_NS - 8 * 10**9, ue_state=cloud0 if stream else None, visuals=False)
    node_s = np.arange(-5.0, MISSION.duration / speedup + 3.0, 0.2)  # node time since the mission start
    mission_s = node_s * speedup
    xy = plan.trajectory(np.clip(mission_s, 0.0, MISSION.duration)).xy_m + np.asarray(offset_m)
    events = []
    for ns, t, (x, y) in zip(node_s, mission_s, xy):
        node_ns = START_NS + int(round(ns * 1e9))
        if poses:
            pose = PoseStamped()
            pose.header.frame_id = "map"
            pose.header.stamp.sec, pose.header.stamp.nanosec = divmod(node_ns, 10**9)
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = float(x), float(y), 30.0
            events.append((node_ns, 0, "pose", pose))
        if 0.0 <= t <= MISSION.duration:
            progress = Float64MultiArray()
            progress.layout.dim = [MultiArrayDimension(label=",".join(PROGRESS_FIELDS), size=9, stride=9)]
            progress.data = [float(t)] + [0.0] * 8
            events.append((node_ns + 1000, 1, "progress", progress))
    if stream:
        for i in range(1, int(MISSION.duration) + 1):  # 1 Hz of mission time, stamped on the mission clock
            state = net.layout_at(float(i))
            cloud = serialize_message(ue_state_cloud(state.ue_xy, state.ue_velocity, "map", mission_ns(i)))
            events.append((START_NS + int(round(i / speedup * 1e9)) + 5000, 2, "cloud", cloud))
    for node_ns, _, kind, msg in sorted(events, key=lambda e: (e[0], e[1])):
        if kind == "pose":
            log.record_published("/vehicle_pose", msg, node_ns)
        elif kind == "progress":
            log.record_published("/flight_progress", msg, node_ns)
        else:
            log.record_layout("ue_state", msg, node_ns)
    log.close()
    return plan, net


if __name__ == "__main__":
    write_flight_log(sys.argv[1])
    print(sys.argv[1])
