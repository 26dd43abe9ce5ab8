"""Timed trajectories of the UAV: positions and velocities against mission time."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .bezier import bezier_position, bezier_velocity


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A sampled trajectory in the map frame.

    :param times_s: (S,) strictly increasing mission time, s since mission start.
    :param xy_m: (S, 2) position, m.
    :param velocity_mps: (S, 2) velocity, m/s (for a waypoint path: of the leg that starts there).
    """

    times_s: np.ndarray
    xy_m: np.ndarray
    velocity_mps: np.ndarray

    def headings_rad(self) -> np.ndarray:
        """(S,) heading of travel, rad, ENU (0 = east, counter-clockwise); held while hovering."""
        speed = np.hypot(self.velocity_mps[:, 0], self.velocity_mps[:, 1])
        raw = np.arctan2(self.velocity_mps[:, 1], self.velocity_mps[:, 0])
        moving = np.flatnonzero(speed > 1e-9)
        if moving.size == 0:
            return np.zeros(speed.shape)
        # Each sample takes the heading of the last moving sample at or before it (the first before any move).
        last = np.maximum.accumulate(np.where(speed > 1e-9, np.arange(speed.size), -1))
        last[last < 0] = moving[0]
        headings: np.ndarray = raw[last]
        return headings


def mission_stamps_ns(mission_start_ns: int, times_s: np.ndarray) -> np.ndarray:
    """(S,) int64 absolute stamps, ns, of mission times ``times_s`` (s): ``start + round(t * 1e9)``.

    The one rule for the time stamps of published and recorded paths (ties round half to even).
    """
    return int(mission_start_ns) + np.rint(np.asarray(times_s, dtype=np.float64) * 1e9).astype(np.int64)


def sample_times(duration_s: float, period_s: float) -> np.ndarray:
    """``0, period, 2 period, ...`` up to and always including ``duration_s``, s."""
    if not (period_s > 0 and math.isfinite(period_s)):
        raise ValueError(f"sampling period must be > 0 s, got {period_s!r}")
    count = int(math.floor(duration_s / period_s + 1e-9))
    times = np.arange(count + 1) * period_s
    if duration_s - times[-1] > 1e-9 * max(1.0, duration_s):
        times = np.append(times, duration_s)
    else:
        times[-1] = duration_s
    return times


def waypoint_trajectory(waypoints_xy: np.ndarray, delta_s: float) -> Trajectory:
    """The DP path as flown: waypoint i at ``i * delta``, straight legs at constant speed."""
    waypoints_xy = np.asarray(waypoints_xy, dtype=np.float64)
    legs = np.diff(waypoints_xy, axis=0) / delta_s
    velocity = np.vstack([legs, legs[-1:] if legs.size else np.zeros((1, 2))])
    times = np.arange(waypoints_xy.shape[0]) * delta_s
    return Trajectory(times_s=times, xy_m=waypoints_xy, velocity_mps=velocity)


def bezier_trajectory(waypoints_xy: np.ndarray, duration_s: float, times_s: np.ndarray) -> Trajectory:
    """The Bezier-smoothed path (control points = waypoints) sampled at ``times_s`` in [0, T]."""
    t_hat = np.asarray(times_s, dtype=np.float64) / duration_s
    return Trajectory(
        times_s=np.asarray(times_s, dtype=np.float64),
        xy_m=bezier_position(waypoints_xy, t_hat),
        velocity_mps=bezier_velocity(waypoints_xy, t_hat, duration_s),
    )
