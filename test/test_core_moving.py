"""Moving UEs (issue 9 item 2): the reflected constant-velocity motion, the scenario key, the time-varying
rewards C_j(s) and the DP on them; static layouts stay bit-identical."""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from uav_cell_planner.core import (Layout, Mission, Planner, ScenarioError, available_actions, evaluate,
                                   evaluate_moving, random_layout, random_ue_velocities, scenario_from_dict,
                                   scenario_to_dict)
from uav_cell_planner.core.dp import solve
from uav_cell_planner.core.radio import RadioModel
from uav_cell_planner.core.schedule import reachable

AREA = (0.0, 0.0, 1000.0, 1000.0)


def _billiard(x0: float, v: float, lo: float, hi: float, dt: float) -> float:
    """One coordinate of a point bouncing between walls, by following it wall to wall (a second transcription)."""
    x, t = x0, dt
    sign = 1.0 if t >= 0 else -1.0
    v, t = v * sign, abs(t)
    while v != 0.0:
        wall = hi if v > 0 else lo
        to_wall = (wall - x) / v
        if to_wall >= t:
            return x + v * t
        x, t, v = wall, t - to_wall, -v
    return x


def test_motion_reflects_at_the_area_edges_like_a_billiard_ball():
    rng = np.random.default_rng(3)
    xy = rng.uniform(0, 1000, (40, 2))
    velocity = rng.normal(0, 15, (40, 2))
    layout = Layout(mbs_xy=[[500, 500]], ue_xy=xy, ue_velocity=velocity)
    for t in (0.5, 7.0, 64.0, 240.0, 1234.5, -33.0):
        got = layout.ue_positions_at(t, AREA)
        want = np.array([[_billiard(xy[k, c], velocity[k, c], 0.0, 1000.0, t) for c in (0, 1)] for k in range(40)])
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
        assert (got >= 0).all() and (got <= 1000).all()


def test_motion_hand_values_and_velocity_flip():
    layout = Layout(mbs_xy=[[1, 1]], ue_xy=[[10.0, 500.0], [990.0, 20.0]], ue_velocity=[[-2.0, 0.0], [5.0, 1.0]])
    later = layout.at(10.0, AREA)
    np.testing.assert_allclose(later.ue_xy, [[10.0, 500.0], [960.0, 30.0]])  # 10 - 20 -> -10 -> 10; 990 + 50 -> 1040 -> 960
    np.testing.assert_array_equal(later.ue_velocity, [[2.0, 0.0], [-5.0, 1.0]])
    assert later.time_s == 10.0
    # Positions are relative to the layout's own time: the later layout predicts the same future.
    np.testing.assert_allclose(later.ue_positions_at(50.0, AREA), layout.ue_positions_at(50.0, AREA), atol=1e-9)


def test_coordinates_that_do_not_move_keep_their_exact_value():
    xy = np.array([[123.456789, 0.1 + 0.2], [999.999, 1e-7]])
    layout = Layout(mbs_xy=[[1, 1]], ue_xy=xy, ue_velocity=[[0.0, 3.0], [0.0, 0.0]])
    moved = layout.ue_positions_at(77.7, AREA)
    assert moved[0, 0] == xy[0, 0] and (moved[1] == xy[1]).all()
    assert layout.ue_positions_at(0.0, AREA) is layout.ue_xy


@pytest.mark.parametrize(("velocity", "needle"), [
    ([[1.0, 2.0]], "1 given for 2 UE positions"),
    ([[1.0, 2.0], [float("nan"), 0.0]], r"ue velocities\[1\] = \[nan, 0.0\] is not finite"),
    ([1.0, 2.0], "pairs in m/s, got shape"),
    ("fast", "must be a list of \\[vx, vy\\] pairs"),
])
def test_bad_velocities_are_refused_naming_the_value(velocity, needle):
    with pytest.raises(ScenarioError, match=needle):
        Layout(mbs_xy=[[1, 1]], ue_xy=[[1, 2], [3, 4]], ue_velocity=velocity)


