"""uav-cell-reproduce score-flight: a flown flight scored from a real MCAP log against the true UE motion.

The logs here are written with the project's own MCAP writer, the node's ``PlannerLog``, call by call as the
node writes them in a flight (:mod:`flight_log_writer`: parameters, every ``ue_state`` cloud received, the MBS
layout, the plan with its inputs and paths, ``vehicle_pose`` at 5 Hz and ``flight_progress``), not by flying a
vehicle: a real flight (SITL) takes minutes and its poses do not follow the plan exactly, which is what the
central check needs. They are read back by the project's MCAP reader (``log.read_log``) and decoded with rclpy,
as any node log is.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.serialization import serialize_message

from flight_log_writer import MISSION, START_NS, mission_ns, write_flight_log
from mcap_support import layout_msg, path_msg
from uav_cell_planner.core import Layout, Planner, Scenario, ScenarioError
from uav_cell_planner.log import read_log
from uav_cell_planner.ros.flight_log.flown import flight_inputs, score_log
from uav_cell_planner.ros.flight_log.planner_log import PlannerLog
from uav_cell_planner.study.flight_score import UeStream, ideal_times, score_flight, step_times
from uav_cell_planner.scenario_file import save_scenario
from uav_cell_planner.study.replan import judge, replan_times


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
    assert score_log(path).rows == score.rows  # the call a flight test makes: the same rows
    modelled = score_log(path, net, "random waypoint").rows["flown"]
    assert modelled.capacity == pytest.approx(model.capacity, rel=1e-9)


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
    moving = UeStream(mbs_xy=[[0.0, 0.0]], times_s=[10.0], ue_xy=[[[100.0, 500.0]]], ue_velocity=[[[-5.0, 1.0]]])
    # a lone cloud moves by its velocities (reflected at x = 0: -400 m -> 300 m), before it and after it
    np.testing.assert_allclose(moving.ue_positions_at(90.0, MISSION.area), [[300.0, 580.0]])
    np.testing.assert_allclose(moving.ue_positions_at(0.0, MISSION.area), [[150.0, 490.0]])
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


def test_the_command_prints_a_table_and_json(flight, tmp_path):
    path, plan, net = flight
    table = _cli(path, "--every", "20", "--plot", tmp_path / "score.png")
    assert table.returncode == 0, table.stderr
    assert "flown (logged vehicle positions)" in table.stdout and "ideal switch" in table.stdout
    png = (tmp_path / "score.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    out = _cli(path, "--json", "--truth", "random-waypoint", "--seed", "4", "--ue-speed", "1.5", "--ue-pause", "5")
    assert out.returncode == 0, out.stderr
    values = json.loads(out.stdout)
    assert values["every_s"] == 10.0 and set(values["rows"]) == {"flown", "planned", "once", "every", "ideal"}
    assert values["rows"]["once"]["gain_capacity"] == 0.0
    assert math.isfinite(values["rows"]["flown"]["objective_value"])
    # a scenario file as the truth: its static layout, so the ideal switch has no change but the step boundaries
    save_scenario(Scenario(MISSION, net.layout_at(0.0).frozen()), tmp_path / "truth.yaml")
    out = _cli(path, "--json", "--truth", "scenario", "--scenario", tmp_path / "truth.yaml")
    assert out.returncode == 0, out.stderr
    values = json.loads(out.stdout)
    assert values["truth"].startswith("scenario ") and "static UEs" in values["truth"]
    expected = judge(MISSION, net.layout_at(0.0).frozen(), plan.trajectory(step_times(MISSION)), objective="pf")
    assert values["rows"]["flown"]["capacity"] == pytest.approx(expected.capacity, rel=1e-9)


@pytest.mark.parametrize("make, args, fragment", [
    ("no_poses", (), "no /vehicle_pose message"),
    ("static", ("--truth", "scenario"), "--truth scenario needs --scenario FILE"),
    ("good", ("--every", "0"), "--every must be a finite number of seconds > 0"),
    ("good", ("--max-gap", "0.1", "--truth", "random-waypoint", "--ue-speed", "-1"), "speed must be a finite"),
    ("not_mcap", (), "is not an MCAP file"),
    ("truncated", (), "vehicle_pose: positions span mission time -5.00.."),  # a recorder killed mid-flight
])
def test_bad_input_is_refused_by_name(tmp_path, flight, make, args, fragment):
    path = tmp_path / f"{make}.mcap"
    if make == "no_poses":
        write_flight_log(path, poses=False)
    elif make == "static":
        write_flight_log(path, stream=False)
    elif make == "good":
        path = flight[0]
    elif make == "truncated":
        data = flight[0].read_bytes()
        path.write_bytes(data[:len(data) // 2])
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
        pose.header.stamp.sec, pose.header.stamp.nanosec = divmod(mission_ns(float(t)), 10**9)
        log.record_published("/vehicle_pose", pose, mission_ns(float(t)))
    log.close()
    result = _cli(path)
    assert result.returncode == 2 and "no UE layout (/ue_state or /ue_layout)" in result.stderr
    named = _cli(path, "--truth", "random-waypoint", "--mbs", "1", "--ues", "20")
    assert named.returncode == 0, named.stderr
    assert "fewer than two /flight_progress messages" in named.stdout
