"""The closed loop of a flight on schedule: where the vehicle is against where the plan says, and
the speed that absorbs the difference (pure numpy; the flight sends it, :mod:`.flight`).

Along-track progress: the planned path is a polyline of samples (mission clock ``t_k``, map
position ``p_k``) with arc length ``s_k``. The vehicle's position is projected onto that polyline
near where it should be, giving its progress ``s_v`` and the plan time ``tau`` at which the plan
was there. Then

- schedule error, s: ``late_s = t - tau`` (> 0: behind the plan);
- along-track error, m: ``behind_m = s(t) - s_v``;
- position error, m: ``|p(t) - p_vehicle|`` (what the flight's figures report);
- commanded ground speed: ``v = v_plan(t + lead_s) + behind_m / catch_up_s``, clamped to
  ``[min_speed, max_speed]`` (the mission's v_max and the vehicle's limit);
- predicted arrival at L_f, s: T while the rest of the path fits in the time left at
  ``max_speed``, else ``t + (s_total - s_v) / max_speed``; the deadline is at risk when that is
  after T (+ the tolerance).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core import Trajectory

#: Defaults of the loop: look-ahead of the planned speed, s; time to absorb an along-track error, s;
#: how far (s of plan time) around the expected point the projection searches.
DEFAULT_LEAD_S = 2.0
DEFAULT_CATCH_UP_S = 6.0
DEFAULT_WINDOW_S = 40.0
#: The slowest speed the loop commands, m/s (ArduCopter accepts speed changes down to 0.01 m/s).
DEFAULT_MIN_SPEED_MPS = 0.05


@dataclass(frozen=True)
class Progress:
    """The vehicle against the plan at one time.

    :param t_s: mission clock, s.
    :param tau_s: plan time at the vehicle's progress, s.
    :param late_s: ``t - tau``, s (> 0 behind schedule).
    :param behind_m: along-track distance behind the plan, m (< 0 ahead).
    :param error_m: distance to the planned position at ``t``, m.
    :param cross_m: distance from the planned path, m.
    :param speed_cmd_mps: the ground speed to command, m/s.
    :param speed_raw_mps: the same before clamping, m/s (<= 0: the vehicle should wait).
    :param predicted_arrival_s: predicted time at L_f, s (mission clock).
    :param deadline_at_risk: even at ``max_speed`` the vehicle arrives after T (+ the tolerance).
    :param planned_xy_m: where the plan puts the vehicle at ``t_s``, m, map frame.
    :param planned_heading_rad: the plan's direction of travel there, rad, ENU (0 = east).
    """

    t_s: float
    tau_s: float
    late_s: float
    behind_m: float
    error_m: float
    cross_m: float
    speed_cmd_mps: float
    speed_raw_mps: float
    predicted_arrival_s: float
    deadline_at_risk: bool
    planned_xy_m: tuple[float, float] = (math.nan, math.nan)
    planned_heading_rad: float = 0.0


def splice(earlier: Trajectory, later: Trajectory) -> Trajectory:
    """``earlier`` before ``later`` starts, then ``later``: the reference of a flight whose rest was
    replanned (mission clock, map frame)."""
    keep = np.asarray(earlier.times_s) < later.times_s[0]
    return Trajectory(times_s=np.concatenate([earlier.times_s[keep], later.times_s]),
                      xy_m=np.vstack([earlier.xy_m[keep], later.xy_m]),
                      velocity_mps=np.vstack([earlier.velocity_mps[keep], later.velocity_mps]))


class ScheduleTracker:
    """Compares vehicle positions with a timed plan and gives the speed to command (see the module).

    :param reference: the timed plan, mission clock 0..T, map frame (samples every <= 1 s).
    :param max_speed_mps: the highest speed to command, m/s (mission v_max and vehicle limit).
    :param min_speed_mps: the lowest, m/s.
    :param lead_s: look-ahead of the planned speed, s.
    :param catch_up_s: an along-track error of d metres adds d / catch_up_s m/s.
    :param arrival_tolerance_s: lateness at T that still counts as on time, s.
    :param start_tau_s: plan time of the vehicle's progress so far (a tracker taking over in flight).
    :param cruise_lead_s: for a reference that already times the vehicle's own speed changes
        (:func:`~.corners.vehicle_timed`): command the highest planned speed of the next
        ``cruise_lead_s`` s instead of the speed ``lead_s`` ahead, and let the autopilot change speed
        at its own jerk and acceleration (a command that ramps with the plan lags it by seconds).
    """

    def __init__(self, reference: Trajectory, max_speed_mps: float, min_speed_mps: float = DEFAULT_MIN_SPEED_MPS,
                 lead_s: float = DEFAULT_LEAD_S, catch_up_s: float = DEFAULT_CATCH_UP_S,
                 window_s: float = DEFAULT_WINDOW_S, arrival_tolerance_s: float = 0.0,
                 start_tau_s: float | None = None, cruise_lead_s: float | None = None) -> None:
        if not (max_speed_mps > min_speed_mps > 0):
            raise ValueError(f"need max_speed > min_speed > 0 m/s, got {max_speed_mps!r}, {min_speed_mps!r}")
        if not (catch_up_s > 0 and lead_s >= 0 and window_s > 0):
            raise ValueError("catch_up_s and window_s must be > 0 s, lead_s >= 0 s")
        self.t = np.asarray(reference.times_s, dtype=np.float64)
        self.xy = np.asarray(reference.xy_m, dtype=np.float64)
        seg = np.hypot(*np.diff(self.xy, axis=0).T)
        self.s = np.concatenate([[0.0], np.cumsum(seg)])
        self.total_m = float(self.s[-1])
        self.duration_s = float(self.t[-1])
        # Past T the plan goes on at its final speed (over its last second): the mission's run-out
        # passes L_f at speed.
        self.end_speed_mps = self.total_m - float(np.interp(self.duration_s - 1.0, self.t, self.s))
        self.max_speed, self.min_speed = float(max_speed_mps), float(min_speed_mps)
        self.lead_s, self.catch_up_s, self.window_s = float(lead_s), float(catch_up_s), float(window_s)
        self.arrival_tolerance_s = float(arrival_tolerance_s)
        self._tau = float(self.t[0]) if start_tau_s is None else float(start_tau_s)
        self.cruise_lead_s = None if cruise_lead_s is None else float(cruise_lead_s)

    def planned_xy(self, t_s: float) -> np.ndarray:
        """(2,) planned position at mission time ``t_s``, m (held at the ends)."""
        return np.array([np.interp(t_s, self.t, self.xy[:, 0]), np.interp(t_s, self.t, self.xy[:, 1])])

    def planned_s(self, t_s: float) -> float:
        """Planned along-track distance at ``t_s``, m (past T: on at the final speed)."""
        if t_s > self.duration_s:
            return self.total_m + self.end_speed_mps * (t_s - self.duration_s)
        return float(np.interp(t_s, self.t, self.s))

    def planned_speed(self, t_s: float, span_s: float = 1.0) -> float:
        """Mean planned speed over ``[t_s, t_s + span_s]``, m/s."""
        return (self.planned_s(t_s + span_s) - self.planned_s(t_s)) / span_s

    def planned_speed_max(self, t0_s: float, t1_s: float) -> float:
        """Highest mean planned speed over 0.5 s windows in ``[t0_s, t1_s]``, m/s."""
        ts = np.arange(t0_s, max(t0_s, t1_s) + 0.25, 0.5)
        s = np.interp(np.append(ts, ts[-1] + 0.5), self.t, self.s)
        return float(np.max(np.diff(s)) / 0.5)

    def project(self, xy_m: np.ndarray, t_s: float) -> tuple[float, float, float]:
        """(s_v, tau, cross distance) of the vehicle at ``xy_m``: the nearest point of the planned
        polyline within the search window around the last progress (monotone: never backwards)."""
        lo_t = max(self.t[0], min(self._tau, t_s) - 2.0)
        hi_t = max(self._tau, t_s) + self.window_s
        lo = max(0, int(np.searchsorted(self.t, lo_t)) - 1)
        hi = min(self.t.size - 1, int(np.searchsorted(self.t, hi_t)) + 1)
        a, b = self.xy[lo:hi], self.xy[lo + 1:hi + 1]
        if a.shape[0] == 0:
            return self.total_m, self.duration_s, float(np.hypot(*(xy_m - self.xy[-1])))
        d = b - a
        L2 = np.einsum("ij,ij->i", d, d)
        u = np.where(L2 > 0, np.einsum("ij,ij->i", np.asarray(xy_m) - a, d) / np.where(L2 > 0, L2, 1.0), 0.0)
        u = np.clip(u, 0.0, 1.0)
        foot = a + u[:, None] * d
        dist = np.hypot(*(foot - xy_m).T)
        # Among equally near points (a hover, a crossing) take the one nearest in time to t.
        k = int(np.argmin(dist + 1e-3 * np.abs(self.t[lo:hi] - t_s)))
        s_v = float(self.s[lo + k] + u[k] * (self.s[lo + k + 1] - self.s[lo + k]))
        # Plan time at that progress: where the plan's arc length first equals s_v after lo_t, in the segment.
        tau = float(self.t[lo + k] + u[k] * (self.t[lo + k + 1] - self.t[lo + k]))
        return s_v, tau, float(dist[k])

    def update(self, t_s: float, xy_m: np.ndarray) -> Progress:
        """The vehicle at ``xy_m`` (map, m) at mission time ``t_s`` against the plan, and the speed to command."""
        xy_m = np.asarray(xy_m, dtype=np.float64)
        s_v, tau, cross = self.project(xy_m, t_s)
        if s_v >= self.planned_s(self._tau) - 1e-9:
            self._tau = max(self._tau, tau)
        behind = self.planned_s(t_s) - s_v
        if self.cruise_lead_s is None:
            v_plan = self.planned_speed(min(t_s, self.duration_s) + self.lead_s)
        elif t_s < self.duration_s:
            v_plan = self.planned_speed_max(t_s, t_s + self.cruise_lead_s)
        else:
            v_plan = self.end_speed_mps
        raw = v_plan + behind / self.catch_up_s
        cmd = min(self.max_speed, max(self.min_speed, raw))
        remaining = self.total_m - s_v
        t_left = self.duration_s - t_s
        # On time if the rest fits at max_speed; else the earliest arrival flying it at max_speed.
        arrival = self.duration_s if remaining <= self.max_speed * max(t_left, 0.0) else t_s + remaining / self.max_speed
        at_risk = arrival > self.duration_s + self.arrival_tolerance_s + 1e-9 and remaining > 1.0
        here = self.planned_xy(t_s)
        ahead = self.planned_xy(t_s + 1.0) - here
        heading = float(math.atan2(ahead[1], ahead[0])) if np.hypot(*ahead) > 1e-6 else 0.0
        error = float(np.hypot(*(here - xy_m)))
        return Progress(t_s=t_s, tau_s=tau, late_s=t_s - tau, behind_m=behind, error_m=error, cross_m=cross,
                        speed_cmd_mps=cmd, speed_raw_mps=raw, predicted_arrival_s=arrival, deadline_at_risk=at_risk,
                        planned_xy_m=(float(here[0]), float(here[1])), planned_heading_rad=heading)
