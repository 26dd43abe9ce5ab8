"""UE and MBS positions (and UE velocities), their validation, the UE motion model, and seeded random layouts.

Motion model (doc/model.md, "Moving UEs"): each UE moves at its constant velocity and is
reflected specularly at the edges of the mission area (x and y independently, like a
billiard ball); MBSs never move. A layout without velocities, or with all of them zero,
is static and follows today's code path exactly.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ScenarioError
from .constants import TOLERANCE
from .mission import Mission


@dataclass(frozen=True, eq=False)
class Layout:
    """Positions of the network, map frame, metres.

    :param mbs_xy: ``(M, 2)`` macro base station positions, in transmitter order.
    :param ue_xy: ``(K, 2)`` user equipment positions at mission time ``time_s``.
    :param ue_velocity: ``(K, 2)`` UE velocities, m/s, map frame (x east, y north), or None: static UEs.
    :param time_s: mission time at which ``ue_xy`` holds, s since the mission start (only moving UEs use it).
    """

    mbs_xy: np.ndarray
    ue_xy: np.ndarray
    ue_velocity: np.ndarray | None = None
    time_s: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "mbs_xy", _positions("mbs positions", self.mbs_xy))
        object.__setattr__(self, "ue_xy", _positions("ue positions", self.ue_xy))
        if self.ue_velocity is not None:
            velocity = _velocities(self.ue_velocity, self.ue_xy.shape[0])
            object.__setattr__(self, "ue_velocity", velocity)
        if isinstance(self.time_s, bool) or not isinstance(self.time_s, (int, float, np.floating, np.integer)) \
                or not math.isfinite(float(self.time_s)):
            raise ScenarioError(f"layout time_s must be a finite number of seconds, got {self.time_s!r}")
        object.__setattr__(self, "time_s", float(self.time_s))

    def __eq__(self, other: object) -> bool:
        if not (
            isinstance(other, Layout)
            and np.array_equal(self.mbs_xy, other.mbs_xy)
            and np.array_equal(self.ue_xy, other.ue_xy)
        ):
            return False
        if not (self.is_moving or other.is_moving):
            return True  # static layouts: positions are all there is (as before velocities existed)
        return (
            self.is_moving and other.is_moving and self.time_s == other.time_s
            and np.array_equal(self.ue_velocity, other.ue_velocity)  # type: ignore[arg-type]  # moving: not None
        )

    @property
    def is_moving(self) -> bool:
        """True when some UE has a non-zero velocity (then rewards depend on time); False for static layouts."""
        return self.ue_velocity is not None and bool(np.any(self.ue_velocity != 0.0))

    def frozen(self) -> "Layout":
        """The same positions without velocities: the snapshot a static planner sees."""
        return Layout(mbs_xy=self.mbs_xy, ue_xy=self.ue_xy)

    def ue_positions_at(self, t_s: float, area: tuple[float, float, float, float]) -> np.ndarray:
        """(K, 2) UE positions, m, at mission time ``t_s`` (s) under the motion model.

        ``x(t) = reflect(x + vx (t - time_s))`` into ``[x_min, x_max]`` (the same in y), with
        ``reflect(x) = x_min + tri(x - x_min)``, ``tri(y) = y mod 2L`` if that is ``<= L`` else
        ``2L - (y mod 2L)``, ``L = x_max - x_min``. A static UE (zero velocity), and every UE at
        ``t_s == time_s``, keeps its position bit for bit.
        """
        velocity = self.ue_velocity
        if velocity is None or not self.is_moving or t_s == self.time_s:
            return self.ue_xy
        xy, _ = _reflected(self.ue_xy, velocity, float(t_s) - self.time_s, area)
        return xy

    def at(self, t_s: float, area: tuple[float, float, float, float]) -> "Layout":
        """The layout at mission time ``t_s``: positions moved and velocities reflected (``time_s = t_s``).

        A static layout is returned unchanged.
        """
        if self.ue_velocity is None or not self.is_moving or float(t_s) == self.time_s:
            return self
        xy, velocity = _reflected(self.ue_xy, self.ue_velocity, float(t_s) - self.time_s, area)
        return Layout(mbs_xy=self.mbs_xy, ue_xy=xy, ue_velocity=velocity, time_s=float(t_s))

    def check_inside(self, mission: Mission) -> None:
        """Raise :class:`ScenarioError` if a position lies outside the mission area."""
        for what, xy in (("mbs", self.mbs_xy), ("ue", self.ue_xy)):
            check_positions_inside(what, xy, mission.area)


def _positions(what: str, value: object) -> np.ndarray:
    try:
        xy = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ScenarioError(f"{what} must be a list of [x, y] pairs in metres, got {value!r}") from None
    if xy.ndim != 2 or xy.shape[1] != 2:
        if xy.size == 0:
            raise ScenarioError(f"{what}: at least one position is required, got none")
        raise ScenarioError(f"{what} must be a list of [x, y] pairs in metres, got shape {xy.shape}")
    if xy.shape[0] == 0:
        raise ScenarioError(f"{what}: at least one position is required, got none")
    bad = ~np.isfinite(xy).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ScenarioError(f"{what}[{i}] = {xy[i].tolist()} is not finite")
    xy.setflags(write=False)
    return xy


def _velocities(value: object, count: int) -> np.ndarray:
    try:
        v = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ScenarioError(f"ue velocities must be a list of [vx, vy] pairs in m/s, got {value!r}") from None
    if v.ndim != 2 or v.shape[1] != 2:
        raise ScenarioError(f"ue velocities must be a list of [vx, vy] pairs in m/s, got shape {v.shape}")
    if v.shape[0] != count:
        raise ScenarioError(f"ue velocities: {v.shape[0]} given for {count} UE positions (one [vx, vy] per UE)")
    bad = ~np.isfinite(v).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ScenarioError(f"ue velocities[{i}] = {v[i].tolist()} is not finite")
    v.setflags(write=False)
    return v


def _reflected(
    xy: np.ndarray, velocity: np.ndarray, dt_s: float, area: tuple[float, float, float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities after ``dt_s`` seconds of straight motion reflected at the area edges."""
    x_min, y_min, x_max, y_max = area
    lo = np.array([x_min, y_min])
    span = np.array([x_max - x_min, y_max - y_min])
    unfolded = np.mod(xy + velocity * dt_s - lo, 2.0 * span)  # in [0, 2L)
    back = unfolded > span  # on the way back after an odd number of reflections
    out = lo + np.where(back, 2.0 * span - unfolded, unfolded)
    still = velocity == 0.0
    out = np.where(still, xy, out)  # a coordinate that does not move keeps its exact value
    return out, np.where(back, -velocity, velocity)