def test_layout_time_must_be_finite():
    with pytest.raises(ScenarioError, match="time_s must be a finite number of seconds, got inf"):
        Layout(mbs_xy=[[1, 1]], ue_xy=[[1, 2]], ue_velocity=[[1, 0]], time_s=float("inf"))


def _doc(velocities=None):
    doc = {"mbs": {"positions": [[420.5, 130.0], [880.2, 610.7]]}, "ues": {"positions": [[10.0, 20.0], [500.0, 500.0]]}}
    if velocities is not None:
        doc["ues"]["velocities"] = velocities
    return doc


def test_scenario_key_ues_velocities_round_trips_and_static_documents_are_unchanged():
    moving = scenario_from_dict(_doc([[1.5, 0.0], [0.0, -3.0]]))
    np.testing.assert_array_equal(moving.layout.ue_velocity, [[1.5, 0.0], [0.0, -3.0]])
    assert moving.layout.is_moving
    again = scenario_from_dict(scenario_to_dict(moving))
    assert again.layout == moving.layout
    static = scenario_to_dict(scenario_from_dict(_doc()))
    assert set(static["ues"]) == {"height", "positions"}  # no velocities key for a static layout


@pytest.mark.parametrize(("velocities", "needle"), [
    ([[1.5, 0.0]], "1 given for 2 UE positions"),
    ([[1.5, 0.0], [None, 1.0]], r"ue velocities\[1\]"),
])
def test_scenario_bad_velocities_are_named(velocities, needle):
    with pytest.raises(ScenarioError, match=needle):
        scenario_from_dict(_doc(velocities))


def test_scenario_with_unknown_ues_key_lists_velocities_as_allowed():
    doc = _doc()
    doc["ues"]["speed"] = 3
    with pytest.raises(ScenarioError, match="allowed: height, positions, velocities"):
        scenario_from_dict(doc)


def test_zero_velocities_give_bit_identical_plans_and_figures():
    mission = Mission()
    base = random_layout(11, 4, 60)
    zero = Layout(mbs_xy=base.mbs_xy, ue_xy=base.ue_xy, ue_velocity=np.zeros((60, 2)), time_s=55.0)
    assert not zero.is_moving and zero == base
    a, b = Planner(mission, base), Planner(mission, zero)
    for objective in ("pf", "sum_rate", "p5"):
        for smoothing in ("bezier", "none"):
            pa, pb = a.plan(objective, smoothing), b.plan(objective, smoothing)
            np.testing.assert_array_equal(pa.cells, pb.cells)
            assert pa.objective_value == pb.objective_value and pa.optimal_value == pb.optimal_value
            np.testing.assert_array_equal(pa.trajectory().xy_m, pb.trajectory().xy_m)
            assert a.evaluate(pa.trajectory()) == b.evaluate(pb.trajectory())


def _moving(seed=5, n_ues=30, speed=6.0, mission=Mission()):
    base = random_layout(seed, 3, n_ues, mission.area)
    return Layout(mbs_xy=base.mbs_xy, ue_xy=base.ue_xy, ue_velocity=random_ue_velocities(seed, n_ues, speed))


def test_random_velocities_leave_the_positions_of_random_layout_alone():
    v = random_ue_velocities(7, 50, 4.0)
    np.testing.assert_allclose(np.hypot(*v.T), 4.0)
    np.testing.assert_array_equal(random_layout(7, 4, 50).ue_xy, random_layout(7, 4, 50).ue_xy)
    with pytest.raises(ScenarioError, match="UE speed must be a finite number >= 0 m/s, got -1"):
        random_ue_velocities(7, 5, -1.0)


