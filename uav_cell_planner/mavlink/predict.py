"""A prediction of how a multicopter flies a timed plan under the closed loop (pure numpy).

Along the planned path (arc length s), the vehicle is a point mass whose acceleration changes at
most at the waypoint jerk J and stays within the waypoint acceleration A, and whose speed stays
within the speed cap. It is steered as :mod:`.schedule` steers the real one: the speed it aims for
is ``v_plan(t + lead) + (s_plan(t) - s) / catch_up``, reached by the fastest jerk-limited change.
The predicted arrival is when it reaches the end of the path. This is what
:func:`~.flyable.build_flyable_mission` checks before anything is uploaded, and what
``benchmarks/bench_sitl_flight.py`` compares with the flights on SITL.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core import Trajectory
from .schedule import ScheduleTracker

#: Integration step of the prediction, s.
STEP_S = 0.05


@dataclass(frozen=True)
class Prediction:
    """:param arrival_s: predicted mission time at the end of the path, s.
    :param lag_max_m: largest predicted distance behind the plan along the path, m.
    :param times_s, s_m: the predicted progress (mission clock, along-track distance)."""

    arrival_s: float
    lag_max_m: float
    times_s: np.ndarray
    s_m: np.ndarray


def predict_flight(reference: Trajectory, speed_cap_mps: float, accel_mps2: float, jerk_mps3: float,
                   start_speed_mps: float | None = None, lead_s: float = 2.0, catch_up_s: float = 6.0) -> Prediction:
    """Predict the closed-loop flight of ``reference`` (see the module docstring).

    :param start_speed_mps: the speed at the start (default: the plan's, as after a run-up).
    """
    # Planned progress as the loop sees it; past T at the final speed (the run-out passes the goal at speed).
    s_plan = ScheduleTracker(reference, max_speed_mps=speed_cap_mps).planned_s
    t_ref = np.asarray(reference.times_s, dtype=np.float64)
    t0, t_end = float(t_ref[0]), float(t_ref[-1])
    total = s_plan(t_end)

    v = (s_plan(t0 + 1.0) - s_plan(t0)) if start_speed_mps is None else float(start_speed_mps)
    s, a, t = 0.0, 0.0, t0
    times, progress = [t], [s]
    lag = 0.0
    limit = t_end * 3 + 600.0
    while s < total - 1e-6 and t < limit:
        v_plan = s_plan(t + lead_s + 0.5) - s_plan(t + lead_s - 0.5)
        v_aim = min(speed_cap_mps, max(0.0, v_plan + (s_plan(t) - s) / catch_up_s))
        # Jerk-limited approach to v_aim: the acceleration that still stops on it, then the jerk limit.
        dv = v_aim - v
        a_des = math.copysign(min(accel_mps2, math.sqrt(2.0 * jerk_mps3 * abs(dv))), dv)
        a += max(-jerk_mps3 * STEP_S, min(jerk_mps3 * STEP_S, a_des - a))
        v = min(speed_cap_mps, max(0.0, v + a * STEP_S))
        s += v * STEP_S
        t += STEP_S
        lag = max(lag, s_plan(t) - s)
        times.append(t)
        progress.append(s)
    return Prediction(arrival_s=t, lag_max_m=lag, times_s=np.asarray(times), s_m=np.asarray(progress))
