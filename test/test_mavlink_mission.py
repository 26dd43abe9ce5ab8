"""The timed mission: it reproduces the plan in space (tolerance) and time (arrival within 1 s)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from uav_cell_planner.core import Mission, Planner, Trajectory, random_layout
from uav_cell_planner.mavlink.geodesy import DEFAULT_ORIGIN, GeoOrigin, e7_to_degrees, geodetic_to_map_xy
from uav_cell_planner.mavlink.mission import (MAV_CMD_DO_CHANGE_SPEED, MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL,
                                              MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, build_mission, fly,
                                              mission_from_plan, simplify_timed_path)

ZURICH = GeoOrigin(47.3977, 8.5456, 488.0)


@pytest.fixture(scope="module")
def planner() -> Planner:
    """The paper's setting: 1 km x 1 km, T = 240 s, delta = 8 s, 4 MBSs, 100 UEs."""
    m = Mission()
    return Planner(m, random_layout(1, 4, 100, m.area))


def _traj(times, xy) -> Trajectory:
    times, xy = np.asarray(times, float), np.asarray(xy, float)
    return Trajectory(times_s=times, xy_m=xy, velocity_mps=np.zeros_like(xy))


def _max_error(built, plan_traj_fn, duration_s, origin) -> float:
    t = np.linspace(0.0, duration_s, 4801)
    flown = fly(built.items, origin, built.home_item)
    return float(np.hypot(*(flown.position(t) - plan_traj_fn(t)).T).max())


def test_collinear_equal_speed_legs_merge_and_speed_changes_do_not():
    t = np.arange(0.0, 41.0, 8.0)
    straight = np.column_stack([12.5 * t, np.zeros_like(t)])
    assert simplify_timed_path(t, straight, 0.5).tolist() == [0, t.size - 1]
    # Same line, but the second half twice as fast: the corner in time must stay.
    x = np.where(t <= 16, 12.5 * t, 200 + 25.0 * (t - 16))
    assert simplify_timed_path(t, np.column_stack([x, 0 * x]), 0.5).tolist() == [0, 2, t.size - 1]


def test_simplification_keeps_every_sample_within_tolerance():
    rng = np.random.default_rng(5)
    t = np.cumsum(rng.uniform(0.2, 1.0, 400))
    xy = np.cumsum(rng.normal(0, 3, size=(400, 2)), axis=0)
    for tol in (0.0, 0.3, 2.0, 10.0):
        keep = simplify_timed_path(t, xy, tol)
        model = np.column_stack([np.interp(t, t[keep], xy[keep, k]) for k in (0, 1)])
        assert np.hypot(*(model - xy).T).max() <= tol + 1e-9
    assert len(simplify_timed_path(t, xy, 10.0)) < len(simplify_timed_path(t, xy, 0.3)) < 400


def test_paper_mission_bezier_is_short_and_within_tolerance(planner):
    plan = planner.plan("pf", smoothing="bezier")
    for tol in (0.5, 0.1):
        built = mission_from_plan(plan, DEFAULT_ORIGIN, tolerance_m=tol)
        # 1e-7 degree rounding (~1 cm) and the 2 cm speed slack come on top of the tolerance.
        err = _max_error(built, lambda t: plan.trajectory(t).xy_m, plan.mission.duration, DEFAULT_ORIGIN)
        assert err <= tol + 0.04, (tol, err)
    assert len(mission_from_plan(plan, DEFAULT_ORIGIN, 0.5).items) < 200  # 481 samples -> a short mission


def test_item_encoding(planner):
    built = mission_from_plan(planner.plan("pf"), DEFAULT_ORIGIN)
    items = built.items
    assert [it.seq for it in items] == list(range(len(items)))
    assert [it.current for it in items] == [1] + [0] * (len(items) - 1)
    home = items[0]
    assert (home.command, home.frame) == (MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL)
    assert abs(home.z - DEFAULT_ORIGIN.alt_m) < 0.01  # home at the start (0, 0) on the ground
    nav = [it for it in items[1:] if it.command == MAV_CMD_NAV_WAYPOINT]
    assert all(it.frame == MAV_FRAME_GLOBAL_RELATIVE_ALT_INT and it.z == 120.0 for it in nav)
    assert (nav[0].x, nav[0].y) == (home.x, home.y)
    speeds = [it for it in items if it.command == MAV_CMD_DO_CHANGE_SPEED]
    assert all((it.param1, it.param3) == (1.0, -1.0) and 0 < it.param2 <= 17.7 for it in speeds)
    assert items[2].command == MAV_CMD_DO_CHANGE_SPEED  # the first leg's speed right after the start
    # The last waypoint is the goal (1000, 1000) m.
    xy = geodetic_to_map_xy(e7_to_degrees([nav[-1].x]), e7_to_degrees([nav[-1].y]), DEFAULT_ORIGIN, 120.0)
    np.testing.assert_allclose(xy[0], [1000.0, 1000.0], atol=0.02)
    no_home = mission_from_plan(planner.plan("pf"), DEFAULT_ORIGIN, home_item=False).items
    assert len(no_home) == len(items) - 1 and no_home[0].current == 1 and no_home[0].frame == 6