def test_each_schedule_row_is_the_static_table_of_the_ues_at_that_step():
    mission = Mission(duration=160)
    layout = _moving()
    planner = Planner(mission, layout)
    for objective in ("pf", "sum_rate", "p5"):
        schedule = planner.reward_schedule(objective)
        assert schedule.shape == (mission.n_steps + 1, 11, 11)
        for j in (0, 1, 7, mission.n_steps):
            snapshot = Layout(mbs_xy=layout.mbs_xy, ue_xy=layout.ue_positions_at(j * mission.delta, mission.area))
            np.testing.assert_array_equal(schedule[j], Planner(mission, snapshot).reward_grid(objective))
    np.testing.assert_array_equal(planner.reward_schedule("pf")[0], Planner(mission, layout.frozen()).reward_grid("pf"))
    assert not np.array_equal(planner.reward_schedule("pf")[0], planner.reward_schedule("pf")[-1])


def test_schedule_snapshots_every_r_steps_at_the_middle_of_their_steps():
    mission = Mission(duration=160)
    planner = Planner(mission, _moving())
    sched = planner.schedule(period_steps=4)
    np.testing.assert_array_equal(sched.times_s[:3], [12.0, 44.0, 76.0])  # (4b + 1.5) * 8 s
    table = planner.reward_schedule("pf", period_steps=4)
    np.testing.assert_array_equal(table[0], table[3])
    assert not np.array_equal(table[3], table[4])
    exact_middle = Planner(mission, Layout(mbs_xy=planner.layout.mbs_xy,
                                           ue_xy=planner.layout.ue_positions_at(44.0, mission.area)))
    np.testing.assert_array_equal(table[5], exact_middle.reward_grid("pf"))
    with pytest.raises(ScenarioError, match="period_steps .* must be an integer >= 1, got 0"):
        planner.schedule(period_steps=0)


def _brute_force_schedule(rewards, start, goal, actions, allowed=None):
    """Best sum_j C_j(s_j) over every action sequence (a transcription of the definition)."""
    n = rewards.shape[0] - 1
    ny, nx = rewards.shape[1:]
    best, best_cells = -np.inf, None
    for seq in itertools.product(actions, repeat=n):
        x, y = start
        total, cells = rewards[0, y, x], [(x, y)]
        for j, (dx, dy) in enumerate(seq, start=1):
            x, y = x + dx, y + dy
            if not (0 <= x < nx and 0 <= y < ny) or (allowed and j in allowed and not allowed[j][y, x]):
                break
            total += rewards[j, y, x]
            cells.append((x, y))
        else:
            if (x, y) == tuple(goal) and total > best:
                best, best_cells = total, cells
    return best, best_cells


def _small_mission(nx, ny, n_steps, v_max=17.7):
    return Mission(area=(0, 0, 100 * (nx - 1), 100 * (ny - 1)), goal=(100 * (nx - 1), 100 * (ny - 1)),
                   duration=8 * n_steps, v_max=v_max)


@pytest.mark.parametrize("objective", ["pf", "sum_rate", "p5"])
@pytest.mark.parametrize(("nx", "ny", "n_steps", "v_max"), [(3, 3, 5, 17.7), (4, 3, 5, 17.7), (3, 3, 6, 12.5)])
def test_moving_plan_equals_brute_force_on_the_time_varying_rewards(objective, nx, ny, n_steps, v_max):
    mission = _small_mission(nx, ny, n_steps, v_max)
    base = random_layout(nx * 10 + n_steps, 3, 12, mission.area)
    layout = Layout(mbs_xy=base.mbs_xy, ue_xy=base.ue_xy, ue_velocity=random_ue_velocities(1, 12, 20.0))
    planner = Planner(mission, layout)
    plan = planner.plan(objective, smoothing="none")
    rewards = planner.reward_schedule(objective)
    assert not np.array_equal(rewards[0], rewards[-1])  # the rewards really change over time
    best, _ = _brute_force_schedule(rewards, (0, 0), (nx - 1, ny - 1), available_actions(mission))
    assert plan.optimal_value == pytest.approx(best, rel=1e-12, abs=1e-12)
    steps = np.arange(n_steps + 1)
    assert rewards[steps, plan.cells[:, 1], plan.cells[:, 0]].sum() == pytest.approx(best, rel=1e-12, abs=1e-12)
    # ... and differs from planning on the frozen initial layout in value (the frozen plan is worse here or equal).
    frozen = Planner(mission, layout.frozen()).plan(objective, smoothing="none")
    assert rewards[steps, frozen.cells[:, 1], frozen.cells[:, 0]].sum() <= best + 1e-12


