"""Planning the remainder of a mission in flight (issue 9 item 1): optimality against brute force and
networkx, continuity of the joined trajectory, the speed limit, and infeasible remainders refused by name."""
from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np
import pytest

from uav_cell_planner.core import (InfeasibleRemainderError, Layout, Mission, Planner, RemainderPlan, ScenarioError,
                                   available_actions, joined_trajectory, random_layout, random_ue_velocities)
from uav_cell_planner.core.constants import TOLERANCE

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from nx_baseline import build_graph_schedule, longest_path_cells  # noqa: E402

OBJECTIVES = ("pf", "sum_rate", "p5")


def _mission(nx=3, ny=3, n_steps=8, v_max=17.7):
    return Mission(area=(0, 0, 100 * (nx - 1), 100 * (ny - 1)), goal=(100 * (nx - 1), 100 * (ny - 1)),
                   duration=8 * n_steps, v_max=v_max)


def _moving(seed, mission, n_ues=12, speed=15.0):
    base = random_layout(seed, 3, n_ues, mission.area)
    return Layout(mbs_xy=base.mbs_xy, ue_xy=base.ue_xy, ue_velocity=random_ue_velocities(seed, n_ues, speed))


def _brute_force(rewards, start, goal, actions, q1=None, reach=None, grid=None):
    """Best sum_j C_j(s_j) over every action sequence from ``start`` to ``goal``; with ``q1``, s_2 must lie
    within ``reach`` m of it (the bezier remainder's rule, transcribed from doc/model.md)."""
    n = rewards.shape[0] - 1
    ny, nx = rewards.shape[1:]
    best = -np.inf
    for seq in itertools.product(actions, repeat=n):
        x, y = start
        total = rewards[0, y, x]
        for j, (dx, dy) in enumerate(seq, start=1):
            x, y = x + dx, y + dy
            if not (0 <= x < nx and 0 <= y < ny):
                break
            if q1 is not None and j == 2:
                px, py = grid.x0 + x * grid.step, grid.y0 + y * grid.step
                if np.hypot(px - q1[0], py - q1[1]) > reach:
                    break
            total += rewards[j, y, x]
        else:
            if (x, y) == tuple(goal):
                best = max(best, total)
    return best


def _expected(planner, mission, plan, rewards, objective):
    """Brute-force optimum of ``plan``'s remainder problem, and the networkx one on the same graph."""
    grid = mission.grid
    goal = grid.cell_of(mission.goal, "goal")
    start = tuple(int(v) for v in plan.cells[0])
    q1 = reach = allowed = None
    if plan.smoothing == "bezier":
        lead = (mission.duration - plan.start_time_s) / (mission.n_steps - plan.from_step)
        q1 = plan.start_xy + lead * plan.start_velocity_mps
        reach = (mission.v_max + TOLERANCE) * lead
        pts = grid.points()
        allowed = {2: (np.hypot(pts[:, 0] - q1[0], pts[:, 1] - q1[1]) <= reach).reshape(grid.ny, grid.nx)}
    actions = available_actions(mission)
    best = _brute_force(rewards, start, goal, actions, q1, reach, grid)
    cells = longest_path_cells(build_graph_schedule(rewards, start, goal, actions, allowed))
    nx_value = rewards[np.arange(len(cells)), cells[:, 1], cells[:, 0]].sum()
    return best, nx_value


@pytest.mark.parametrize("objective", OBJECTIVES)
@pytest.mark.parametrize("smoothing", ["bezier", "none"])
@pytest.mark.parametrize("rewards_kind", ["static", "time-varying"])
@pytest.mark.parametrize(("nx", "ny", "n_steps", "v_max", "now_s"), [
    (3, 3, 8, 17.7, 20.0),   # diagonals; switch at step 3, 5 steps left
    (4, 3, 9, 17.7, 30.0),   # switch at step 4
    (3, 3, 9, 12.5, 28.0),   # axis moves only
])
def test_remainder_equals_brute_force_and_networkx(objective, smoothing, rewards_kind, nx, ny, n_steps, v_max, now_s):
    mission = _mission(nx, ny, n_steps, v_max)
    first = Planner(mission, random_layout(nx + n_steps, 3, 12, mission.area)).plan(objective, smoothing)
    new_layout = _moving(nx * 7 + n_steps, mission)
    if rewards_kind == "static":
        new_layout = new_layout.frozen()
    planner = Planner(mission, new_layout)
    rest = planner.replan(first, now_s=now_s, margin_s=1.0)
    assert isinstance(rest, RemainderPlan) and rest.from_step == int(np.ceil((now_s + 1.0) / 8))
    rewards = planner.reward_schedule(objective, first_step=rest.from_step)
    if rewards_kind == "time-varying":
        assert not np.array_equal(rewards[0], rewards[-1])
    best, nx_value = _expected(planner, mission, rest, rewards, objective)
    assert np.isfinite(best)
    assert rest.optimal_value == pytest.approx(best, rel=1e-12, abs=1e-12)
    assert rest.objective_value == pytest.approx(best, rel=1e-12, abs=1e-12)
    assert nx_value == pytest.approx(best, rel=1e-12, abs=1e-12)
    # The explicit rewards argument (whole-mission schedule or the remainder's) plans the same.
    full = planner.reward_schedule(objective)
    again = planner.plan_remainder(objective, from_step=rest.from_step, from_cell=tuple(rest.cells[0]),
                                   start_velocity=rest.start_velocity_mps, start_xy=rest.start_xy,
                                   smoothing=smoothing, rewards=np.array(full))
    np.testing.assert_array_equal(again.cells, rest.cells)


