"""core.ue_motion: random-waypoint UEs -- deterministic, at their speed, inside the area, velocities that change."""
from __future__ import annotations

import numpy as np
import pytest

from uav_cell_planner.core import DEFAULT_MISSION, ScenarioError, random_layout
from uav_cell_planner.core.ue_motion import RandomWaypointUes, random_waypoint_network

AREA = DEFAULT_MISSION.area


def test_the_same_function_of_time_whatever_is_asked_first():
    times = [0.0, 3.5, 400.0, 1200.0, 17.0]
    a = random_waypoint_network(5, 4, 50, AREA, 1.5, 10.0)
    b = random_waypoint_network(5, 4, 50, AREA, 1.5, 10.0)
    first = [a.state_at(t) for t in times]
    second = [b.state_at(t) for t in reversed(times)][::-1]
    for (xa, va), (xb, vb) in zip(first, second):
        np.testing.assert_array_equal(xa, xb)
        np.testing.assert_array_equal(va, vb)
    other = random_waypoint_network(6, 4, 50, AREA, 1.5, 10.0)
    assert not np.array_equal(other.state_at(400.0)[0], first[2][0])


def test_starts_at_the_seeds_layout_and_walks_at_its_speed_inside_the_area():
    net = random_waypoint_network(3, 4, 40, AREA, 1.5, 0.0)
    base = random_layout(3, 4, 40, AREA)
    np.testing.assert_array_equal(net.ue_positions_at(0.0), base.ue_xy)
    np.testing.assert_array_equal(net.mbs_xy, base.mbs_xy)
    times = np.arange(0.0, 3000.0, 0.5)
    xy = np.stack([net.ue_positions_at(t) for t in times])
    speeds = np.linalg.norm(np.stack([net.state_at(t)[1] for t in times]), axis=2)
    assert np.allclose(speeds, 1.5)  # no pause: always walking at 1.5 m/s
    step = np.linalg.norm(np.diff(xy, axis=0), axis=2)
    assert step.max() <= 1.5 * 0.5 + 1e-9  # continuous, never faster than the speed (turns cut corners)
    assert (xy[..., 0] >= AREA[0]).all() and (xy[..., 0] <= AREA[2]).all()
    assert (xy[..., 1] >= AREA[1]).all() and (xy[..., 1] <= AREA[3]).all()


def test_velocities_change_and_pauses_hold_still():
    net = random_waypoint_network(8, 4, 30, AREA, 1.5, 30.0)
    times = np.arange(0.0, 4000.0, 1.0)
    states = [net.state_at(t) for t in times]
    v = np.stack([s[1] for s in states])
    directions = [{tuple(np.round(row, 9)) for row in v[:, k] if np.any(row)} for k in range(30)]
    assert min(len(d) for d in directions) >= 2  # every UE turned at least once in 4000 s
    speed = np.linalg.norm(v, axis=2)
    assert np.isin(np.round(speed, 9), [0.0, 1.5]).all()
    still = speed == 0.0
    assert 0.0 < still.mean() < 0.5
    xy = np.stack([s[0] for s in states])
    k, i = np.argwhere(still.T)[0]  # a pause: 30 s at the same place, then walking again
    assert np.array_equal(xy[i, k], xy[min(i + 29, len(times) - 1), k])
    assert net.legs_until(4000.0) >= 2


@pytest.mark.parametrize("kwargs, fragment", [
    ({"speed_mps": 0.0}, "speed must be a finite number > 0"),
    ({"speed_mps": float("nan")}, "speed must be a finite number > 0"),
    ({"pause_s": -1.0}, "pause must be a finite number >= 0"),
    ({"seed": -2}, "seed must be an integer >= 0"),
    ({"area": (0.0, 0.0, -1.0, 10.0)}, "x_max > x_min"),
    ({"start_xy": [[2000.0, 5.0]]}, "outside the area"),
])
def test_bad_parameters_are_refused_by_name(kwargs, fragment):
    values = {"mbs_xy": [[0.0, 0.0]], "start_xy": [[5.0, 5.0]], "area": AREA, "speed_mps": 1.5} | kwargs
    with pytest.raises(ScenarioError, match=fragment):
        RandomWaypointUes(**values)


def test_a_negative_time_is_refused():
    with pytest.raises(ScenarioError, match="time must be a finite number >= 0"):
        random_waypoint_network(1, 1, 2, AREA, 1.5).state_at(-1.0)