def test_dp_schedule_with_random_rewards_and_masks_equals_brute_force():
    rng = np.random.default_rng(2)
    from uav_cell_planner.core import ALL_ACTIONS

    for trial in range(12):
        ny, nx = (int(v) for v in rng.integers(2, 4, 2))
        n = nx + ny - 2 + int(rng.integers(0, 2))  # at most 5 moves: 9^5 sequences
        rewards = rng.integers(-2, 3, (n + 1, ny, nx)).astype(float)  # ties
        actions = ALL_ACTIONS if trial % 2 else ALL_ACTIONS[:5]
        allowed = {2: rng.random((ny, nx)) < 0.7} if n >= 2 and trial % 3 else None
        best, _ = _brute_force_schedule(rewards, (0, 0), (nx - 1, ny - 1), actions, allowed)
        if not np.isfinite(best):
            with pytest.raises(Exception, match="not reachable"):
                solve(rewards, (0, 0), (nx - 1, ny - 1), actions, allowed)
            continue
        got = solve(rewards, (0, 0), (nx - 1, ny - 1), actions, allowed)
        assert got.optimal_value == best
        assert rewards[np.arange(n + 1), got.cells[:, 1], got.cells[:, 0]].sum() == best


def test_schedule_is_filled_only_where_a_path_can_go_and_stays_small():
    mission = Mission(duration=96)  # N = 12, 2 steps of slack over the 10-step diagonal
    planner = Planner(mission, _moving(n_ues=40))
    planner.plan("pf")
    sched = planner.schedule()
    alive = reachable(available_actions(mission), mission.grid, (0, 0), (10, 10), mission.n_steps)
    assert sched.computed_pairs == int(alive.sum()) < alive.size // 3
    table = sched._tables["pf"]
    assert table.shape == (mission.n_steps + 1, mission.grid.size)  # snapshots x cells, never x UEs
    # The pruned plan equals the plan on the full schedule.
    full = planner.reward_schedule("pf")
    plan = planner.plan("pf", smoothing="none")
    reference = solve(full, (0, 0), (10, 10), available_actions(mission))
    np.testing.assert_array_equal(plan.cells, reference.cells)


def test_evaluate_moving_uses_the_ues_at_each_sample_time():
    mission = Mission()
    layout = _moving(n_ues=25)
    planner = Planner(mission, layout)
    flown = planner.plan("pf").trajectory()
    got = planner.evaluate(flown)
    rates = np.vstack([
        RadioModel(mission, Layout(mbs_xy=layout.mbs_xy, ue_xy=layout.ue_positions_at(t, mission.area))).rates(xy[None])
        for t, xy in zip(flown.times_s, flown.xy_m)
    ])
    assert got.capacity == pytest.approx(rates.mean(), rel=1e-14)
    assert got.outage == pytest.approx(np.mean(rates < mission.outage_threshold), abs=0)
    static = layout.frozen()
    assert evaluate_moving(mission, static, flown.times_s, flown.xy_m) == evaluate(RadioModel(mission, static), flown.xy_m)
    frozen_eval = Planner(mission, static).evaluate(flown)
    assert frozen_eval != got
    assert math.isfinite(got.capacity)


def test_plan_on_coarser_snapshots_uses_the_snapshot_rewards():
    mission = Mission(duration=160)
    planner = Planner(mission, _moving(n_ues=20))
    coarse = planner.plan("pf", smoothing="none", period_steps=5)
    table = planner.reward_schedule("pf", period_steps=5)
    steps = np.arange(mission.n_steps + 1)
    assert coarse.objective_value == pytest.approx(table[steps, coarse.cells[:, 1], coarse.cells[:, 0]].sum(), rel=1e-12)
    best, _ = _brute_force_schedule(table[:6], (0, 0), tuple(coarse.cells[5]), available_actions(mission))
    assert table[steps[:6], coarse.cells[:6, 1], coarse.cells[:6, 0]].sum() == pytest.approx(best, rel=1e-12)


