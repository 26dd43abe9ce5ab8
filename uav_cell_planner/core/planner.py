"""The planner: reward table, DP and smoothing for one mission and layout."""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Iterable

import numpy as np

from . import dp
from .actions import available_actions
from .errors import ScenarioError
from .evaluation import Evaluation, evaluate
from .layout import Layout
from .mission import PER_PLAN_FIELDS, Mission
from .objectives import check_objective, reward_table
from .radio import RadioModel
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

    def waypoint_trajectory(self) -> Trajectory:
        """The raw DP path: waypoint i at ``i * delta``."""
        return waypoint_trajectory(self.waypoints_xy, self.mission.delta)

    def trajectory(self, times_s: np.ndarray | None = None) -> Trajectory:
        """The flown trajectory (smoothed or raw) at ``times_s`` (default ``i * delta``)."""
        if times_s is None:
            return self.flown_at_steps
        return flown_trajectory(self.waypoints_xy, self.mission, self.smoothing, times_s)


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


class Planner:
    """Plans for one mission and layout; the radio model and reward tables are computed once and reused.

    :param mission: validated mission (feasible by construction).
    :param layout: MBS and UE positions; must lie inside the mission area.
    """

    def __init__(self, mission: Mission, layout: Layout) -> None:
        layout.check_inside(mission)
        self.mission = mission
        self.layout = layout
        self.grid = mission.grid
        self.radio = RadioModel(mission, layout)
        self._tables: dict[str, np.ndarray] = {}

    def reward_grid(self, objective: str) -> np.ndarray:
        """(ny, nx) reward C of every grid cell for ``objective``, cached."""
        self.precompute([objective])
        return self._tables[objective]

    def precompute(self, objectives: Iterable[str]) -> None:
        """Compute the reward tables of ``objectives`` that are not cached yet, sharing the rates."""
        missing = [o for o in objectives if check_objective(o) not in self._tables]
        if missing:
            tables = reward_table(self.radio, self.grid.points(), missing)
            for name, values in tables.items():
                self._tables[name] = values.reshape(self.grid.ny, self.grid.nx)

    def plan(self, objective: str = "pf", smoothing: str = "bezier", mission: Mission | None = None) -> Plan:
        """Optimal path for ``objective``; ``mission`` may differ from the Planner's in ``PER_PLAN_FIELDS``.

        :raises ScenarioError: unknown objective or smoothing, or a mission that differs in any other
            field (grid, radio, outage threshold): it needs a new Planner.
        """
        began = time.perf_counter()
        check_objective(objective)
        if smoothing not in SMOOTHING:
            raise ScenarioError(f"smoothing must be one of {', '.join(SMOOTHING)}, got {smoothing!r}")
        mission = mission or self.mission
        self._check_same_rewards(mission)
        reward = self.reward_grid(objective)
        grid = self.grid
        solution = dp.solve(
            reward,
            mission.n_steps,
            grid.cell_of(mission.start, "start"),
            grid.cell_of(mission.goal, "goal"),
            available_actions(mission),
        )
        value = float(reward[solution.cells[:, 1], solution.cells[:, 0]].sum())
        waypoints_xy = grid.xy(solution.cells)
        step_times = np.arange(mission.n_steps + 1) * mission.delta
        flown = flown_trajectory(waypoints_xy, mission, smoothing, step_times)  # smoothing is part of planning
        return Plan(
            mission=mission,
            objective=objective,
            cells=solution.cells,
            waypoints_xy=waypoints_xy,
            objective_value=value,
            optimal_value=solution.optimal_value,
            smoothing=smoothing,
            plan_seconds=time.perf_counter() - began,
            flown_at_steps=flown,
        )

    def evaluate(self, trajectory: Trajectory) -> Evaluation:
        """Capacity and outage along ``trajectory`` (sampled where it is)."""
        return evaluate(self.radio, trajectory.xy_m)

    def _check_same_rewards(self, mission: Mission) -> None:
        """Refuse a mission that differs from the Planner's outside :data:`~.mission.PER_PLAN_FIELDS`."""
        changed = self.mission.planner_changes(mission)
        if changed:
            raise ScenarioError(f"mission changes {', '.join(changed)}: make a new Planner for it "
                                f"(only {', '.join(PER_PLAN_FIELDS)} may change per plan)")

def plan(mission: Mission, layout: Layout, objective: str = "pf", smoothing: str = "bezier") -> Plan:
    """One-shot: the optimal plan of ``objective`` for ``mission`` and ``layout``."""
    return Planner(mission, layout).plan(objective, smoothing)
