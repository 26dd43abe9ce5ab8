"""Issue 8: the raw DP path timed as ArduCopter flies its corners (mavlink/corners.py), and
refused by name where its hovers cannot absorb what the corners cost. Pure numpy; the flights
that calibrate and check the model are in test_mavlink_sitl.py and doc/mavlink.md."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from uav_cell_planner.core import DEFAULT_MISSION, Planner, random_layout
from uav_cell_planner.mavlink import DEFAULT_ORIGIN
from uav_cell_planner.mavlink.corners import (SPEED_MARGIN, blend_speed_mps, corner_speed_mps, polyline_corners,
                                              traverse, vehicle_timed)
from uav_cell_planner.mavlink.flyable import MissionRefused
from uav_cell_planner.mavlink.limits import VehicleLimits
from uav_cell_planner.mavlink.schedule import ScheduleTracker
from uav_cell_planner.mavlink.build import flyable_for, reference_of

#: ArduCopter's defaults (WPNAV_SPEED of the shared SITL's parameters: 20 m/s).
COPTER = VehicleLimits(speed_mps=20.0, accel_mps2=2.5, jerk_mps3=1.0, wp_radius_m=2.0)


def raw_plan(duration: float, smoothing: str = "none"):
    mission = replace(DEFAULT_MISSION, duration=float(duration))
    return Planner(mission, random_layout(1, 4, 100, mission.area)).plan("pf", smoothing=smoothing)


def test_blend_speed_is_the_stopping_s_curve_at_the_waypoint_radius() -> None:
    # By hand: d(tau) = J tau^3 / 6 in the last A/J = 2.5 s; d(tau/2) = 2 m at tau/2 = 12^(1/3) s,
    # then v(tau) = A^2 / (2 J) + A (tau - A / J).
    tau = 2 * 12 ** (1 / 3)
    assert blend_speed_mps(COPTER) == pytest.approx(3.125 + 2.5 * (tau - 2.5), rel=1e-9)
    assert blend_speed_mps(replace(COPTER, wp_radius_m=10.0)) > blend_speed_mps(COPTER)
    assert blend_speed_mps(replace(COPTER, accel_mps2=1.0)) < blend_speed_mps(COPTER)


def test_corner_speeds_are_the_ones_measured_on_sitl() -> None:
    assert 5.5 <= corner_speed_mps(45.0, COPTER) <= 5.8   # measured 5.6-5.8 m/s
    assert 2.7 <= corner_speed_mps(90.0, COPTER) <= 3.0   # measured 2.7-3.0 m/s
    assert corner_speed_mps(140.0, COPTER) == 0.0 == corner_speed_mps(180.0, COPTER)
    speeds = [corner_speed_mps(a, COPTER) for a in range(0, 181, 5)]
    assert all(a >= b for a, b in zip(speeds, speeds[1:]))


def test_polyline_corners_skip_collinear_points_and_hovers() -> None:
    xy = np.array([[0, 0], [50, 0], [100, 0], [100, 0], [200, 100], [300, 0]], dtype=float)
    corners = polyline_corners(xy)
    assert [round(c.turn_deg) for c in corners] == [45, 90]
    assert [c.xy_m for c in corners] == [(100.0, 0.0), (200.0, 100.0)]
    assert corners[0].s_m == pytest.approx(100.0) and corners[1].s_m == pytest.approx(100 + 100 * 2 ** 0.5)


def test_traverse_keeps_the_caps_corners_and_ends() -> None:
    caps_s, caps = np.array([0.0, 100.0]), np.array([12.5, 17.7])
    t, s = traverse(400.0, caps_s, caps, [(100.0, 5.6), (241.0, 3.0)], 12.5, 0.0, COPTER)
    v = np.diff(s) / np.diff(t)
    assert s[-1] == pytest.approx(400.0) and np.all(np.diff(t) > 0)
    assert v.max() <= 17.7 + 1e-6 and v[s[1:] <= 100.0].max() <= 12.5 + 1e-6
    for s_c, v_c in ((100.0, 5.6), (241.0, 3.0)):
        k = int(np.argmin(np.abs(s - s_c)))
        assert v[max(0, k - 1):k + 1].min() <= v_c + 0.2
    assert v[-1] < 1.0                       # stops at the end (the mean over its last 0.5 m)
    assert t[-1] > 400.0 / 17.7 + 10.0       # corners and the stop cost time
    # Nothing in the way: cruise at the cap from the start speed to the end speed.
    t2, s2 = traverse(300.0, np.array([0.0]), np.array([10.0]), [], 10.0, 10.0, COPTER)
    assert t2[-1] == pytest.approx(30.0, rel=1e-3)


def test_raw_plan_is_timed_to_end_at_the_goal_at_t() -> None:
    plan = raw_plan(240)
    reference = reference_of(plan)
    timing = vehicle_timed(reference, COPTER)
    traj = timing.trajectory
    t, xy = np.asarray(traj.times_s), np.asarray(traj.xy_m)
    assert timing.arrival_s == pytest.approx(240.0)
    assert t[-1] == pytest.approx(240.0) and np.allclose(xy[-1], reference.xy_m[-1])
    assert np.allclose(xy[0], reference.xy_m[0])
    speed = np.hypot(*np.diff(xy, axis=0).T) / np.diff(t)
    assert speed.max() <= SPEED_MARGIN * 17.7 + 1e-6  # continuous, within the cap (and its margin)
    assert len(timing.corners) == 7 and timing.corner_loss_s > 20.0
    # It still hovers where the plan hovers (the middle of the long hover, 40..168 s), and leaves it
    # earlier than the plan does (by what the last run's corners cost).
    ref_t, ref_xy = np.asarray(reference.times_s), np.asarray(reference.xy_m)
    hover_xy = ref_xy[np.searchsorted(ref_t, 100.0)]
    at = (t > 80.0) & (t < 130.0)
    assert np.allclose(xy[at], hover_xy)
    leaves = t[np.flatnonzero((t > 100.0) & (np.hypot(*(xy - hover_xy).T) > 0.5))[0]]
    assert leaves < 168.0 - 10.0


def test_flyable_mission_of_a_raw_plan_flies_the_timed_path_and_keeps_the_plan() -> None:
    plan = raw_plan(240)
    mission = flyable_for(plan, DEFAULT_ORIGIN, COPTER, holds=False)
    assert mission.built.meta["legs"] == "waypoint"
    assert mission.plan_reference is not None
    assert np.array_equal(mission.plan_reference.xy_m, reference_of(plan).xy_m)
    assert not np.array_equal(mission.reference.times_s, mission.plan_reference.times_s)
    assert float(mission.reference.times_s[-1]) == pytest.approx(240.0)
    # Without the closed loop (holds in the mission) the hover's hold is the timed one: it leaves early.
    with_holds = flyable_for(plan, DEFAULT_ORIGIN, COPTER, holds=True)
    timing = vehicle_timed(reference_of(plan), COPTER)
    (x, y, t_from, t_to), = timing.hovers
    assert t_from > 40.0 and t_to < 168.0  # the plan hovers from 40 to 168 s
    holds = [(w, it.param1) for w, seq in enumerate(with_holds.built.nav_seq)
             if (it := with_holds.items[seq]).param1 > 0]
    assert len(holds) == 1 and holds[0][1] == round(t_to - t_from)  # whole seconds, as ArduCopter stores it
    assert np.allclose(with_holds.built.nav_xy_m[holds[0][0]], (x, y))
    smooth = flyable_for(raw_plan(240, "bezier"), DEFAULT_ORIGIN, COPTER, holds=False)
    assert smooth.reference is smooth.plan_reference  # smoothed plans are flown as planned


def test_raw_plan_whose_corners_make_it_late_is_refused_by_name() -> None:
    plan = raw_plan(120)  # a hover of 16 s cannot absorb the 7 corners
    with pytest.raises(MissionRefused) as err:
        flyable_for(plan, DEFAULT_ORIGIN, COPTER, holds=False)
    message = str(err.value)
    assert err.value.limit == "WPNAV_ACCEL"
    for word in ("corners", "WPNAV_ACCEL 2.5", "WPNAV_JERK 1", "WPNAV_RADIUS 2", "after T = 120 s", "smoothed"):
        assert word in message, message
    # A looser tolerance lets the same plan through; the smoothed plan flies at T = 120 s.
    assert flyable_for(plan, DEFAULT_ORIGIN, COPTER, holds=False, arrival_tolerance=0.5) is not None
    assert flyable_for(raw_plan(120, "bezier"), DEFAULT_ORIGIN, COPTER, holds=False) is not None


def test_tracker_goes_on_past_t_at_the_final_speed() -> None:
    """A late vehicle near the goal is told to keep the plan's final speed (the run-out passes L_f
    at speed), not to slow to the speed floor as the plan's clock runs out (seen on SITL)."""
    from uav_cell_planner.core import Trajectory

    t = np.arange(0.0, 100.5, 0.5)
    xy = np.column_stack([10.0 * t, np.zeros_like(t)])
    tracker = ScheduleTracker(Trajectory(times_s=t, xy_m=xy, velocity_mps=np.zeros_like(xy)), max_speed_mps=15.0)
    assert tracker.planned_s(110.0) == pytest.approx(1100.0)
    late = tracker.update(99.5, np.array([950.0, 0.0]))  # 45 m behind, 50 m to go
    assert late.speed_cmd_mps >= 10.0
