"""uav-cell-reproduce score-flight: a flown flight scored from a real MCAP log against the true UE motion.

The logs here are written with the project's own MCAP writer, the node's ``PlannerLog``, call by call as the
node writes them in a flight (parameters, every ``ue_state`` cloud received, the MBS layout, the plan with its
inputs and paths, ``vehicle_pose`` at 5 Hz and ``flight_progress``), not by flying a vehicle: a real flight
(SITL) takes minutes and its poses do not follow the plan exactly, which is what the central check needs. They
are read back by the project's MCAP reader (``log.read_log``) and decoded with rclpy, as for any node log.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from geometry_msgs.msg import PoseStamped
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from mcap_support import layout_msg, path_msg
from uav_cell_planner.core import DEFAULT_MISSION, Layout, Planner, ScenarioError, sample_times
from uav_cell_planner.core.ue_motion import random_waypoint_network
from uav_cell_planner.log import read_log
from uav_cell_planner.ros.flight_log.flown import flight_inputs
from uav_cell_planner.ros.flight_log.planner_log import PlannerLog
from uav_cell_planner.ros.ue_state import ue_state_cloud
from uav_cell_planner.study.flight_score import UeStream, ideal_times, score_flight, step_times
from uav_cell_planner.study.replan import judge, replan_times

START_NS = 1_800_000_000_000_000_000
MISSION = DEFAULT_MISSION  # T = 240 s, delta = 8 s
PROGRESS_FIELDS = ("t_s", "late_s", "behind_m", "error_m", "cross_m", "speed_cmd_mps", "predicted_arrival_s",
                   "mission_seq", "ground_speed_mps")  # ros/adapters/flight.py, in this order


def _ns(t_s: float) -> int:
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
            cloud = serialize_message(ue_state_cloud(state.ue_xy, state.ue_velocity, "map", _ns(i)))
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


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    path = tmp_path_factory.mktemp("flight") / "flight.mcap"
    plan, net = write_flight_log(path)
    return path, plan, net


def test_a_flight_that_follows_the_plan_scores_as_the_plan(flight):
    path, plan, net = flight
    inputs = flight_inputs(read_log(path))
    assert inputs.stream is not None and inputs.stream.times_s.size == 241  # t = 0..240 s, every cloud
    assert inputs.margin_s == 4.0 and inputs.objective == "pf" and inputs.smoothing == "bezier"
    score = score_flight(inputs, inputs.stream, "log", every_s=10.0)
    times = step_times(MISSION)
    expected = judge(MISSION, inputs.stream, plan.trajectory(times), objective="pf")
    for name in ("flown", "planned", "once"):  # the plan on the first cloud: flown, published and once alike
        row = score.rows[name]
        assert row.capacity == pytest.approx(expected.capacity, rel=1e-9)
        assert row.outage == pytest.approx(expected.outage, abs=1e-12)
        assert row.objective_value == pytest.approx(expected.objective_value, rel=1e-9)
    # the log's truth is the model at every cloud's time; between clouds the interpolation is within a turn's chord
    model = judge(MISSION, net, plan.trajectory(times), objective="pf")
    assert model.capacity == pytest.approx(expected.capacity, rel=1e-3)
    # every: one remainder per k = 10 s before T; ideal: one per step boundary 1..N-1 (a change every second)
    every, ideal = score.rows["every"], score.rows["ideal"]
    assert every.replans + every.refused == len(replan_times(10.0, MISSION.duration))
    assert ideal.replans + ideal.refused == MISSION.n_steps - 1
    assert score.changes == 240 and score.margin_s == 4.0 and score.largest_gap_s == pytest.approx(0.2, abs=1e-6)


def test_the_mission_clock_of_flight_progress_is_followed(tmp_path, flight):
    """Sped up five times (the mission clock runs 5 s per node second): the same positions at the same mission
    times, so the same score; read on the pose stamps alone it would be another flight."""
    path, plan, _ = flight
    fast = tmp_path / "fast.mcap"
    write_flight_log(fast, speedup=5.0)
    slow_in, fast_in = flight_inputs(read_log(path)), flight_inputs(read_log(fast))
    a = score_flight(slow_in, slow_in.stream, "log").rows["flown"]
    b = score_flight(fast_in, fast_in.stream, "log").rows["flown"]
    assert b.capacity == pytest.approx(a.capacity, rel=1e-9) and b.objective_value == pytest.approx(a.objective_value)


def test_the_flown_row_is_the_vehicles_positions_not_the_plan(tmp_path):
    path = tmp_path / "off.mcap"
    write_flight_log(path, offset_m=(150.0, -80.0))
    inputs = flight_inputs(read_log(path))
    score = score_flight(inputs, inputs.stream, "log")
    assert score.rows["planned"].capacity == pytest.approx(score.rows["once"].capacity, rel=1e-9)
    assert abs(score.rows["flown"].capacity - score.rows["planned"].capacity) > 1e-3


def test_a_static_layout_gives_the_ideal_switch_nothing_to_react_to(tmp_path):
    path = tmp_path / "static.mcap"
    plan, _ = write_flight_log(path, stream=False)
    inputs = flight_inputs(read_log(path))
    score = score_flight(inputs, inputs.stream, "log")
    assert score.changes == 0 and score.rows["ideal"].replans == 0
    assert score.rows["ideal"] == score.rows["once"]
    assert score.rows["flown"].capacity == pytest.approx(score.rows["once"].capacity, rel=1e-9)


def test_ue_stream_interpolates_clouds_and_holds_replaced_layouts():
    a, b, c = np.zeros((2, 2)), np.full((2, 2), 10.0), np.full((2, 2), 100.0)
    stream = UeStream(mbs_xy=[[0.0, 0.0]], times_s=[0.0, 10.0, 20.0], ue_xy=np.stack([a, b, c]),
                      interpolate=[True, False])
    np.testing.assert_allclose(stream.ue_positions_at(2.5, MISSION.area), np.full((2, 2), 2.5))
    np.testing.assert_array_equal(stream.ue_positions_at(19.0, MISSION.area), b)  # held until replaced
    np.testing.assert_array_equal(stream.ue_positions_at(-3.0, MISSION.area), a)
    np.testing.assert_array_equal(stream.ue_positions_at(99.0, MISSION.area), c)
    assert stream.change_times().tolist() == [10.0, 20.0]
    with pytest.raises(ScenarioError, match="strictly increasing"):
        UeStream(mbs_xy=[[0.0, 0.0]], times_s=[0.0, 0.0], ue_xy=np.stack([a, b]))


def test_ideal_times_keep_the_last_change_before_each_boundary():
    # delta 8 s, N = 30: changes at 1..7 s take over at 8 s (the last, 7 s, counts); 8 s itself at 8 s;
    # 239 s would take over at 240 s = T: nothing left to replan
    assert ideal_times([1.0, 3.0, 7.0, 8.0, 9.0, 239.0, 0.0], MISSION) == [8.0, 9.0]
    assert ideal_times([], MISSION) == []


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "uav_cell_planner.cli.reproduce", "score-flight", *map(str, args)],
                          capture_output=True, text=True, timeout=120)


def test_the_command_prints_a_table_and_json(flight):
    path, _, _ = flight
    table = _cli(path, "--every", "20")
    assert table.returncode == 0, table.stderr
    assert "flown (logged vehicle positions)" in table.stdout and "ideal switch" in table.stdout
    out = _cli(path, "--json", "--truth", "random-waypoint", "--seed", "4", "--ue-speed", "1.5", "--ue-pause", "5")
    assert out.returncode == 0, out.stderr
    values = json.loads(out.stdout)
    assert values["every_s"] == 10.0 and set(values["rows"]) == {"flown", "planned", "once", "every", "ideal"}
    assert values["rows"]["once"]["gain_capacity"] == 0.0
    assert math.isfinite(values["rows"]["flown"]["objective_value"])


@pytest.mark.parametrize("make, args, fragment", [
    ("no_poses", (), "no /vehicle_pose message"),
    ("static", ("--truth", "scenario"), "--truth scenario needs --scenario FILE"),
    ("good", ("--every", "0"), "--every must be a finite number of seconds > 0"),
    ("good", ("--max-gap", "0.1", "--truth", "random-waypoint", "--ue-speed", "-1"), "speed must be a finite"),
    ("not_mcap", (), "is not an MCAP file"),
])
def test_bad_input_is_refused_by_name(tmp_path, flight, make, args, fragment):
    path = tmp_path / f"{make}.mcap"
    if make == "no_poses":
        write_flight_log(path, poses=False)
    elif make == "static":
        write_flight_log(path, stream=False)
    elif make == "good":
        path = flight[0]
    else:
        path.write_bytes(b"not a log at all")
    result = _cli(path, *args)
    assert result.returncode == 2 and fragment in result.stderr, result.stderr
    assert "Traceback" not in result.stderr


def test_a_log_without_any_ue_layout_needs_a_named_truth(tmp_path):
    path = tmp_path / "bare.mcap"
    log = PlannerLog.open(path)
    layout = Layout(mbs_xy=[[100.0, 100.0]], ue_xy=[[500.0, 500.0]])
    planner = Planner(MISSION, layout)
    plan = planner.plan("pf")
    data = serialize_message(layout_msg(layout.ue_xy))
    log.record_plan(plan=plan, planner=planner, planned_path=path_msg(plan.trajectory(), 30.0, START_NS),
                    waypoint_path=path_msg(plan.waypoint_trajectory(), 30.0, START_NS), mission_start_ns=START_NS,
                    output_period_s=8.0, ue_layout=data, mbs_layout=data, log_time_ns=START_NS, visuals=False)
    for t in np.arange(-1.0, 242.0, 0.5):
        pose = PoseStamped()
        pose.header.frame_id = "map"
        pose.header.stamp.sec, pose.header.stamp.nanosec = divmod(_ns(float(t)), 10**9)
        log.record_published("/vehicle_pose", pose, _ns(float(t)))
    log.close()
    result = _cli(path)
    assert result.returncode == 2 and "no UE layout (/ue_state or /ue_layout)" in result.stderr
    named = _cli(path, "--truth", "random-waypoint", "--mbs", "1", "--ues", "20")
    assert named.returncode == 0, named.stderr
    assert "fewer than two /flight_progress messages" in named.stdout
