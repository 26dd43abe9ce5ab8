"""The closed-loop flight prediction (mavlink/predict.py): pure, no vehicle."""
from __future__ import annotations

import numpy as np
import pytest

from uav_cell_planner.core import Trajectory
from uav_cell_planner.mavlink.predict import predict_flight


def _straight(v: float, duration: float = 100.0) -> Trajectory:
    t = np.arange(0.0, duration + 0.25, 0.5)
    return Trajectory(t, np.column_stack([v * t, 0 * t]), np.tile([v, 0.0], (t.size, 1)))


def test_a_plan_within_the_limits_arrives_on_time() -> None:
    p = predict_flight(_straight(10.0), speed_cap_mps=17.7, accel_mps2=2.5, jerk_mps3=1.0)
    assert p.arrival_s == pytest.approx(100.0, abs=0.5) and p.lag_max_m < 5.0


def test_a_plan_above_the_speed_cap_is_late_by_the_distance_over_the_cap() -> None:
    p = predict_flight(_straight(15.0), speed_cap_mps=10.0, accel_mps2=2.5, jerk_mps3=1.0)
    assert p.arrival_s == pytest.approx(1500.0 / 10.0, rel=0.02)


def test_starting_from_rest_costs_the_s_curve_and_the_loop_catches_up() -> None:
    rest = predict_flight(_straight(12.0), speed_cap_mps=17.7, accel_mps2=2.5, jerk_mps3=1.0, start_speed_mps=0.0)
    assert 3.0 < rest.lag_max_m < 12.0 * (12.0 / 2.5 + 2.5)  # behind by part of the S-curve distance
    assert rest.arrival_s == pytest.approx(100.0, abs=1.0)     # spare speed to catch up before T
    capped = predict_flight(_straight(12.0), speed_cap_mps=12.0, accel_mps2=2.5, jerk_mps3=1.0, start_speed_mps=0.0)
    assert capped.arrival_s > 100.0 + 3.0                      # no spare speed: the lag stays
