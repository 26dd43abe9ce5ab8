"""The DP against brute force over every feasible path, and the constraints of its paths."""
import itertools

import numpy as np
import pytest

from uav_cell_planner.core import (ALL_ACTIONS, PER_PLAN_FIELDS, InfeasibleMissionError, Mission, Planner,
                                   ScenarioError, available_actions, random_layout)
from uav_cell_planner.core.dp import solve


def _brute_force(reward, n_steps, start, goal, actions):
    """Best summed reward over every action sequence of length n_steps that stays on the grid and ends at goal."""
    ny, nx = reward.shape
    best = -np.inf
    for seq in itertools.product(actions, repeat=n_steps):
        x, y = start
        total = reward[y, x]
        for dx, dy in seq:
            x, y = x + dx, y + dy
            if not (0 <= x < nx and 0 <= y < ny):
                break
            total += reward[y, x]
        else:
            if (x, y) == tuple(goal):
                best = max(best, total)
    return best


def _small_mission(nx, ny, n_steps, v_max=17.7, start=(0, 0), goal=None):
    goal = goal or (nx - 1, ny - 1)
    return Mission(
        area=(0, 0, 100 * (nx - 1), 100 * (ny - 1)),
        start=(100 * start[0], 100 * start[1]),
        goal=(100 * goal[0], 100 * goal[1]),
        duration=8 * n_steps,
        v_max=v_max,
    )


@pytest.mark.parametrize("objective", ["pf", "sum_rate", "p5"])
@pytest.mark.parametrize(
    ("nx", "ny", "n_steps", "v_max", "start", "goal"),
    [
        (3, 3, 4, 17.7, (0, 0), (2, 2)),     # diagonals allowed
        (4, 3, 5, 17.7, (0, 0), (3, 2)),
        (3, 3, 5, 12.5, (0, 0), (2, 2)),     # axis moves only (Manhattan 4 <= 5)
        (3, 3, 4, 17.7, (1, 1), (1, 1)),     # round trip
    ],
)
def test_dp_optimum_equals_brute_force(objective, nx, ny, n_steps, v_max, start, goal):
    mission = _small_mission(nx, ny, n_steps, v_max, start, goal)
    layout = random_layout(seed=nx * 100 + n_steps, n_mbs=3, n_ues=12, area=mission.area)
    planner = Planner(mission, layout)
    plan = planner.plan(objective, smoothing="none")
    reward = planner.reward_grid(objective)
    expected = _brute_force(reward, n_steps, start, goal, available_actions(mission))
    assert plan.optimal_value == pytest.approx(expected, rel=1e-12, abs=1e-12)
    assert plan.objective_value == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_dp_on_random_rewards_with_ties_is_optimal_and_deterministic():
    rng = np.random.default_rng(0)
    reward = rng.integers(0, 3, size=(3, 4)).astype(float)  # many exact ties
    steps = np.broadcast_to(reward, (6,) + reward.shape)  # one table for the 5 moves' 6 steps
    first = solve(steps, (0, 0), (3, 2), ALL_ACTIONS)
    again = solve(steps, (0, 0), (3, 2), ALL_ACTIONS)
    assert first.optimal_value == _brute_force(reward, 5, (0, 0), (3, 2), ALL_ACTIONS)
    np.testing.assert_array_equal(first.cells, again.cells)
    assert reward[first.cells[:, 1], first.cells[:, 0]].sum() == first.optimal_value



@pytest.mark.parametrize("masked", [False, True])
@pytest.mark.parametrize("seed", range(6))
def test_one_table_broadcast_to_every_step_plans_as_its_copy_bit_for_bit(seed, masked):
    """The one DP entry writes a broadcast table once (the old ``solve``) and a schedule per step (the old
    ``solve_schedule``): both ways give the same path and value, to the bit, with and without a step mask."""
    rng = np.random.default_rng(seed)
    ny, nx = (int(v) for v in rng.integers(3, 7, 2))
    n = nx + ny - 2 + int(rng.integers(0, 4))
    reward = rng.normal(-3.0, 2.0, (ny, nx))
    reward[rng.random((ny, nx)) < 0.2] = rng.integers(-2, 2)  # ties
    actions = ALL_ACTIONS if seed % 2 else ALL_ACTIONS[:5]
    allowed = {2: rng.random((ny, nx)) < 0.8, 3: np.ones((ny, nx), bool)} if masked else None
    view = np.broadcast_to(reward, (n + 1, ny, nx))
    assert view.strides[0] == 0
    try:
        copied = solve(np.array(view), (0, 0), (nx - 1, ny - 1), actions, allowed)
    except InfeasibleMissionError:
        with pytest.raises(InfeasibleMissionError, match="through the allowed cells"):
            solve(view, (0, 0), (nx - 1, ny - 1), actions, allowed)
        return
    once = solve(view, (0, 0), (nx - 1, ny - 1), actions, allowed)
    np.testing.assert_array_equal(once.cells, copied.cells)
    assert once.optimal_value == copied.optimal_value

