"""Message <-> core conversions (plain unit tests, no ROS graph)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus

from uav_cell_planner.core import DEFAULT_MISSION, Planner, ScenarioError, Trajectory, random_layout, sample_times
from uav_cell_planner.ros import conversions as conv


@pytest.mark.parametrize("ns", [0, 1, 999_999_999, 1_000_000_000, 1_797_196_645_123_456_789])
def test_time_round_trip_is_exact(ns):
    stamp = conv.time_msg(ns)
    assert 0 <= stamp.nanosec < 1_000_000_000
    assert conv.time_ns(stamp) == ns


def test_layout_xy_reads_positions_and_ignores_z():
    xy = np.array([[1.5, 2.5], [999.0, 0.0]])
    msg = conv.xy_to_pose_array(xy, 30.0, "map", 5)
    np.testing.assert_array_equal(conv.layout_xy(msg, "map", "mbs_layout"), xy)
    assert all(p.position.z == 30.0 for p in msg.poses) and conv.time_ns(msg.header.stamp) == 5


@pytest.mark.parametrize("xy, frame, fragment", [
    (np.array([[1.0, 2.0]]), "odom", "frame_id 'odom' is not the planning frame 'map'"),
    (np.array([[1.0, 2.0]]), "", "frame_id '' is not the planning frame 'map'"),
    (np.zeros((0, 2)), "map", "empty PoseArray"),
    (np.array([[1.0, 2.0], [3.0, np.inf]]), "map", "pose 1 has a non-finite position [3.0, inf]"),
    (np.array([[np.nan, 2.0]]), "map", "pose 0 has a non-finite position"),
])
def test_layout_xy_refuses_bad_layouts_naming_the_value(xy, frame, fragment):
    with pytest.raises(ScenarioError) as err:
        conv.layout_xy(conv.xy_to_pose_array(xy, 2.0, frame, 0), "map", "ue_layout")
    assert str(err.value).startswith("ue_layout: ") and fragment in str(err.value)


def test_trajectory_to_path_stamps_heights_frames_and_headings():
    # East for 10 s, hover, then north-west: headings 0, held while hovering, then 135 deg.
    times = np.array([0.0, 10.0, 20.0, 30.0])
    xy = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 0.0], [0.0, 100.0]])
    velocity = np.array([[10.0, 0.0], [0.0, 0.0], [-10.0, 10.0], [-10.0, 10.0]])
    start_ns = 1_700_000_000_123_456_789
    path = conv.trajectory_to_path(Trajectory(times, xy, velocity), 120.0, "map", start_ns)
    assert path.header.frame_id == "map" and conv.time_ns(path.header.stamp) == start_ns
    assert [p.header.frame_id for p in path.poses] == ["map"] * 4
    np.testing.assert_array_equal(conv.path_stamps_ns(path), start_ns + np.array([0, 10, 20, 30]) * 10**9)
    np.testing.assert_array_equal(conv.path_xy(path), xy)
    assert {p.pose.position.z for p in path.poses} == {120.0}
    np.testing.assert_allclose(conv.path_yaws(path), [0.0, 0.0, 0.75 * math.pi, 0.75 * math.pi], atol=1e-12)
    norms = [math.hypot(p.pose.orientation.z, p.pose.orientation.w) for p in path.poses]
    np.testing.assert_allclose(norms, 1.0)
    assert conv.max_segment_speed(path) == pytest.approx(math.hypot(100, 100) / 10)


def test_path_of_a_plan_ends_at_the_deadline_exactly_with_a_fractional_period():
    planner = Planner(DEFAULT_MISSION, random_layout(3, 4, 30, DEFAULT_MISSION.area))
    plan = planner.plan("pf")
    flown = plan.trajectory(sample_times(DEFAULT_MISSION.duration, 0.7))
    path = conv.trajectory_to_path(flown, 120.0, "map", 10**9)
    stamps = conv.path_stamps_ns(path)
    assert stamps[-1] == 10**9 + 240 * 10**9 and (np.diff(stamps) > 0).all()
    np.testing.assert_allclose(conv.path_xy(path)[-1], DEFAULT_MISSION.goal, atol=1e-9)


def test_plan_values_carry_full_precision_and_diagnostic_levels():
    planner = Planner(DEFAULT_MISSION, random_layout(4, 4, 30, DEFAULT_MISSION.area))
    plan = planner.plan("sum_rate", smoothing="none")
    ev = planner.evaluate(plan.waypoint_trajectory())
    values = conv.plan_values(plan, ev, ev)
    assert float(values["J"]) == plan.objective_value  # repr round-trips a float exactly
    assert values["objective"] == "sum_rate" and values["smoothing"] == "none" and values["steps"] == "30"
    status = conv.diagnostic_status("ERROR", "x", "bad", "hw", values)
    assert status.level == DiagnosticStatus.ERROR
    assert conv.diagnostic_values(status) == values
