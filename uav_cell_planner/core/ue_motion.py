"""Random-waypoint UE motion (doc/model.md, "Moving UEs"): velocities that change, seeded and deterministic.

Each UE starts at its position at mission time 0, walks in a straight line at ``speed_mps`` to a
destination drawn uniformly in the mission area, pauses there ``pause_s`` seconds, draws the next
destination, and so on. Destinations are drawn round by round (round r: one destination per UE, in
UE order) from ``numpy.random.default_rng([seed, 2])``, a stream apart from the layout's positions
(``default_rng(seed)``) and :func:`~.layout.random_ue_velocities` (``[seed, 1]``). Rounds are drawn
on demand, always in order, so the motion is the same function of time whatever times are asked
and in whatever order. Times are mission times, s (>= 0); positions m and velocities m/s, map frame
(REP 103 ENU: x east, y north). MBSs never move.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import ScenarioError
from .layout import Layout, check_positions_inside, random_layout

#: ``default_rng([seed, RANDOM_WAYPOINT_STREAM])`` draws the destinations.
RANDOM_WAYPOINT_STREAM = 2


@dataclass(frozen=True, eq=False)
class RandomWaypointUes:
    """A network whose UEs follow the random-waypoint model (see the module docstring).

    :param mbs_xy: ``(M, 2)`` MBS positions, m, map frame (fixed).
    :param start_xy: ``(K, 2)`` UE positions at mission time 0, m, inside ``area``.
    :param area: ``(x_min, y_min, x_max, y_max)``, m: where destinations are drawn.
    :param speed_mps: walking speed of every UE, m/s (> 0).
    :param pause_s: pause at each destination, s (>= 0).
    :param seed: seed of the destinations (an integer >= 0).
    """

    mbs_xy: np.ndarray
    start_xy: np.ndarray
    area: tuple[float, float, float, float]
    speed_mps: float
    pause_s: float = 0.0
    seed: int = 0
    _rounds: "_Rounds" = field(init=False, repr=False)

    def __post_init__(self) -> None:
        base = Layout(mbs_xy=self.mbs_xy, ue_xy=self.start_xy)  # validates both arrays
        object.__setattr__(self, "mbs_xy", base.mbs_xy)
        object.__setattr__(self, "start_xy", base.ue_xy)
        x_min, y_min, x_max, y_max = (float(v) for v in self.area)
        if not (all(math.isfinite(v) for v in (x_min, y_min, x_max, y_max)) and x_max > x_min and y_max > y_min):
            raise ScenarioError(f"random waypoint: area must be [x_min, y_min, x_max, y_max] with x_max > x_min "
                                f"and y_max > y_min, got {list(self.area)}")
        object.__setattr__(self, "area", (x_min, y_min, x_max, y_max))
        check_positions_inside("random waypoint start", base.ue_xy, self.area)
        if not (math.isfinite(self.speed_mps) and self.speed_mps > 0):
            raise ScenarioError(f"random waypoint: UE speed must be a finite number > 0 m/s, got {self.speed_mps!r}")
        if not (math.isfinite(self.pause_s) and self.pause_s >= 0):
            raise ScenarioError(f"random waypoint: pause must be a finite number >= 0 s, got {self.pause_s!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ScenarioError(f"random waypoint: seed must be an integer >= 0, got {self.seed!r}")
        object.__setattr__(self, "_rounds", _Rounds(int(self.seed), base.ue_xy.shape[0]))

    @property
    def n_ues(self) -> int:
        """Number of UEs, K."""
        return int(self.start_xy.shape[0])

    def _cover(self, t_s: float) -> None:
        """Draw rounds until every UE's next departure is after ``t_s``."""
        r = self._rounds
        x_min, y_min, x_max, y_max = self.area
        while r.depart[-1].min() <= t_s:
            dest = r.rng.uniform((x_min, y_min), (x_max, y_max), size=(self.n_ues, 2))
            origin = r.dest[-1] if r.dest.shape[0] else self.start_xy
            arrive = r.depart[-1] + np.linalg.norm(dest - origin, axis=1) / self.speed_mps
            r.origin = np.concatenate([r.origin, origin[None]])
            r.dest = np.concatenate([r.dest, dest[None]])
            r.arrive = np.concatenate([r.arrive, arrive[None]])
            r.depart = np.concatenate([r.depart, (arrive + self.pause_s)[None]])

    def state_at(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """``(positions (K, 2) m, velocities (K, 2) m/s)`` at mission time ``t_s`` (s, >= 0).

        At a departure or arrival instant the state is that of the segment that begins there (a UE
        arriving at ``t_s`` is at its destination with zero velocity; one leaving has its new velocity).
        """
        t = float(t_s)
        if not (math.isfinite(t) and t >= 0):
            raise ScenarioError(f"random waypoint: time must be a finite number >= 0 s, got {t_s!r}")
        self._cover(t)
        r = self._rounds
        ues = np.arange(self.n_ues)
        leg = (r.depart <= t).sum(axis=0) - 1  # the round each UE is in: departed at or before t
        origin, dest = r.origin[leg, ues], r.dest[leg, ues]
        depart, arrive = r.depart[leg, ues], r.arrive[leg, ues]
        walking = t < arrive
        span = np.where(walking, arrive - depart, 1.0)
        share = np.where(walking, (t - depart) / span, 1.0)
        xy = np.where(walking[:, None], origin + (dest - origin) * share[:, None], dest)
        heading = dest - origin
        length = np.linalg.norm(heading, axis=1)
        unit = heading / np.where(length > 0, length, 1.0)[:, None]
        velocity = np.where(walking[:, None], self.speed_mps * unit, 0.0)
        return xy, velocity

    def ue_positions_at(self, t_s: float, area: tuple[float, float, float, float] | None = None) -> np.ndarray:
        """(K, 2) UE positions, m, at mission time ``t_s`` (``area`` is ignored: the model has its own)."""
        return self.state_at(t_s)[0]

    def layout_at(self, t_s: float) -> Layout:
        """The network at ``t_s``: positions, the velocities there (``time_s = t_s``)."""
        xy, velocity = self.state_at(t_s)
        return Layout(mbs_xy=self.mbs_xy, ue_xy=xy, ue_velocity=velocity, time_s=float(t_s))

    def legs_until(self, t_s: float) -> int:
        """Destinations drawn per UE so far after covering ``t_s`` (how many velocity changes there were, roughly)."""
        self._cover(float(t_s))
        return int(self._rounds.dest.shape[0])


class _Rounds:
    """The rounds drawn so far: departure times (R + 1, K) s, arrivals (R, K) s, origins and destinations
    (R, K, 2) m; round r leaves ``origin[r]`` at ``depart[r]``, reaches ``dest[r]`` at ``arrive[r]``."""

    def __init__(self, seed: int, n_ues: int) -> None:
        self.rng = np.random.default_rng([seed, RANDOM_WAYPOINT_STREAM])
        self.depart = np.zeros((1, n_ues))
        self.arrive = np.empty((0, n_ues))
        self.origin = np.empty((0, n_ues, 2))
        self.dest = np.empty((0, n_ues, 2))


def random_waypoint_network(
    seed: int, n_mbs: int, n_ues: int, area: tuple[float, float, float, float], speed_mps: float, pause_s: float = 0.0,
) -> RandomWaypointUes:
    """The random layout of ``seed`` (:func:`~.layout.random_layout`: its MBSs and, at t = 0, its UEs) with
    random-waypoint UEs at ``speed_mps`` (m/s), pausing ``pause_s`` (s) at each destination."""
    base = random_layout(seed, n_mbs, n_ues, area)
    return RandomWaypointUes(mbs_xy=base.mbs_xy, start_xy=base.ue_xy, area=area, speed_mps=speed_mps,
                             pause_s=pause_s, seed=seed)