def test_raw_dp_hover_is_a_hold_and_turns_are_the_only_waypoints(planner):
    plan = planner.plan("pf", smoothing="none")
    built = mission_from_plan(plan, ZURICH)
    wps = plan.waypoints_xy
    # Independent expectation: DP waypoints where the velocity changes (turn, speed change, stop).
    legs = np.diff(wps, axis=0)
    corners = [0] + [i for i in range(1, len(legs)) if not np.array_equal(legs[i], legs[i - 1])] + [len(wps) - 1]
    stops = [i for i in corners if i > 0 and np.array_equal(wps[i], wps[i - 1])]
    expected_nav = [i for i in corners if i not in stops]
    np.testing.assert_allclose(built.nav_xy_m, wps[expected_nav])
    hovering = np.all(legs == 0, axis=1)
    expected_hold = hovering.sum() * plan.mission.delta
    assert expected_hold > 0  # this layout makes the plan hover (fixture sanity)
    assert sum(it.param1 for it in built.items if it.command == MAV_CMD_NAV_WAYPOINT) == pytest.approx(expected_hold)
    err = _max_error(built, lambda t: plan.trajectory(t).xy_m, plan.mission.duration, ZURICH)
    assert err < 0.03
    # Equal-speed legs share one DO_CHANGE_SPEED: only speed changes emit one.
    n_speed = sum(it.command == MAV_CMD_DO_CHANGE_SPEED for it in built.items)
    distinct_runs = 1 + sum(abs(a - b) > 1e-6 for a, b in zip(built.leg_speed_mps[1:], built.leg_speed_mps[:-1]))
    assert n_speed == distinct_runs


@pytest.mark.parametrize("smoothing", ["bezier", "none"])
@pytest.mark.parametrize("objective", ["pf", "sum_rate", "p5"])
def test_flying_the_legs_reaches_each_waypoint_on_time(planner, smoothing, objective):
    plan = planner.plan(objective, smoothing=smoothing)
    built = mission_from_plan(plan, DEFAULT_ORIGIN)
    flown = fly(built.items, DEFAULT_ORIGIN)
    assert flown.nav_seq.tolist() == built.nav_seq.tolist()
    # Planned time of each waypoint, found independently: when the plan is closest to it.
    t = np.linspace(0.0, plan.mission.duration, 24001)
    path = plan.trajectory(t).xy_m
    for w, xy in enumerate(flown.nav_xy_m):
        dist = np.hypot(*(path - xy).T)
        near = t[dist <= dist.min() + 1e-6]
        # A hover waypoint is "the plan is here" over an interval: arrival = its start.
        planned = near[0] if built.hold_s[w] > 0 else t[np.argmin(dist)]
        assert abs(flown.arrival_s[w] - planned) < 1.0, (w, flown.arrival_s[w], planned)
    assert abs(flown.departure_s[-1] - plan.mission.duration) < 1.0


def test_hover_at_start_and_goal_become_holds():
    t = np.array([0.0, 10.0, 20.0, 30.0, 40.0])
    xy = np.array([[0, 0], [0, 0], [100, 0], [200, 0], [200, 0]], float)
    built = build_mission(_traj(t, xy), ZURICH, height_m=50.0, tolerance_m=0.5, home_item=False)
    assert [it.command for it in built.items] == [MAV_CMD_NAV_WAYPOINT, MAV_CMD_DO_CHANGE_SPEED, MAV_CMD_NAV_WAYPOINT]
    assert built.items[0].param1 == 10.0 and built.items[2].param1 == 10.0
    assert built.items[1].param2 == pytest.approx(10.0, rel=1e-4)
    flown = fly(built.items, ZURICH, home_item=False)
    np.testing.assert_allclose(flown.arrival_s, [0.0, 30.0], atol=1e-3)


@pytest.mark.parametrize("bad, word", [(dict(tolerance_m=-1.0), "tolerance"), (dict(height_m=0.0), "height"),
                                       (dict(times=[0.0, 0.0, 1.0]), "increasing")])
def test_bad_input_is_named(bad, word):
    times = bad.pop("times", [0.0, 1.0, 2.0])
    kw = dict(height_m=100.0, tolerance_m=0.5) | bad
    with pytest.raises(ValueError, match=word):
        build_mission(_traj(times, [[0, 0], [1, 0], [2, 0]]), ZURICH, **kw)


def test_fly_refuses_a_leg_without_speed():
    built = build_mission(_traj([0.0, 10.0], [[0, 0], [100, 0]]), ZURICH, 50.0, home_item=False)
    no_speed = [it for it in built.items if it.command != MAV_CMD_DO_CHANGE_SPEED]
    with pytest.raises(ValueError, match="speed"):
        fly(no_speed, ZURICH, home_item=False)
    assert math.isclose(fly(built.items, ZURICH, home_item=False).arrival_s[-1], 10.0, abs_tol=1e-3)