def test_remainder_from_step_0_is_the_whole_plan_and_a_remainder_of_an_optimum_is_its_tail():
    mission = Mission()
    for layout in (random_layout(3, 4, 60), _moving(3, mission, n_ues=60, speed=5.0)):
        planner = Planner(mission, layout)
        whole = planner.plan("pf", smoothing="none")
        zero = planner.plan_remainder("pf", from_step=0, from_cell=(0, 0), smoothing="none")
        np.testing.assert_array_equal(zero.cells, whole.cells)
        assert zero.optimal_value == whole.optimal_value
        rewards = planner.reward_schedule("pf")
        for i in (5, 13, 27):
            tail = planner.plan_remainder("pf", from_step=i, from_cell=whole.cell_at(i), smoothing="none")
            steps = np.arange(i, mission.n_steps + 1)
            expected = rewards[steps, whole.cells[i:, 1], whole.cells[i:, 0]].sum()
            assert tail.optimal_value == pytest.approx(expected, rel=1e-12)  # Bellman: the tail of an optimum is optimal


def _speeds(trajectory):
    return np.hypot(trajectory.velocity_mps[:, 0], trajectory.velocity_mps[:, 1])


@pytest.mark.parametrize("seed", range(6))
def test_joined_trajectory_is_continuous_at_every_switch_and_never_exceeds_v_max(seed):
    """Position within 1e-9 m and velocity within 1e-9 m/s at each switch; |v| <= v_max + 1e-9 everywhere."""
    mission = Mission()
    rng = np.random.default_rng(seed)
    plans = [Planner(mission, random_layout(seed, 4, 50)).plan("pf")]
    now = 0.0
    while True:
        now += float(rng.uniform(15.0, 60.0))
        layout = _moving(100 + int(rng.integers(1000)), mission, n_ues=50, speed=float(rng.uniform(0, 20)))
        try:
            plans.append(Planner(mission, layout).replan(plans[-1], now, margin_s=2.0, period_steps=1))
        except InfeasibleRemainderError:
            break
    assert len(plans) >= 3
    for old, new in zip(plans, plans[1:]):
        t = np.array([new.start_time_s])
        a, b = old.trajectory(t), new.trajectory(t)
        assert np.abs(a.xy_m - b.xy_m).max() <= 1e-9
        assert np.abs(a.velocity_mps - b.velocity_mps).max() <= 1e-9
        # C1 across the switch: central differences of the joined positions match the velocity there.
        h = 1e-3
        around = joined_trajectory(plans, t[0] + np.array([-h, h]))
        slope = (around.xy_m[1] - around.xy_m[0]) / (2 * h)
        np.testing.assert_allclose(slope, b.velocity_mps[0], atol=2e-3)
        assert new.max_speed_bound_mps() <= mission.v_max + 1e-9
    times = np.linspace(0.0, mission.duration, 24001)
    flown = joined_trajectory(plans, times)
    assert _speeds(flown).max() <= mission.v_max + 1e-9
    np.testing.assert_array_equal(flown.xy_m[-1], mission.goal)  # at L_f exactly at T
    np.testing.assert_array_equal(flown.xy_m[0], mission.start)
    # The past is not re-smoothed: before the first switch the joined path is the first plan's.
    early = times[times < plans[1].start_time_s]
    np.testing.assert_array_equal(joined_trajectory(plans, early).xy_m, plans[0].trajectory(early).xy_m)


