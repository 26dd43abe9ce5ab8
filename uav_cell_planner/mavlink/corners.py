"""How ArduCopter turns the corners of straight waypoint legs, and the raw DP path timed to it (pure numpy).

The raw DP path turns 45 or 90 degrees at once at 12.5-17.7 m/s; no vehicle can. ArduCopter
(AC_WPNav with S-curves) flies each straight leg as a jerk-limited S-curve towards a stop at its
waypoint and starts the next leg while this one finishes, once the point half-way through this
leg's remaining time is within the waypoint radius R of the corner. Until then the vehicle slows
as a stopping S-curve does: it is at the *blend speed* ``v_b`` (:func:`blend_speed_mps`) when the
blend starts, then the two legs' speeds add. Measured on the shared SITL (WPNAV_ACCEL 2.5 m/s²,
WPNAV_JERK 1 m/s³, WPNAV_RADIUS 2 m, so ``v_b`` = 8.3 m/s): 5.6-5.8 m/s in 45-degree corners and
2.7-3.0 m/s in 90-degree ones, passing 0.9-1.7 m from the corner. The model:

    v_corner(θ) = v_b · max(0, 1 − θ / 140°)      (θ: the turn angle; a stop beyond 140°)

and between corners the vehicle changes speed as fast as its jerk and acceleration allow
(:func:`traverse`).

:func:`vehicle_timed` uses it to time the raw path as the vehicle can fly it: each run of legs
between two hovers is flown at :data:`SPEED_MARGIN` of the run's top planned speed (at most the
vehicle's: the closed loop flies the plan's slower legs faster when behind, and keeps a margin to
catch up with), slowed for its corners, and leaves its hover early by what the corners cost, so
that it still ends where and when the plan ends it (the next hover, or L_f at T). Time a hover
cannot give is lost; the predicted arrival says how much.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core import Trajectory
from .limits import VehicleLimits

#: Turn angle at and beyond which ArduCopter stops at the corner, degrees (fit to SITL, see above).
STOP_TURN_DEG = 140.0
#: Direction changes below this are straight on (collinear legs are one leg), degrees.
STRAIGHT_DEG = 1.0
#: Legs slower than this are hovers, m/s.
HOVER_SPEED_MPS = 0.05
#: Distance step of :func:`traverse`, m.
STEP_M = 0.5
#: The timed path flies at this fraction of the vehicle's speed cap, so that the closed loop keeps
#: some speed to catch up with (measured on SITL: starting from a hover, the vehicle falls about
#: 3 s behind a path timed at the full cap, and then cannot catch up on the straights).
SPEED_MARGIN = 0.93
#: Sample period of the timed path, s.
SAMPLE_PERIOD_S = 0.5


def blend_speed_mps(limits: VehicleLimits) -> float:
    """Speed, m/s, at which a stopping S-curve (jerk J, acceleration A) is when the point half-way
    through its remaining time is R from its end: ``d(τ/2) = R``, ``v_b = v(τ)``."""
    a, j, r = limits.accel_mps2, limits.jerk_mps3, limits.wp_radius_m
    tj = a / j

    def dist(tau: float) -> float:  # distance a stopping S-curve covers in its last tau seconds, m
        if tau <= tj:
            return j * tau ** 3 / 6.0
        return j * tj ** 3 / 6.0 + 0.5 * j * tj ** 2 * (tau - tj) + 0.5 * a * (tau - tj) ** 2

    lo, hi = 0.0, 1.0
    while dist(hi) < r:
        hi *= 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if dist(mid) < r else (lo, mid)
    tau = 2.0 * hi
    return j * tau ** 2 / 2.0 if tau <= tj else 0.5 * j * tj ** 2 + a * (tau - tj)


def corner_speed_mps(turn_deg: float, limits: VehicleLimits) -> float:
    """The speed, m/s, through a corner that turns ``turn_deg`` degrees (module docstring)."""
    return blend_speed_mps(limits) * max(0.0, 1.0 - float(turn_deg) / STOP_TURN_DEG)


@dataclass(frozen=True)
class Corner:
    """A corner of a polyline: ``s_m`` along it, m; ``turn_deg``; ``xy_m`` map frame."""

    s_m: float
    turn_deg: float
    xy_m: tuple[float, float]


def polyline_corners(xy: np.ndarray) -> list[Corner]:
    """The corners of the polyline ``xy`` ((P, 2), m), zero-length pieces skipped."""
    xy = np.asarray(xy, dtype=np.float64)
    step = np.diff(xy, axis=0)
    length = np.hypot(*step.T)
    s = np.concatenate([[0.0], np.cumsum(length)])
    corners: list[Corner] = []
    prev: np.ndarray | None = None
    for i in np.flatnonzero(length > 1e-9):
        u = step[i] / length[i]
        if prev is not None:
            turn = math.degrees(math.acos(max(-1.0, min(1.0, float(prev @ u)))))
            if turn >= STRAIGHT_DEG:
                corners.append(Corner(float(s[i]), turn, (float(xy[i, 0]), float(xy[i, 1]))))
        prev = u
    return corners


def _change_curve(v_from: float, d_m: np.ndarray, limits: VehicleLimits) -> np.ndarray:
    """The speed, m/s, ``d_m`` metres into a full-effort speed-up from ``v_from`` at zero
    acceleration (jerk J up to acceleration A, then A). Read backwards, it is how fast the vehicle
    may be ``d_m`` metres before a point it must pass at ``v_from`` (a braking that ends at zero
    deceleration there)."""
    a, j = limits.accel_mps2, limits.jerk_mps3
    tj = a / j
    t = np.linspace(0.0, 120.0, 4801)
    ramp = t <= tj
    v_j, x_j = v_from + 0.5 * j * tj ** 2, v_from * tj + j * tj ** 3 / 6.0
    v = np.where(ramp, v_from + 0.5 * j * t ** 2, v_j + a * (t - tj))
    x = np.where(ramp, v_from * t + j * t ** 3 / 6.0, x_j + v_j * (t - tj) + 0.5 * a * (t - tj) ** 2)
    return np.interp(d_m, x, v)


def traverse(length_m: float, cap_s_m: np.ndarray, cap_mps: np.ndarray, corners: list[tuple[float, float]],
             v_start_mps: float, v_end_mps: float, limits: VehicleLimits) -> tuple[np.ndarray, np.ndarray]:
    """The fastest flight of a path of ``length_m`` m, from ``v_start_mps`` to ``v_end_mps``.

    The speed at each point is the least of the cap there, of how fast the vehicle can be after
    each speed limit behind it and of how fast it may be before each one ahead (jerk-limited
    changes, :func:`_change_curve`). Where a speed-up meets a braking, the model
    reverses the acceleration at once (ArduCopter's blend of two legs does much the same).

    :param cap_s_m, cap_mps: the speed cap from ``cap_s_m[k]`` on is ``cap_mps[k]`` (ascending s).
    :param corners: ``(s_m, speed_mps)`` speed limits at points along the path.
    :returns: (times from 0, s; distance along the path, m), every :data:`STEP_M` m.
    """
    n = max(2, int(math.ceil(length_m / STEP_M)) + 1)
    s = np.linspace(0.0, length_m, n)
    cap = np.asarray(cap_mps, dtype=np.float64)[np.searchsorted(cap_s_m, s, side="right") - 1]
    points = [(0.0, float(v_start_mps)), *corners, (float(length_m), float(v_end_mps))]
    # A lower cap ahead is a limit at its start; one behind, at its end.
    points += [(float(s0), float(min(c0, c1))) for s0, c0, c1 in zip(cap_s_m[1:], cap_mps[:-1], cap_mps[1:])]
    v = cap.copy()
    for s_k, v_k in points:
        after, before = s >= s_k, s <= s_k
        v[after] = np.minimum(v[after], _change_curve(v_k, s[after] - s_k, limits))
        v[before] = np.minimum(v[before], _change_curve(v_k, s_k - s[before], limits))
    v_mid = 0.5 * (v[1:] + v[:-1])
    dt = np.diff(s) / np.maximum(v_mid, 1e-3)
    return np.concatenate([[0.0], np.cumsum(dt)]), s


@dataclass(frozen=True)
class VehicleTiming:
    """The raw path as the vehicle flies it: ``trajectory`` (mission clock, map frame, every
    :data:`SAMPLE_PERIOD_S`), its predicted ``arrival_s`` at L_f, the ``corners`` it turns
    ((turn deg, speed m/s) each), the time the corners cost beyond the plan, ``corner_loss_s``, and
    the ``hovers`` between the runs as ``(x m, y m, from s, to s)``: shorter than the plan's."""

    trajectory: Trajectory
    arrival_s: float
    corners: tuple[tuple[float, float], ...]
    corner_loss_s: float
    hovers: tuple[tuple[float, float, float, float], ...] = ()


def _runs(moving: np.ndarray) -> list[tuple[int, int]]:
    """The legs ``[i, j)`` of each run of consecutive moving legs."""
    edges = np.diff(np.concatenate([[0], moving.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def vehicle_timed(reference: Trajectory, limits: VehicleLimits) -> VehicleTiming:
    """Time the straight-leg path ``reference`` (the raw DP legs, mission clock 0..T) as the vehicle
    flies it (module docstring): each run of legs between hovers at :data:`SPEED_MARGIN` of its top
    planned speed (at most the vehicle's), slowed for its corners, from L_s at speed or from rest,
    to a hover at rest or through L_f at speed; it leaves its hover early by what it needs beyond
    the plan, so that it ends where and when the plan ends it, or as soon after as it can."""
    times = np.asarray(reference.times_s, dtype=np.float64)
    xy = np.asarray(reference.xy_m, dtype=np.float64)
    step = np.hypot(*np.diff(xy, axis=0).T)
    speed = step / np.diff(times)
    moving = speed >= HOVER_SPEED_MPS
    out_t: list[np.ndarray] = []
    out_xy: list[np.ndarray] = []
    free_from = float(times[0])  # the earliest the next run may start (the end of the previous one)
    corner_list: list[tuple[float, float]] = []
    hovers: list[tuple[float, float, float, float]] = []
    loss = 0.0
    arrival = float(times[-1])
    for i, j in _runs(moving):
        pts = xy[i:j + 1]
        s_pts = np.concatenate([[0.0], np.cumsum(step[i:j])])
        cap = SPEED_MARGIN * min(float(speed[i:j].max()), limits.speed_mps)
        turns = [(c.s_m, c.turn_deg, min(corner_speed_mps(c.turn_deg, limits), cap)) for c in polyline_corners(pts)]
        corner_list += [(turn, v) for _, turn, v in turns]
        first, last = i == 0, j == moving.size
        v0 = cap if first else 0.0   # from L_s at speed (the run-up), else from a hover
        v1 = cap if last else 0.0    # through L_f at speed (the run-out), else to a hover
        t_run, s_run = traverse(float(s_pts[-1]), np.array([0.0]), np.array([cap]),
                                [(s_c, v) for s_c, _, v in turns], v0, v1, limits)
        duration = float(t_run[-1])
        loss += max(0.0, duration - float(times[j] - times[i]))
        start = float(times[i]) if first else max(free_from, float(times[j]) - duration)
        if out_t:  # the hover before this run: from where the previous run ended until it leaves
            hovers.append((float(xy[i, 0]), float(xy[i, 1]), free_from, start))
        free_from = start + duration
        if last:
            arrival = free_from
        out_t.append(start + t_run)
        out_xy.append(np.column_stack([np.interp(s_run, s_pts, pts[:, 0]), np.interp(s_run, s_pts, pts[:, 1])]))
    # Hovers between the runs: the samples of the runs joined; where nothing moves, the last point.
    t_all = np.concatenate(out_t) if out_t else times
    xy_all = np.vstack(out_xy) if out_xy else xy
    end = max(float(times[-1]), float(t_all[-1]))
    grid = np.arange(float(times[0]), end + 1e-9, SAMPLE_PERIOD_S)
    if grid[-1] < end:
        grid = np.append(grid, end)
    order = np.argsort(t_all, kind="stable")
    t_all, xy_all = t_all[order], xy_all[order]
    # Before the first run starts: where the path starts; between runs: where the previous ended.
    t_all = np.concatenate([[float(times[0]) - 1.0], t_all])
    xy_all = np.vstack([xy[:1], xy_all])
    sampled = np.column_stack([np.interp(grid, t_all, xy_all[:, 0]), np.interp(grid, t_all, xy_all[:, 1])])
    velocity = np.gradient(sampled, grid, axis=0) if grid.size > 1 else np.zeros_like(sampled)
    return VehicleTiming(trajectory=Trajectory(times_s=grid, xy_m=sampled, velocity_mps=velocity),
                         arrival_s=arrival, corners=tuple(corner_list), corner_loss_s=loss, hovers=tuple(hovers))