@pytest.mark.parametrize("objective", ["pf", "sum_rate", "p5"])
@pytest.mark.parametrize(("v_max", "max_speed"), [(17.7, 100 * 2**0.5 / 8), (12.5, 12.5)])
def test_paper_path_keeps_start_goal_deadline_and_speed(objective, v_max, max_speed):
    mission = Mission(v_max=v_max, duration=240 if v_max > 13 else 256)
    plan = Planner(mission, random_layout(5, 4, 100)).plan(objective)
    wp = plan.waypoints_xy
    assert wp.shape == (mission.n_steps + 1, 2)
    assert tuple(wp[0]) == mission.start and tuple(wp[-1]) == mission.goal
    moves = np.diff(plan.cells, axis=0)
    allowed = set(available_actions(mission))
    assert all(tuple(m) in allowed for m in moves)
    speeds = np.hypot(*np.diff(wp, axis=0).T) / mission.delta
    assert speeds.max() <= v_max + 1e-9
    assert speeds.max() == pytest.approx(max_speed) or speeds.max() < max_speed
    x_min, y_min, x_max, y_max = mission.area
    assert (wp >= [x_min, y_min]).all() and (wp <= [x_max, y_max]).all()


def test_hover_only_mission_stays_at_start():
    mission = Mission(goal=(0, 0), v_max=1.0)
    assert available_actions(mission) == ((0, 0),)
    plan = Planner(mission, random_layout(1, 2, 5)).plan("pf", smoothing="none")
    assert (plan.waypoints_xy == 0).all()


def test_minimum_duration_is_feasible_and_follows_the_straight_diagonal():
    mission = Mission(duration=80)
    plan = Planner(mission, random_layout(2, 4, 100)).plan("sum_rate")
    np.testing.assert_array_equal(plan.cells, np.column_stack([np.arange(11), np.arange(11)]))


def test_planner_reuses_reward_tables_for_other_durations():
    planner = Planner(Mission(), random_layout(4, 4, 50))
    table = planner.reward_grid("pf")
    short = planner.plan("pf", mission=Mission(duration=160))
    assert planner.reward_grid("pf") is table
    assert short.waypoints_xy.shape == (21, 2)
    fresh = Planner(Mission(duration=160), random_layout(4, 4, 50)).plan("pf")
    np.testing.assert_array_equal(short.cells, fresh.cells)


@pytest.mark.parametrize("change", [{"outage_threshold": 0.5}, {"uav_height": 150.0}, {"grid_step": 50.0}])
def test_plan_with_a_mission_that_needs_new_tables_is_refused_by_name(change):
    """Issue 10 item 7: outage_threshold (evaluated by the Planner's radio model) was not in the core's list."""
    planner = Planner(Mission(), random_layout(4, 4, 50))
    (name,) = change
    with pytest.raises(ScenarioError, match=f"mission changes {name}: make a new Planner"):
        planner.plan("pf", mission=Mission(**change))


def test_one_definition_of_the_per_plan_fields():
    """The node's Planner cache and --check key on Mission.planner_key(), which leaves out PER_PLAN_FIELDS only."""
    mission = Mission()
    assert set(dict(mission.planner_key())) == set(mission.to_dict()) - set(PER_PLAN_FIELDS)
    for name, value in [("duration", 160.0), ("v_max", 30.0), ("goal", (900.0, 900.0))]:
        assert mission.replace(**{name: value}).planner_key() == mission.planner_key()
    assert mission.replace(outage_threshold=0.5).planner_changes(mission) == ["outage_threshold"]
    hash(mission.planner_key())


def test_unreachable_goal_is_refused_with_a_message_that_reads_right():
    """Issue 10 item 8: the message said 'shorter than the minimum never (no move is within v_max)'."""
    with pytest.raises(InfeasibleMissionError) as refused:
        Mission(v_max=5.0)  # 40 m per 8 s decision interval on a 100 m grid: only hovering is possible
    message = str(refused.value)
    assert "never" not in message and "shorter than" not in message
    assert message.startswith("mission infeasible: goal [1000.0, 1000.0] cannot be reached from start [0.0, 0.0]")
    assert "v_max 5 m/s the UAV flies 40 m per decision interval of 8 s, less than the grid step 100 m" in message