def test_straight_legs_remainder_is_position_continuous_and_starts_on_the_committed_waypoint():
    mission = Mission()
    old = Planner(mission, random_layout(1, 4, 50)).plan("pf", smoothing="none")
    new = Planner(mission, random_layout(2, 4, 50)).replan(old, 97.0, margin_s=2.0)
    assert new.from_step == 13 and new.start_time_s == 104.0 and new.control_xy is None
    np.testing.assert_array_equal(new.waypoints_xy[0], old.waypoints_xy[13])
    np.testing.assert_array_equal(new.step_times_s, np.arange(13, 31) * 8.0)
    flown = joined_trajectory([old, new], np.linspace(0, 240, 4801))
    assert _speeds(flown).max() <= mission.v_max + 1e-9
    assert np.abs(np.diff(flown.xy_m, axis=0)).max() <= mission.v_max * 0.05 + 1e-9  # no jump


def test_remainder_times_are_mission_times_and_earlier_times_are_refused():
    mission = Mission()
    old = Planner(mission, random_layout(1, 4, 50)).plan("pf")
    new = Planner(mission, random_layout(2, 4, 50)).replan(old, 100.0)
    assert new.first_step == 13 and new.step_times_s[0] == 104.0 and new.step_times_s[-1] == 240.0
    assert new.trajectory().times_s[0] == 104.0
    np.testing.assert_array_equal(new.trajectory(np.array([240.0])).xy_m[0], mission.goal)
    with pytest.raises(ScenarioError, match=r"covers mission times \[104, 240\] s"):
        new.trajectory(np.array([100.0]))
    assert new.cell_at(13) == old.cell_at(13)
    with pytest.raises(ScenarioError, match="step 12 is outside this plan's steps 13..30"):
        new.cell_at(12)


def test_too_little_time_is_refused_by_name_and_the_old_plan_is_untouched():
    mission = Mission()
    planner = Planner(mission, random_layout(1, 4, 50))
    old = planner.plan("pf")
    before = (old.cells.copy(), old.waypoints_xy.copy(), old.trajectory().xy_m.copy())
    with pytest.raises(InfeasibleRemainderError) as refused:
        planner.plan_remainder("pf", from_step=25, from_cell=(0, 0), start_velocity=(0.0, 0.0))
    message = str(refused.value)
    assert "from step 25 (t = 200 s) at cell [0, 0]" in message
    assert "needs 10 steps (80 s)" in message and "5 steps (40 s) are left before T = 240 s" in message
    assert "keep the previous plan" in message
    with pytest.raises(InfeasibleRemainderError, match="bezier smoothing needs at least 2 steps left"):
        planner.replan(old, now_s=230.0)
    with pytest.raises(InfeasibleRemainderError, match="past the deadline T = 240 s"):
        planner.replan(old, now_s=239.0, margin_s=5.0)
    np.testing.assert_array_equal(old.cells, before[0])
    np.testing.assert_array_equal(old.waypoints_xy, before[1])
    np.testing.assert_array_equal(old.trajectory().xy_m, before[2])
    # Straight legs need one step: the last step of the old plan is still plannable.
    legs = planner.plan("pf", smoothing="none")
    assert planner.replan(legs, now_s=230.0).cells.shape == (2, 2)


def test_a_vehicle_state_that_cannot_reach_the_goal_in_time_is_refused_by_name():
    mission = Mission()
    planner = Planner(mission, random_layout(1, 4, 50))
    # Two steps left from the cell next to the goal, flying away from it at full speed.
    with pytest.raises(InfeasibleRemainderError, match="second control point .* must be within 141.6 m of s_\\(i\\+2\\)"):
        planner.plan_remainder("pf", from_step=28, from_cell=(9, 9), start_xy=(900.0, 900.0),
                               start_velocity=(-12.5, -12.5))
    with pytest.raises(InfeasibleRemainderError, match=r"exceeds v_max 17.7 m/s"):
        planner.plan_remainder("pf", from_step=10, from_cell=(5, 5), start_velocity=(20.0, 0.0))


@pytest.mark.parametrize(("kwargs", "needle"), [
    ({"from_step": 31, "from_cell": (0, 0), "start_velocity": (0, 0)}, "from_step must be an integer step in 0..30, got 31"),
    ({"from_step": 2.5, "from_cell": (0, 0), "start_velocity": (0, 0)}, "from_step must be an integer"),
    ({"from_step": 3, "from_cell": (11, 0), "start_velocity": (0, 0)}, r"from_cell must be a grid cell .* got \(11, 0\)"),
    ({"from_step": 3, "from_cell": (1, 1)}, "start_velocity .* is required for bezier"),
    ({"from_step": 3, "from_cell": (1, 1), "start_velocity": (np.nan, 0)}, "start_velocity must be a finite pair"),
    ({"from_step": 3, "from_cell": (1, 1), "smoothing": "none", "start_xy": (105.0, 100.0)},
     r"start_xy \[105.0, 100.0\] m must be the point \[100.0, 100.0\]"),
    ({"from_step": 3, "from_cell": (1, 1), "start_velocity": (0, 0), "rewards": np.zeros((5, 11, 11))},
     r"rewards must have shape .* got \(5, 11, 11\)"),
    ({"from_step": 3, "from_cell": (1, 1), "start_velocity": (0, 0), "rewards": np.full((11, 11), np.nan)},
     "must not hold NaN"),
    ({"from_step": 3, "from_cell": (1, 1), "start_velocity": (0, 0), "smoothing": "spline"}, "smoothing must be one of"),
])
def test_bad_remainder_arguments_are_named(kwargs, needle):
    planner = Planner(Mission(), random_layout(1, 4, 20))
    with pytest.raises(ScenarioError, match=needle):
        planner.plan_remainder("pf", **kwargs)