def test_a_plan_says_which_ue_snapshots_its_rewards_had():
    """``Plan.period_steps`` is what a log records and a check re-plans with: r for a moving layout's
    approximate schedule, 1 for exact rewards (static layouts, given rewards, a snapshot per step)."""
    mission = Mission(duration=160)
    moving = Planner(mission, _moving(n_ues=20))
    assert moving.plan("pf", smoothing="none", period_steps=5).period_steps == 5
    assert moving.plan("pf", smoothing="none").period_steps == 1
    rest = moving.plan_remainder("pf", from_step=4, from_cell=(2, 2), smoothing="none", period_steps=3)
    assert rest.period_steps == 3
    given = moving.plan_remainder("pf", from_step=4, from_cell=(2, 2), smoothing="none", period_steps=3,
                                  rewards=moving.reward_schedule("pf"))
    assert given.period_steps == 1
    static = Planner(mission, _moving(n_ues=20).frozen())
    assert static.plan("pf", period_steps=5).period_steps == 1
    with pytest.raises(ScenarioError, match="period_steps"):
        moving.plan("pf", period_steps=0)


def test_schedule_with_a_cell_stride_interpolates_its_knots_bilinearly():
    """cell_stride c: each snapshot is computed at every c-th column and row (and the last) only; the
    other cells are the bilinear interpolation of their four knots (an independent np.interp here)."""
    mission = Mission(duration=160, grid_step=50.0)  # 21 x 21 cells: knots 0, 3, ..., 18, 20
    planner = Planner(mission, _moving())
    table = planner.reward_schedule("pf", period_steps=4, cell_stride=3)
    snapshots = planner.reward_schedule("pf", period_steps=4)
    knots = np.r_[np.arange(0, 21, 3), 20]
    np.testing.assert_array_equal(table[:, knots[:, None], knots[None, :]], snapshots[:, knots[:, None], knots[None, :]])
    cells = np.arange(21)
    for j in (0, 9, 20):
        rows = np.array([np.interp(cells, knots, snapshots[j, k, knots]) for k in knots])  # along x, knot rows
        expected = np.array([np.interp(cells, knots, rows[:, i]) for i in cells]).T  # then along y
        np.testing.assert_allclose(table[j], expected, rtol=1e-12, atol=0)
    sched = planner.schedule(period_steps=4, cell_stride=3)
    assert sched.computed_pairs == sched.n_snapshots * knots.size ** 2  # only the knots were computed
    assert not np.array_equal(table[9], snapshots[9])
    with pytest.raises(ScenarioError, match=r"cell_stride .* must be an integer >= 1, got 0"):
        planner.schedule(cell_stride=0)


def test_plan_on_a_cell_stride_is_optimal_for_the_interpolated_rewards_and_says_so():
    mission = _small_mission(5, 4, 6)
    planner = Planner(mission, _moving(seed=8, mission=mission))
    for smoothing in ("none", "bezier"):
        plan = planner.plan("sum_rate", smoothing=smoothing, period_steps=2, cell_stride=2)
        table = planner.reward_schedule("sum_rate", period_steps=2, cell_stride=2)
        best, _ = _brute_force_schedule(table, (0, 0), (4, 3), available_actions(mission))
        assert plan.objective_value == pytest.approx(best, rel=1e-12)
        assert (plan.period_steps, plan.cell_stride) == (2, 2)
    rest = planner.plan_remainder("pf", from_step=2, from_cell=(1, 1), smoothing="none", cell_stride=2)
    assert (rest.period_steps, rest.cell_stride) == (1, 2)
    exact = planner.plan("pf", smoothing="none")
    assert (exact.period_steps, exact.cell_stride) == (1, 1)
    assert Planner(mission, planner.layout.frozen()).plan("pf", cell_stride=2).cell_stride == 1  # static: exact
