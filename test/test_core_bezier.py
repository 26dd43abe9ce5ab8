"""The global Bezier smoother: formula, exact endpoints, speed limit."""
import math

import numpy as np
import pytest

from uav_cell_planner.core import Mission, Planner, random_layout, sample_times
from uav_cell_planner.core.bezier import bernstein_basis, bezier_position, bezier_velocity


def test_matches_the_bernstein_formula_for_a_small_degree():
    rng = np.random.default_rng(1)
    control = rng.uniform(0, 1000, (7, 2))
    n = 6
    for t in (0.0, 0.13, 0.5, 0.91, 1.0):
        expected = sum(control[i] * math.comb(n, i) * (1 - t) ** (n - i) * t**i for i in range(n + 1))
        np.testing.assert_allclose(bezier_position(control, np.array([t]))[0], expected, rtol=1e-12)


def test_basis_is_a_partition_of_unity_for_a_high_degree():
    basis = bernstein_basis(375, np.linspace(0, 1, 1001))
    assert np.isfinite(basis).all() and (basis >= 0).all()
    np.testing.assert_allclose(basis.sum(axis=1), 1.0, rtol=1e-10)


def test_velocity_is_the_time_derivative():
    rng = np.random.default_rng(2)
    control, duration = rng.uniform(0, 1000, (11, 2)), 80.0
    t = np.linspace(0.05, 0.95, 7)
    h = 1e-6
    numeric = (bezier_position(control, t + h) - bezier_position(control, t - h)) / (2 * h * duration)
    np.testing.assert_allclose(bezier_velocity(control, t, duration), numeric, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("objective", ["pf", "sum_rate", "p5"])
def test_smoothed_paper_plan_has_exact_endpoints_and_keeps_v_max(objective):
    mission = Mission()
    plan = Planner(mission, random_layout(11, 4, 100)).plan(objective)
    times = sample_times(mission.duration, 0.01)  # dense: 24,001 samples
    flown = plan.trajectory(times)
    assert tuple(flown.xy_m[0]) == mission.start
    assert tuple(flown.xy_m[-1]) == mission.goal
    assert flown.times_s[-1] == mission.duration
    speed = np.hypot(*flown.velocity_mps.T)
    assert speed.max() <= mission.v_max
    # and the positions agree: the distance covered between samples is within v_max
    step = np.hypot(*np.diff(flown.xy_m, axis=0).T) / np.diff(times)
    assert step.max() <= mission.v_max + 1e-9


def test_sample_times_end_exactly_at_the_deadline():
    np.testing.assert_array_equal(sample_times(3.0, 1.0), [0, 1, 2, 3])
    np.testing.assert_allclose(sample_times(2.5, 1.0), [0, 1, 2, 2.5])
    assert sample_times(240.0, 0.1)[-1] == 240.0
    with pytest.raises(ValueError):
        sample_times(10.0, 0.0)