def test_replan_commits_to_the_first_step_boundary_after_now_plus_margin():
    mission = Mission()
    planner = Planner(mission, random_layout(1, 4, 30))
    old = planner.plan("pf")
    for now, margin, step in [(100.0, 0.0, 13), (104.0, 0.0, 13), (104.0, 0.5, 14), (0.0, 0.0, 0), (95.9, 0.1, 12)]:
        assert planner.replan(old, now, margin).from_step == step
    rest = planner.replan(old, 104.0)
    position, velocity = old.state_at(104.0)
    np.testing.assert_array_equal(rest.start_xy, position)
    np.testing.assert_array_equal(rest.start_velocity_mps, velocity)
    assert rest.cell_at(13) == old.cell_at(13)
    with pytest.raises(ScenarioError, match="switch step 12 .* is before the flying plan's first step 13"):
        planner.replan(rest, 90.0)
    with pytest.raises(ScenarioError, match="margin_s must be >= 0 s, got -1"):
        planner.replan(old, 10.0, -1.0)
    with pytest.raises(ScenarioError, match="delta 4 s differs from the flying plan's 8 s"):
        planner.replan(old, 10.0, mission=Mission(delta=4.0, v_max=40.0))


def test_unchanged_rewards_keep_the_old_plans_value_within_the_vehicles_constraint():
    """Replanning on the same layout never does worse (in J over the remainder) than the old waypoints when they are
    admissible from the vehicle's state."""
    mission = Mission()
    planner = Planner(mission, random_layout(8, 4, 60))
    old = planner.plan("pf")
    reward = planner.reward_grid("pf")
    for now in (40.0, 90.0, 150.0):
        rest = planner.replan(old, now)
        i = rest.from_step
        old_tail = reward[old.cells[i:, 1], old.cells[i:, 0]].sum()
        q1 = rest.control_xy[1]
        admissible = np.hypot(*(old.waypoints_xy[i + 2] - q1)) <= mission.v_max * mission.delta + 1e-9
        if admissible:
            assert rest.objective_value >= old_tail - 1e-9


def test_the_second_control_point_rule_is_what_keeps_a_lagging_vehicle_under_v_max():
    """A Bezier-smoothed vehicle lags its waypoints: here it is 1 diagonal cell behind the committed cell (3, 3),
    flying NE at full speed. Fixing Q_0, Q_1 by its state and keeping the plain diagonal after that would fly
    24.7 m/s; the rule (s_(i+2) within v_max delta of Q_1) plans a catch-up that stays at 17.68 m/s, and with
    no step to spare refuses by name."""
    from uav_cell_planner.core.bezier import bezier_velocity

    mission = Mission()
    planner = Planner(mission, random_layout(1, 4, 30))
    p0, v0 = np.array([200.0, 200.0]), np.array([12.5, 12.5])
    naive = mission.grid.xy(np.array([(3 + k, 3 + k) for k in range(8)] + [(10, 10)]))
    naive[0], naive[1] = p0, p0 + 8.0 * v0
    u = np.linspace(0.0, 1.0, 20001)
    assert np.hypot(*bezier_velocity(naive, u, 64.0).T).max() > 24.0
    rest = planner.plan_remainder("pf", from_step=22, from_cell=(3, 3), start_xy=p0, start_velocity=v0)
    assert np.hypot(*(rest.waypoints_xy[2] - (p0 + 8.0 * v0))) <= mission.v_max * 8.0
    assert _speeds(rest.trajectory(176.0 + 64.0 * u)).max() <= mission.v_max + 1e-9
    with pytest.raises(InfeasibleRemainderError, match=r"second control point \[300.0, 300.0\] m"):
        planner.plan_remainder("pf", from_step=23, from_cell=(3, 3), start_xy=p0, start_velocity=v0)