def check_positions_inside(what: str, xy: np.ndarray, area: tuple[float, float, float, float]) -> None:
    """Raise :class:`ScenarioError` naming the first of ``xy`` outside ``area`` (to within TOLERANCE m)."""
    x_min, y_min, x_max, y_max = area
    outside = (
        (xy[:, 0] < x_min - TOLERANCE) | (xy[:, 0] > x_max + TOLERANCE)
        | (xy[:, 1] < y_min - TOLERANCE) | (xy[:, 1] > y_max + TOLERANCE)
    )
    if outside.any():
        i = int(np.flatnonzero(outside)[0])
        raise ScenarioError(f"{what} position {i} {xy[i].tolist()} is outside the area {list(area)}")


def random_layout(seed: int, n_mbs: int, n_ues: int, area: tuple[float, float, float, float] = (0, 0, 1000, 1000)) -> Layout:
    """A homogeneous PPP layout conditioned on its counts: uniform positions in ``area``.

    Deterministic for a seed: MBS positions are drawn first, then UE positions,
    from ``numpy.random.default_rng(seed)``.
    """
    if n_mbs < 1 or n_ues < 1:
        raise ScenarioError(f"a layout needs at least one MBS and one UE, got mbs={n_mbs}, ues={n_ues}")
    rng = np.random.default_rng(seed)
    x_min, y_min, x_max, y_max = area
    low, high = np.array([x_min, y_min]), np.array([x_max, y_max])
    mbs = rng.uniform(low, high, size=(n_mbs, 2))
    ues = rng.uniform(low, high, size=(n_ues, 2))
    return Layout(mbs_xy=mbs, ue_xy=ues)


def random_ue_velocities(seed: int, n_ues: int, speed_mps: float) -> np.ndarray:
    """(K, 2) velocities, m/s: every UE at ``speed_mps`` in a uniform random direction.

    From ``numpy.random.default_rng([seed, 1])``, a stream apart from the positions' (``default_rng(seed)``),
    so that adding velocities to ``random_layout(seed, ...)`` leaves its positions bit-identical.
    """
    if not (math.isfinite(speed_mps) and speed_mps >= 0):
        raise ScenarioError(f"UE speed must be a finite number >= 0 m/s, got {speed_mps!r}")
    heading = np.random.default_rng([seed, 1]).uniform(0.0, 2.0 * np.pi, size=n_ues)
    return speed_mps * np.column_stack([np.cos(heading), np.sin(heading)])


def nested_layout(
    seed: int,
    n_mbs: int,
    n_ues: int,
    area: tuple[float, float, float, float] = (0, 0, 1000, 1000),
    base_mbs: int = 4,
) -> Layout:
    """A layout of a paired family: the same UEs and the same first MBSs for every MBS count.

    From ``numpy.random.default_rng(seed)``: ``base_mbs`` MBS positions, then the
    ``n_ues`` UE positions, then the MBSs beyond ``base_mbs``; the layout keeps the
    first ``n_mbs`` MBSs. So ``nested_layout(s, base_mbs, K)`` equals
    ``random_layout(s, base_mbs, K)`` bit for bit, and the layout with one MBS more
    is the same network with one MBS added (uniform in ``area``).

    :raises ScenarioError: a count below 1.
    """
    if n_mbs < 1 or n_ues < 1 or base_mbs < 1:
        raise ScenarioError(
            f"a layout needs at least one MBS and one UE, got mbs={n_mbs}, ues={n_ues}, base_mbs={base_mbs}"
        )
    rng = np.random.default_rng(seed)
    x_min, y_min, x_max, y_max = area
    low, high = np.array([x_min, y_min]), np.array([x_max, y_max])
    base = rng.uniform(low, high, size=(base_mbs, 2))
    ues = rng.uniform(low, high, size=(n_ues, 2))
    extra = rng.uniform(low, high, size=(max(0, n_mbs - base_mbs), 2))
    return Layout(mbs_xy=np.concatenate([base, extra])[:n_mbs], ue_xy=ues)
