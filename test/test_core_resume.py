"""Resuming a mission after a pilot took over (issue 20 item 2, core/resume.py): the rest from the
vehicle's position, hovering, at the first step boundary after now + margin, optimal against brute
force, starting at the vehicle, within v_max, at the goal at T; a deadline that cannot be met is
refused by name."""
from __future__ import annotations

import numpy as np
import pytest

from test_core_replan import _expected, _mission
from uav_cell_planner.core import InfeasibleRemainderError, Planner, ScenarioError, random_layout
from uav_cell_planner.core.resume import nearest_cell, plan_resumed, resume_switch


@pytest.mark.parametrize("smoothing", ["bezier", "none"])
@pytest.mark.parametrize("objective", ["pf", "sum_rate", "p5"])
@pytest.mark.parametrize(("xy", "now_s"), [((130.0, 40.0), 17.0), ((-30.0, 260.0), 9.5), ((200.0, 0.0), 24.0)])
def test_the_resumed_rest_is_optimal_starts_at_the_vehicle_and_ends_at_the_goal_at_t(smoothing, objective, xy, now_s):
    mission = _mission(3, 3, 7)
    planner = Planner(mission, random_layout(4, 3, 12, mission.area))
    rest = plan_resumed(planner, objective, smoothing, now_s, 4.0, xy)
    assert rest.from_step == int(np.ceil((now_s + 4.0) / mission.delta))
    assert tuple(rest.cells[0]) == nearest_cell(mission, np.array(xy))
    best, nx_value = _expected(planner, mission, rest, planner.reward_schedule(objective, first_step=rest.from_step),
                               objective)
    assert rest.optimal_value == pytest.approx(best, rel=1e-12) and nx_value == pytest.approx(best, rel=1e-12)
    flown = rest.trajectory()
    assert flown.times_s[0] == rest.start_time_s and flown.times_s[-1] == mission.duration
    start = np.array(xy) if smoothing == "bezier" else mission.grid.xy(rest.cells[:1])[0]
    np.testing.assert_allclose(flown.xy_m[0], start, atol=1e-9)
    np.testing.assert_allclose(flown.xy_m[-1], mission.goal, atol=1e-9)
    if smoothing == "bezier":
        np.testing.assert_allclose(rest.start_velocity_mps, 0.0)  # from a hover
        assert rest.max_speed_bound_mps() <= mission.v_max + 1e-6


def test_the_nearest_cell_is_clipped_into_the_grid():
    mission = _mission(3, 3, 7)
    assert nearest_cell(mission, np.array([149.0, 51.0])) == (1, 1)
    assert nearest_cell(mission, np.array([-500.0, 900.0])) == (0, 2)


@pytest.mark.parametrize(("now_s", "xy", "needle"), [
    (50.0, (200.0, 200.0), "at or past the deadline T = 56 s"),  # the first boundary after now + margin is T
    (44.0, (0.0, 0.0), "needs 2 steps (16 s) at v_max 17.7 m/s, 1 steps (8 s) are left"),  # two diagonals, one step
    (28.0, (-300.0, 0.0), "the deadline can no longer be met from [-300.0, 0.0] m"),  # off the area: fine, in time
])
def test_a_deadline_that_cannot_be_met_is_refused_by_name(now_s, xy, needle):
    mission = _mission(3, 3, 7)
    planner = Planner(mission, random_layout(4, 3, 12, mission.area))
    with pytest.raises(InfeasibleRemainderError, match="resume refused") as err:
        plan_resumed(planner, "pf", "bezier", now_s, 4.0, xy)
    assert needle in str(err.value), err.value


@pytest.mark.parametrize(("kwargs", "needle"), [
    ({"now_s": float("nan")}, "now_s must be a finite number"),
    ({"margin_s": -1.0}, "margin_s must be >= 0"),
    ({"xy_m": (1.0, float("inf"))}, "xy_m must be a finite"),
    ({"xy_m": (1.0, 2.0, 3.0)}, "xy_m must be a finite"),
])
def test_bad_resume_arguments_are_named(kwargs, needle):
    args = {"now_s": 10.0, "margin_s": 4.0, "xy_m": (0.0, 0.0), **kwargs}
    with pytest.raises(ScenarioError, match=needle):
        resume_switch(_mission(3, 3, 7), **args)
