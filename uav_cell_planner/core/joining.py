"""Joining plans: the one trajectory flown when a chain of plans takes over one after the other in flight.

Times are mission times, s; positions m and velocities m/s, map frame (doc/model.md, "Replanning the remainder").
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from .constants import TOLERANCE
from .errors import ScenarioError
from .plans import Plan
from .trajectory import Trajectory


def joined_trajectory(plans: Sequence[Plan], times_s: np.ndarray) -> Trajectory:
    """The trajectory flown when each plan of ``plans`` takes over at its start time (mission times, s).

    ``plans[0]`` is the first plan (usually from step 0); every later one is a remainder with a later
    ``start_time_s``; a time ``t`` is flown by the last plan with ``start_time_s <= t``. The past is
    never re-smoothed: before its switch time a plan's curve is not used.
    """
    times_s = np.asarray(times_s, dtype=np.float64)
    starts = np.array([p.start_time_s for p in plans])
    if plans and (np.diff(starts) <= 0).any():
        raise ScenarioError(f"plans must take over at increasing times, got start times {starts.tolist()} s")
    owner = np.searchsorted(starts, times_s + TOLERANCE * max(1.0, float(starts[-1])), side="right") - 1
    if (owner < 0).any():
        raise ScenarioError(f"time {times_s[owner < 0][0]:g} s is before the first plan's start {starts[0]:g} s")
    xy = np.empty((times_s.size, 2))
    velocity = np.empty((times_s.size, 2))
    for k in np.unique(owner):
        sel = owner == k
        part = plans[k].trajectory(np.maximum(times_s[sel], starts[k]))
        xy[sel], velocity[sel] = part.xy_m, part.velocity_mps
    return Trajectory(times_s=times_s, xy_m=xy, velocity_mps=velocity)
