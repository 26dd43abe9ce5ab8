"""Issue 10 item 9: any tolerance >= 0 builds a flyable mission (or is refused up front, naming it)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from uav_cell_planner.core import Mission, Planner, Trajectory, random_layout
from uav_cell_planner.mavlink.geodesy import DEFAULT_ORIGIN
from uav_cell_planner.mavlink.mission import MAV_CMD_DO_CHANGE_SPEED, build_mission, fly, mission_from_plan

pytestmark = pytest.mark.timeout(60)


@pytest.fixture(scope="module")
def plans():
    """Bezier pf plans of 20 random paper layouts (T = 240 s): 11 of them failed at tolerance 0."""
    m = Mission()
    return [Planner(m, random_layout(seed, 4, 100, m.area)).plan("pf") for seed in range(1, 21)]


@pytest.mark.parametrize("tolerance_m", [0.0, 0.01, 0.1])
def test_every_layout_builds_at_small_tolerance(plans, tolerance_m):
    """Was 'leg N has no time to fly 0.01 m' (the 2 cm speed slack let the drift eat a 0.5 s leg)."""
    for plan in plans:
        built = mission_from_plan(plan, DEFAULT_ORIGIN, tolerance_m=tolerance_m)
        speeds = [it.param2 for it in built.items if it.command == MAV_CMD_DO_CHANGE_SPEED]
        assert all(math.isfinite(v) and v > 0 for v in speeds)
        flown = fly(built.items, DEFAULT_ORIGIN)  # raises on a leg without a positive speed
        t = np.arange(0.0, plan.mission.duration + 0.25, 0.5)  # the sample times the tolerance holds at
        err = np.hypot(*(flown.position(t) - plan.trajectory(t).xy_m).T).max()
        assert err <= tolerance_m + 0.04, (tolerance_m, err)  # + 1e-7 degree rounding and the 2 cm slack


def test_a_creep_below_the_position_grid_is_a_hold_not_a_zero_speed():
    """1.2 mm steps (above the 1 mm hover threshold) round to the same 1e-7 degree longitude (0.9 cm
    here): a 0 m leg before (speed 0, or NaN)."""
    t = np.arange(0.0, 10.0, 1.0)
    x = np.concatenate([[0.0], 0.0012 * np.arange(1, 4), 100.0 + 10.0 * np.arange(6)])
    xy = np.column_stack([x, np.zeros_like(x)])
    built = build_mission(Trajectory(t, xy, np.zeros_like(xy)), DEFAULT_ORIGIN, 50.0, tolerance_m=0.0,
                          home_item=False)
    assert np.all(built.leg_speed_mps > 0) and built.hold_s[0] == pytest.approx(3.0)
    flown = fly(built.items, DEFAULT_ORIGIN, home_item=False)
    assert flown.departure_s[-1] == pytest.approx(9.0, abs=0.05)


@pytest.mark.parametrize("tolerance_m", [-0.1, math.nan, math.inf])
def test_bad_tolerance_is_refused_up_front(plans, tolerance_m):
    with pytest.raises(ValueError, match="tolerance"):
        mission_from_plan(plans[0], DEFAULT_ORIGIN, tolerance_m=tolerance_m)
