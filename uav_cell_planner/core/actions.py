"""The action set of the dynamic programme: hover and single-cell moves (doc/model.md)."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

from .constants import TOLERANCE

if TYPE_CHECKING:
    from .mission import Mission

#: All candidate actions as ``(dx, dy)`` in grid cells, in tie-breaking order:
#: hover, E, N, W, S, NE, NW, SW, SE.
ALL_ACTIONS: tuple[tuple[int, int], ...] = (
    (0, 0), (1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (-1, 1), (-1, -1), (1, -1),
)


def action_speed(action: tuple[int, int], grid_step: float, delta: float) -> float:
    """Ground speed of an action, m/s: its length / delta."""
    return math.hypot(*action) * grid_step / delta


def available_actions(mission: "Mission") -> tuple[tuple[int, int], ...]:
    """The actions whose speed does not exceed v_max (to within the tolerance); hover always."""
    return tuple(
        a for a in ALL_ACTIONS
        if action_speed(a, mission.grid_step, mission.delta) <= mission.v_max + TOLERANCE
    )


def min_steps(actions: tuple[tuple[int, int], ...], start: tuple[int, int], goal: tuple[int, int]) -> int | None:
    """Fewest steps from ``start`` to ``goal`` (grid cells) with ``actions``, or None if unreachable.

    Chebyshev distance with diagonals, Manhattan with axis moves only, and only
    ``start == goal`` with hover alone.
    """
    dx, dy = abs(goal[0] - start[0]), abs(goal[1] - start[1])
    if (1, 1) in actions:
        return max(dx, dy)
    if (1, 0) in actions:
        return dx + dy
    return 0 if dx == dy == 0 else None
