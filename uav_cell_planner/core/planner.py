"""The planner: reward table, DP and smoothing for one mission and layout; and the remainder of a mission.

All positions are map-frame metres (x east, y north), velocities m/s in the same frame, times seconds
of mission time (0 at the start, T at the goal): a remainder plan's times are mission times too.
The plans it returns are values (:mod:`.plans`); where a rest takes over in flight is the switch
rule of :mod:`.replan_state`.
"""
from __future__ import annotations

import dataclasses
import time
from typing import Any, Iterable, Sequence

import numpy as np

from . import dp
from .actions import available_actions, min_steps
from .arguments import check_cell, check_plan_request, check_same_rewards, finite_pair
from .constants import TOLERANCE
from .errors import InfeasibleMissionError, InfeasibleRemainderError, ScenarioError
from .evaluation import Evaluation, evaluate, evaluate_moving
from .layout import Layout
from .mission import Mission
from .objectives import check_objective, reward_table
from .plans import Plan, RemainderPlan, flown_trajectory, remainder_trajectory
from .radio import RadioModel
from .replan_state import switch_at
from .schedule import RewardSchedule, check_period, check_stride, reachable
from .trajectory import Trajectory


class Planner:
    """Plans for one mission and layout; the radio model and reward tables are computed once and reused.

    For a moving layout (:attr:`Layout.is_moving`) the rewards depend on time, ``C_j(s)``: plans use
    the reward schedule of the predicted motion (:meth:`reward_schedule`), built lazily where a DP
    can go and kept for later plans and remainders. A static layout takes today's code path exactly.

    :param mission: validated mission (feasible by construction).
    :param layout: MBS and UE positions (UE positions at ``layout.time_s``); must lie inside the mission area.
    """

    def __init__(self, mission: Mission, layout: Layout) -> None:
        layout.check_inside(mission)
        self.mission = mission
        self.layout = layout
        self.grid = mission.grid
        self.radio = RadioModel(mission, layout)
        self._tables: dict[str, np.ndarray] = {}
        self._schedules: dict[tuple[Any, ...], RewardSchedule] = {}
        self._points: np.ndarray | None = None

    def reward_grid(self, objective: str) -> np.ndarray:
        """(ny, nx) reward C of every grid cell for ``objective``, cached.

        For a moving layout: the rewards with the UEs frozen where ``layout.ue_xy`` puts them.
        """
        self.precompute([objective])
        return self._tables[objective]

    def precompute(self, objectives: Iterable[str]) -> None:
        """Compute the reward tables of ``objectives`` that are not cached yet, sharing the rates."""
        missing = [o for o in objectives if check_objective(o) not in self._tables]
        if missing:
            tables = reward_table(self.radio, self.grid.points(), missing)
            for name, values in tables.items():
                self._tables[name] = values.reshape(self.grid.ny, self.grid.nx)

    def plan(
        self, objective: str = "pf", smoothing: str = "bezier", mission: Mission | None = None, *,
        period_steps: int = 1, cell_stride: int = 1,
    ) -> Plan:
        """Optimal path for ``objective``; ``mission`` may differ from the Planner's in ``PER_PLAN_FIELDS``.

        :param period_steps: for a moving layout, steps per UE-position snapshot of the reward schedule
            (1: every step, exact; doc/model.md "Moving UEs"); a static layout ignores it.
        :param cell_stride: for a moving layout, grid cells between the schedule's knots (1: every cell, exact).
        :raises ScenarioError: unknown objective or smoothing, or a mission that differs in any other
            field (grid, radio, outage threshold): it needs a new Planner.
        """
        began = time.perf_counter()
        mission = check_plan_request(self.mission, objective, smoothing, mission)
        if self.layout.is_moving:
            return self._plan_moving(objective, smoothing, mission, began, (period_steps, cell_stride))
        reward = self.reward_grid(objective)
        grid = self.grid
        solution = dp.solve(
            np.broadcast_to(reward, (mission.n_steps + 1,) + reward.shape),  # one table for every step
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
        """Capacity and outage along ``trajectory`` (sampled where it is).

        For a moving layout each sample is evaluated with the UEs where the motion model puts them at
        the sample's time (:func:`~.evaluation.evaluate_moving`).
        """
        if self.layout.is_moving:
            return evaluate_moving(self.mission, self.layout, trajectory.times_s, trajectory.xy_m)
        return evaluate(self.radio, trajectory.xy_m)

    # --- moving UEs -------------------------------------------------------------------------------

    def schedule(self, mission: Mission | None = None, period_steps: int = 1, cell_stride: int = 1) -> RewardSchedule:
        """The (cached) reward schedule of this layout's predicted motion for ``mission``'s step timing.

        :param period_steps: r, steps per snapshot of the UE positions (1: every step, exact).
        :param cell_stride: c, grid cells between the knots each snapshot is computed at (1: every cell, exact).
        """
        mission = mission or self.mission
        self._check_same_rewards(mission)
        key = (mission.delta, mission.n_steps, check_period(period_steps), check_stride(cell_stride))
        found = self._schedules.get(key)
        if found is None:
            found = self._schedules[key] = RewardSchedule(mission, self.layout, period_steps, cell_stride)
        return found

    def reward_schedule(
        self, objective: str, mission: Mission | None = None, first_step: int = 0, period_steps: int = 1,
        cell_stride: int = 1,
    ) -> np.ndarray:
        """(N+1-first_step, ny, nx) time-varying reward ``C_j`` of every cell for steps first_step..N.

        A static layout gives its one table at every step (``np.broadcast_to``, read-only, no copy).
        """
        check_objective(objective)
        mission = mission or self.mission
        n1 = mission.n_steps + 1 - int(first_step)
        if not 1 <= n1 <= mission.n_steps + 1:
            raise ScenarioError(f"first_step must be in 0..{mission.n_steps}, got {first_step!r}")
        if not self.layout.is_moving:
            self._check_same_rewards(mission)
            table = self.reward_grid(objective)
            return np.broadcast_to(table, (n1,) + table.shape)
        return self.schedule(mission, period_steps, cell_stride).full(objective, int(first_step))

    def precompute_schedule(
        self, objectives: Iterable[str], mission: Mission | None = None, period_steps: int = 1,
        cell_stride: int = 1,
    ) -> None:
        """Fill the schedule rows a whole mission from L_s can visit, for all ``objectives`` at once."""
        mission = mission or self.mission
        if not self.layout.is_moving:
            self.precompute(objectives)
            return
        grid = self.grid
        start, goal = grid.cell_of(mission.start, "start"), grid.cell_of(mission.goal, "goal")
        alive = reachable(available_actions(mission), grid, start, goal, mission.n_steps)
        self.schedule(mission, period_steps, cell_stride).fill(list(objectives), alive, 0)

    def _schedule_rewards(
        self, objective: str, mission: Mission, first_step: int, start: tuple[int, int], sampling: tuple[int, int]
    ) -> np.ndarray:
        """(n+1, ny, nx) ``C_j`` of steps first_step..N, filled where a path from ``start`` can go, else -inf."""
        grid = self.grid
        goal = grid.cell_of(mission.goal, "goal")
        alive = reachable(available_actions(mission), grid, start, goal, mission.n_steps - first_step)
        sched = self.schedule(mission, *sampling)
        sched.fill([objective], alive, first_step)
        return sched.steps(objective, first_step, alive)

    def _plan_moving(self, objective: str, smoothing: str, mission: Mission, began: float,
                     sampling: tuple[int, int]) -> Plan:
        """:meth:`plan` on the time-varying rewards of the predicted motion (whole mission from L_s)."""
        grid = self.grid
        start, goal = grid.cell_of(mission.start, "start"), grid.cell_of(mission.goal, "goal")
        rewards = self._schedule_rewards(objective, mission, 0, start, sampling)
        solution = dp.solve(rewards, start, goal, available_actions(mission))
        steps = np.arange(mission.n_steps + 1)
        value = float(rewards[steps, solution.cells[:, 1], solution.cells[:, 0]].sum())
        waypoints_xy = grid.xy(solution.cells)
        flown = flown_trajectory(waypoints_xy, mission, smoothing, steps * mission.delta)
        return Plan(
            mission=mission, objective=objective, cells=solution.cells, waypoints_xy=waypoints_xy,
            objective_value=value, optimal_value=solution.optimal_value, smoothing=smoothing,
            plan_seconds=time.perf_counter() - began, flown_at_steps=flown, period_steps=check_period(sampling[0]),
            cell_stride=check_stride(sampling[1]),
        )

    # --- the remainder of a mission ---------------------------------------------------------------

    def plan_remainder(
        self,
        objective: str = "pf",
        *,
        from_step: int,
        from_cell: tuple[int, int],
        start_velocity: Sequence[float] | np.ndarray | None = None,
        start_xy: Sequence[float] | np.ndarray | None = None,
        smoothing: str = "bezier",
        mission: Mission | None = None,
        rewards: np.ndarray | None = None,
        period_steps: int = 1,
        cell_stride: int = 1,
    ) -> RemainderPlan:
        """Plan the rest of the mission from the committed state (doc/model.md, "Replanning the remainder").

        The DP of :meth:`plan` over steps i..N: ``s_i = from_cell``, ``s_N = L_f`` at T, the same
        actions and speed limit, maximising ``sum_{j=i}^{N} C_j(s_j)``. For ``bezier`` the flown curve
        starts at ``start_xy`` with velocity ``start_velocity`` (control points ``Q_0 = p0``,
        ``Q_1 = p0 + v0 (T - t_i) / n``, ``Q_k = s_{i+k}`` for k >= 2), and the DP only admits an
        ``s_{i+2}`` within ``v_max (T - t_i) / n`` of ``Q_1``, so that the curve never exceeds v_max.

        :param from_step: i, the committed step (the vehicle is in the state given at ``t_i = i delta``).
        :param from_cell: ``(ix, iy)`` grid cell of s_i, the waypoint of the step-i boundary.
        :param start_velocity: (2,) vehicle velocity at ``t_i``, m/s, map frame; required for ``bezier``,
            at most ``v_max``; ignored by ``none``.
        :param start_xy: (2,) vehicle position at ``t_i``, m (default: the point of ``from_cell``); ``none``
            flies through its waypoints and accepts only the cell's own point.
        :param smoothing: ``bezier`` or ``none``.
        :param mission: per-plan changes as for :meth:`plan` (``delta`` fixes the step times).
        :param rewards: None (this planner's rewards: its table, or its layout's predicted schedule), a
            (ny, nx) table, or a (N+1, ny, nx) or (N-i+1, ny, nx) schedule ``C_j``; reward units of the objective.
        :param period_steps: steps per UE-position snapshot of a moving layout's schedule (1: exact).
        :param cell_stride: grid cells between the knots of a moving layout's schedule (1: exact).
        :raises InfeasibleRemainderError: too few steps left, or no path from the vehicle's state (the
            caller keeps its previous plan).
        :raises ScenarioError: a bad argument, named.
        """
        began = time.perf_counter()
        mission = check_plan_request(self.mission, objective, smoothing, mission)
        grid = self.grid
        n_total, delta = mission.n_steps, mission.delta
        if isinstance(from_step, bool) or not isinstance(from_step, (int, np.integer)) or not 0 <= from_step <= n_total:
            raise ScenarioError(f"from_step must be an integer step in 0..{n_total}, got {from_step!r}")
        i = int(from_step)
        cell = check_cell(grid, from_cell)
        goal = grid.cell_of(mission.goal, "goal")
        actions = available_actions(mission)
        left = n_total - i
        t_i = i * delta
        needed = min_steps(actions, cell, goal)
        fewest = 2 if smoothing == "bezier" else 1
        where = (f"from step {i} (t = {t_i:g} s) at cell {list(cell)} ({grid.xy(np.array([cell]))[0].tolist()} m)")
        if needed is None or needed > left or left < fewest:
            need_txt = "never (no move is within v_max)" if needed is None else f"{needed} steps ({needed * delta:g} s)"
            extra = (f"; {smoothing} smoothing needs at least {fewest} steps left" if left < fewest else "")
            raise InfeasibleRemainderError(
                f"remainder infeasible {where}: the goal {list(mission.goal)} needs {need_txt} at v_max "
                f"{mission.v_max:g} m/s, {left} steps ({left * delta:g} s) are left before T = {mission.duration:g} s"
                f"{extra}; keep the previous plan"
            )
        p0 = grid.xy(np.array([cell]))[0]
        if start_xy is not None:
            given = finite_pair("start_xy", start_xy)
            if smoothing == "none" and np.hypot(*(given - p0)) > TOLERANCE * grid.step:
                raise ScenarioError(
                    f"smoothing none flies through the waypoints: start_xy {given.tolist()} m must be the point "
                    f"{p0.tolist()} of from_cell {list(cell)}"
                )
            p0 = given
        allowed = None
        v0 = np.zeros(2)
        lead = (mission.duration - t_i) / left  # time share of one control-polygon leg, s (= delta)
        if smoothing == "bezier":
            if start_velocity is None:
                raise ScenarioError("start_velocity (the vehicle's velocity at the switch, m/s) is required for "
                                    "bezier smoothing")
            v0 = finite_pair("start_velocity", start_velocity)
            speed = float(np.hypot(*v0))
            if speed > mission.v_max + TOLERANCE:
                raise InfeasibleRemainderError(
                    f"remainder infeasible {where}: start_velocity {v0.tolist()} m/s ({speed:g} m/s) exceeds "
                    f"v_max {mission.v_max:g} m/s; keep the previous plan"
                )
            q1 = p0 + lead * v0
            if self._points is None:
                self._points = grid.points()
            points = self._points
            reach = (mission.v_max + TOLERANCE) * lead
            allowed = {2: (np.hypot(points[:, 0] - q1[0], points[:, 1] - q1[1]) <= reach).reshape(grid.ny, grid.nx)}
        table = self._remainder_rewards(objective, mission, i, cell, rewards, (period_steps, cell_stride))
        try:
            solution = dp.solve(table, cell, goal, actions, allowed)
        except InfeasibleMissionError:
            raise InfeasibleRemainderError(
                f"remainder infeasible {where}: from the vehicle's state (position {p0.tolist()} m, velocity "
                f"{v0.tolist()} m/s) no path reaches the goal {list(mission.goal)} at T = {mission.duration:g} s "
                f"within v_max {mission.v_max:g} m/s (the curve's second control point {(p0 + lead * v0).tolist()} m "
                f"must be within {mission.v_max * lead:g} m of s_(i+2)); keep the previous plan"
            ) from None
        rel = np.arange(left + 1)
        value = float(table[rel, solution.cells[:, 1], solution.cells[:, 0]].sum())
        waypoints_xy = grid.xy(solution.cells)
        control = None
        if smoothing == "bezier":
            control = waypoints_xy.copy()
            control[0] = p0
            control[1] = p0 + lead * v0
        draft = RemainderPlan(  # the curve without its samples: they are computed from it, then the plan is made
            mission=mission, objective=objective, cells=solution.cells, waypoints_xy=waypoints_xy,
            objective_value=value, optimal_value=solution.optimal_value, smoothing=smoothing, plan_seconds=0.0,
            flown_at_steps=None,  # type: ignore[arg-type]  # never returned: replaced below
            from_step=i, start_xy=p0, start_velocity_mps=v0, control_xy=control,
            period_steps=check_period(period_steps) if rewards is None and self.layout.is_moving else 1,
            cell_stride=check_stride(cell_stride) if rewards is None and self.layout.is_moving else 1,
        )
        bound = draft.max_speed_bound_mps()
        if bound > mission.v_max + 1e-6:  # the construction guarantees it; a failure is refused, never flown
            raise InfeasibleRemainderError(
                f"remainder refused {where}: its curve's speed bound {bound:g} m/s exceeds v_max {mission.v_max:g} m/s"
            )
        flown = remainder_trajectory(draft, draft.step_times_s)
        return dataclasses.replace(draft, flown_at_steps=flown, plan_seconds=time.perf_counter() - began)

    def replan(
        self,
        previous: Plan,
        now_s: float,
        margin_s: float = 0.0,
        objective: str | None = None,
        *,
        earliest_s: float = 0.0,
        mission: Mission | None = None,
        rewards: np.ndarray | None = None,
        period_steps: int = 1,
        cell_stride: int = 1,
    ) -> RemainderPlan:
        """Replan in flight: commit to the first step boundary ``t_i = i delta >= max(now_s + margin_s, earliest_s)``
        (:func:`~.replan_state.switch_step`; a switch before ``previous``'s first step is refused).

        The committed state is ``previous``'s: its cell at step i and its flown position and velocity
        at ``t_i``; the remainder is :meth:`plan_remainder` with ``previous``'s smoothing (and objective
        unless given). This planner may hold a new layout; the grid and radio must be those of
        ``previous.mission`` (and ``delta`` the same).

        :param now_s: mission time now, s.
        :param margin_s: time the switch needs (upload, ...), s, >= 0.
        :param earliest_s: earliest mission time the vehicle can take a rest over, s (0: no constraint).
        :raises InfeasibleRemainderError: as :meth:`plan_remainder`; ``previous`` stays valid and unchanged.
        """
        mission = mission or previous.mission
        switch = switch_at(previous, now_s, margin_s, earliest_s=earliest_s, mission=mission)
        return self.plan_remainder(
            objective or previous.objective, from_step=switch.step, from_cell=switch.cell,
            start_velocity=switch.velocity_mps, start_xy=switch.xy_m if previous.smoothing == "bezier" else None,
            smoothing=previous.smoothing,
            mission=mission, rewards=rewards, period_steps=period_steps, cell_stride=cell_stride,
        )

    def _remainder_rewards(
        self, objective: str, mission: Mission, i: int, cell: tuple[int, int], rewards: np.ndarray | None,
        sampling: tuple[int, int],
    ) -> np.ndarray:
        """(n+1, ny, nx) rewards of steps i..N for the remainder DP (a view where possible)."""
        grid = self.grid
        n1 = mission.n_steps - i + 1
        shape = (grid.ny, grid.nx)
        if rewards is None:
            if self.layout.is_moving:
                return self._schedule_rewards(objective, mission, i, cell, sampling)
            return np.broadcast_to(self.reward_grid(objective), (n1,) + shape)
        table = np.asarray(rewards, dtype=np.float64)
        if table.shape == shape:
            table = np.broadcast_to(table, (n1,) + shape)
        elif table.ndim == 3 and table.shape[1:] == shape and table.shape[0] == mission.n_steps + 1:
            table = table[i:]
        elif not (table.ndim == 3 and table.shape == (n1,) + shape):
            raise ScenarioError(
                f"rewards must have shape {shape} (one table), ({mission.n_steps + 1}, {grid.ny}, {grid.nx}) "
                f"(steps 0..N) or ({n1}, {grid.ny}, {grid.nx}) (steps {i}..N), got {table.shape}"
            )
        if np.isnan(table).any() or np.isposinf(table).any():
            raise ScenarioError("rewards must not hold NaN or +inf (-inf marks a cell that may not be visited)")
        return table

    def _check_same_rewards(self, mission: Mission) -> None:
        """Refuse a mission that differs from the Planner's outside :data:`~.mission.PER_PLAN_FIELDS`."""
        check_same_rewards(self.mission, mission)


def plan(mission: Mission, layout: Layout, objective: str = "pf", smoothing: str = "bezier") -> Plan:
    """One-shot: the optimal plan of ``objective`` for ``mission`` and ``layout``."""
    return Planner(mission, layout).plan(objective, smoothing)
