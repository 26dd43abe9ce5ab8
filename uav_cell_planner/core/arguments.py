"""The argument checks of the planner's requests: each names the argument and what was expected.

:func:`check_plan_request` opens every plan (:meth:`~.planner.Planner.plan` and
:meth:`~.planner.Planner.plan_remainder`); the others check single values (grid cells, finite numbers,
map-frame pairs).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import ScenarioError
from .grid import Grid
from .mission import PER_PLAN_FIELDS, Mission
from .objectives import check_objective
from .plans import SMOOTHING


def check_plan_request(planner_mission: Mission, objective: str, smoothing: str, mission: Mission | None) -> Mission:
    """The mission a plan is made for, once ``objective``, ``smoothing`` and ``mission`` are checked.

    :param planner_mission: the mission the Planner was made for (its grid, radio and reward tables).
    :param objective: ``pf``, ``sum_rate`` or ``p5``.
    :param smoothing: one of :data:`~.plans.SMOOTHING`.
    :param mission: the mission to plan, or None for ``planner_mission``; it may differ from
        ``planner_mission`` only in :data:`~.mission.PER_PLAN_FIELDS`.
    :raises ScenarioError: unknown objective or smoothing, or a mission that needs a new Planner.
    """
    check_objective(objective)
    if smoothing not in SMOOTHING:
        raise ScenarioError(f"smoothing must be one of {', '.join(SMOOTHING)}, got {smoothing!r}")
    mission = mission or planner_mission
    check_same_rewards(planner_mission, mission)
    return mission


def check_same_rewards(planner_mission: Mission, mission: Mission) -> None:
    """Refuse a ``mission`` that differs from ``planner_mission`` outside :data:`~.mission.PER_PLAN_FIELDS`."""
    changed = planner_mission.planner_changes(mission)
    if changed:
        raise ScenarioError(f"mission changes {', '.join(changed)}: make a new Planner for it "
                            f"(only {', '.join(PER_PLAN_FIELDS)} may change per plan)")


def check_cell(grid: Grid, cell: object) -> tuple[int, int]:
    """``(ix, iy)`` as ints inside the grid, or :class:`ScenarioError` naming the cell."""
    ix: Any
    iy: Any
    try:
        ix, iy = cell  # type: ignore[misc]
        ok = all(not isinstance(v, bool) and float(v) == int(v) for v in (ix, iy))
    except (TypeError, ValueError):
        ok = False
    if not ok or not (0 <= int(ix) < grid.nx and 0 <= int(iy) < grid.ny):
        raise ScenarioError(f"from_cell must be a grid cell (ix, iy) in 0..{grid.nx - 1} x 0..{grid.ny - 1}, "
                            f"got {cell!r}")
    return int(ix), int(iy)


def finite_number(name: str, value: object, what: str = "a finite number") -> float:
    """``value`` as a float if it is a finite real number (not a bool), else :class:`ScenarioError`
    ``{name} must be {what}, got ...``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
            or not math.isfinite(value):
        raise ScenarioError(f"{name} must be {what}, got {value!r}")
    return float(value)


def finite_pair(name: str, value: object) -> np.ndarray:
    """(2,) float array (a map-frame position, m, or velocity, m/s), or :class:`ScenarioError` naming ``name``."""
    try:
        pair = np.array(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ScenarioError(f"{name} must be a pair [x, y] of numbers, got {value!r}") from None
    if pair.shape != (2,) or not np.isfinite(pair).all():
        raise ScenarioError(f"{name} must be a finite pair [x, y], got {value!r}")
    return pair
