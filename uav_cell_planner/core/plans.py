"""Plans as values: a whole mission (:class:`Plan`) or its rest from a switch step (:class:`RemainderPlan`),
and the trajectories they fly (smoothed or straight legs).

All positions are map-frame metres (x east, y north), velocities m/s in the same frame, times seconds
of mission time (0 at the start, T at the goal): a remainder plan's times are mission times too.
Made by :class:`~.planner.Planner`; chains of them are joined by :func:`~.joining.joined_trajectory`.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from .bezier import bernstein_basis, bezier_position, bezier_velocity
from .constants import TOLERANCE
from .errors import ScenarioError
from .mission import Mission
from .trajectory import Trajectory, bezier_trajectory, waypoint_trajectory

#: Smoothing choices: the paper's global Bezier curve, or the raw DP legs.
SMOOTHING = ("bezier", "none")


@dataclass(frozen=True, eq=False)
class Plan:
    """A planned mission.

    :param objective: ``pf``, ``sum_rate`` or ``p5``.
    :param cells: (N+1, 2) grid cells ``(ix, iy)`` of the waypoints.
    :param waypoints_xy: (N+1, 2) DP waypoints s_0..s_N, m, map frame; s_i is reached at ``i * delta``.
    :param objective_value: J of the returned path, ``sum_i C(s_i)``, recomputed along it.
    :param optimal_value: the DP's optimal value (equal to ``objective_value`` up to rounding).
    :param smoothing: ``bezier`` or ``none``.
    :param plan_seconds: wall time of reward table + DP + smoothing, s.
    :param period_steps: steps per UE-position snapshot of the rewards planned with: r > 1 for a moving
        layout planned on the approximate schedule of :class:`~.schedule.RewardSchedule`, else 1 (exact
        rewards: a static layout, given rewards, or a snapshot per step).
    :param cell_stride: grid cells between the knots of that schedule (1: every cell; the same rule).
    """

    mission: Mission
    objective: str
    cells: np.ndarray
    waypoints_xy: np.ndarray
    objective_value: float
    optimal_value: float
    smoothing: str
    plan_seconds: float
    #: The flown trajectory sampled at ``i * delta`` (computed while planning; see :meth:`trajectory`).
    flown_at_steps: Trajectory
    period_steps: int = field(default=1, kw_only=True)
    cell_stride: int = field(default=1, kw_only=True)

    def waypoint_trajectory(self) -> Trajectory:
        """The raw DP path: waypoint i at ``i * delta``."""
        return waypoint_trajectory(self.waypoints_xy, self.mission.delta)

    def trajectory(self, times_s: np.ndarray | None = None) -> Trajectory:
        """The flown trajectory (smoothed or raw) at ``times_s`` (default ``i * delta``)."""
        if times_s is None:
            return self.flown_at_steps
        return flown_trajectory(self.waypoints_xy, self.mission, self.smoothing, times_s)

    @property
    def first_step(self) -> int:
        """Index i of the first waypoint (0 for a whole mission; the switch step of a remainder)."""
        return 0

    @property
    def start_time_s(self) -> float:
        """Mission time of the first waypoint, s: ``first_step * delta``."""
        return self.first_step * self.mission.delta

    @property
    def step_times_s(self) -> np.ndarray:
        """(n+1,) mission times of the waypoints, s: ``(first_step + k) * delta``."""
        return (self.first_step + np.arange(self.cells.shape[0])) * self.mission.delta

    def cell_at(self, step: int) -> tuple[int, int]:
        """``(ix, iy)`` of the waypoint of (absolute) step ``step``; :class:`ScenarioError` outside the plan."""
        k = int(step) - self.first_step
        if not 0 <= k < self.cells.shape[0]:
            raise ScenarioError(f"step {step} is outside this plan's steps {self.first_step}..{self.mission.n_steps}")
        return int(self.cells[k, 0]), int(self.cells[k, 1])

    def state_at(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """``(position (2,) m, velocity (2,) m/s)`` of the flown trajectory at mission time ``t_s``.

        At a step time the sample computed while planning is returned (the same numbers, no recomputation).
        """
        at_steps = self.flown_at_steps
        k = int(round(float(t_s) / self.mission.delta)) - self.first_step
        if 0 <= k < at_steps.times_s.shape[0] and at_steps.times_s[k] == t_s:
            return at_steps.xy_m[k].copy(), at_steps.velocity_mps[k].copy()
        flown = self.trajectory(np.array([float(t_s)]))
        return flown.xy_m[0].copy(), flown.velocity_mps[0].copy()


def flown_trajectory(waypoints_xy: np.ndarray, mission: Mission, smoothing: str, times_s: np.ndarray) -> Trajectory:
    """The trajectory flown through ``waypoints_xy``: the Bezier curve, or the straight legs for ``none``."""
    times_s = np.asarray(times_s, dtype=np.float64)
    if smoothing == "bezier":
        return bezier_trajectory(waypoints_xy, mission.duration, times_s)
    return interpolate_waypoints(waypoint_trajectory(waypoints_xy, mission.delta), times_s)


def interpolate_waypoints(path: Trajectory, times_s: np.ndarray) -> Trajectory:
    """Positions along straight constant-speed legs of ``path`` at ``times_s``."""
    xy = np.column_stack([np.interp(times_s, path.times_s, path.xy_m[:, k]) for k in (0, 1)])
    leg = np.clip(np.searchsorted(path.times_s, times_s, side="right") - 1, 0, len(path.times_s) - 1)
    return Trajectory(times_s=times_s, xy_m=xy, velocity_mps=path.velocity_mps[leg])


@dataclass(frozen=True, eq=False)
class RemainderPlan(Plan):
    """The rest of a mission, from the committed step ``from_step`` = i to the goal at T.

    Every time is mission time. ``cells``/``waypoints_xy`` are s_i..s_N (s_i the committed cell, s_N
    = L_f), waypoint k reached at ``(i + k) * delta``; ``objective_value`` is ``sum_{j=i}^{N} C_j(s_j)``.
    The flown trajectory starts from the vehicle's state at ``t_i = i * delta`` (doc/model.md,
    "Replanning the remainder"): for ``bezier`` the curve of the control points ``control_xy``, for
    ``none`` the straight legs through the waypoints.

    :param from_step: i, the switch step; the plan covers ``[t_i, T]``.
    :param start_xy: (2,) vehicle position at ``t_i``, m.
    :param start_velocity_mps: (2,) vehicle velocity at ``t_i``, m/s (used by ``bezier`` only).
    :param control_xy: (n+1, 2) control points Q_0..Q_n of the remainder's Bezier curve, m; None for ``none``.
    """

    from_step: int
    start_xy: np.ndarray
    start_velocity_mps: np.ndarray
    control_xy: np.ndarray | None

    @property
    def first_step(self) -> int:
        return self.from_step

    def waypoint_trajectory(self) -> Trajectory:
        """The raw DP path of the remainder: waypoint k at ``(i + k) * delta``."""
        path = waypoint_trajectory(self.waypoints_xy, self.mission.delta)
        return Trajectory(times_s=self.step_times_s, xy_m=path.xy_m, velocity_mps=path.velocity_mps)

    def trajectory(self, times_s: np.ndarray | None = None) -> Trajectory:
        """The flown remainder at mission times ``times_s`` in ``[t_i, T]`` (default: its step times).

        :raises ScenarioError: a time outside ``[t_i, T]`` (earlier times belong to the previous plan:
            :func:`~.joining.joined_trajectory`).
        """
        if times_s is None:
            return self.flown_at_steps
        return remainder_trajectory(self, np.asarray(times_s, dtype=np.float64))

    def max_speed_bound_mps(self) -> float:
        """Upper bound of the flown speed, m/s: the longest control-polygon leg over its time share.

        For ``bezier``, ``|db/dt| <= (n / (T - t_i)) max_k |Q_{k+1} - Q_k|`` (the derivative is a convex
        combination of the legs); for ``none`` the fastest leg. :meth:`~.planner.Planner.plan_remainder` refuses a
        remainder whose bound exceeds ``v_max``.
        """
        points = self.control_xy if self.control_xy is not None else self.waypoints_xy
        if points.shape[0] < 2:
            return 0.0
        legs = np.hypot(*np.diff(points, axis=0).T)
        span = self.mission.duration - self.start_time_s if self.control_xy is not None else \
            self.mission.delta * (points.shape[0] - 1)
        return float(legs.max() * (points.shape[0] - 1) / span)


def remainder_trajectory(plan: RemainderPlan, times_s: np.ndarray) -> Trajectory:
    """The flown trajectory of a remainder plan at mission times ``times_s`` (s) in ``[t_i, T]``.

    ``bezier``: ``b(u) = sum_k Q_k B_{k,n}(u)``, ``u = (t - t_i) / (T - t_i)``, velocity
    ``db/dt = (n / (T - t_i)) sum_k (Q_{k+1} - Q_k) B_{k,n-1}(u)``; ``none``: straight legs, waypoint
    k at ``(i + k) delta``.
    """
    t_i, t_end = plan.start_time_s, plan.mission.duration
    slack = TOLERANCE * max(1.0, t_end)
    if times_s.size and (times_s.min() < t_i - slack or times_s.max() > t_end + slack):
        raise ScenarioError(
            f"a remainder from step {plan.from_step} covers mission times [{t_i:g}, {t_end:g}] s, "
            f"got times in [{times_s.min():g}, {times_s.max():g}] s (earlier ones are the previous plan's)"
        )
    if plan.control_xy is None:
        return interpolate_waypoints(plan.waypoint_trajectory(), times_s)
    span = t_end - t_i
    u = (times_s - t_i) / span
    degree = plan.control_xy.shape[0] - 1
    if times_s.shape == (degree + 1,) and np.array_equal(times_s, plan.step_times_s):
        position_basis, velocity_basis = _step_bases(degree, tuple(u.tolist()))
        return Trajectory(
            times_s=times_s,
            xy_m=position_basis @ plan.control_xy,
            velocity_mps=(degree / span) * (velocity_basis @ np.diff(plan.control_xy, axis=0)),
        )
    return Trajectory(
        times_s=times_s,
        xy_m=bezier_position(plan.control_xy, u),
        velocity_mps=bezier_velocity(plan.control_xy, u, span),
    )


@functools.lru_cache(maxsize=64)
def _step_bases(degree: int, u: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Bernstein bases of degree n and n-1 at ``u`` (the step times of a remainder), cached: the same numbers
    as :func:`bezier_position` / :func:`bezier_velocity` compute, without recomputing them per replan."""
    t_hat = np.array(u)
    position = bernstein_basis(degree, t_hat)
    velocity = bernstein_basis(degree - 1, t_hat) if degree > 0 else np.zeros((t_hat.size, 0))
    position.setflags(write=False)
    velocity.setflags(write=False)
    return position, velocity
