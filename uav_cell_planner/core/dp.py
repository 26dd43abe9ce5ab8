"""The time-expanded dynamic programme of MODEL.md on a grid of per-state rewards."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InfeasibleMissionError


@dataclass(frozen=True)
class DPSolution:
    """An optimal path of the DP.

    :param cells: (N+1, 2) integer grid cells ``(ix, iy)`` of s_0..s_N.
    :param optimal_value: ``max J = sum_{i=0}^{N} C(s_i)`` as found by the backward recursion.
    """

    cells: np.ndarray
    optimal_value: float


def solve(
    reward: np.ndarray,
    n_steps: int,
    start: tuple[int, int],
    goal: tuple[int, int],
    actions: tuple[tuple[int, int], ...],
) -> DPSolution:
    """Maximise the summed reward over paths of exactly ``n_steps`` moves from ``start`` to ``goal``.

    Backward recursion ``V_N = C(L_f)`` (``-inf`` elsewhere),
    ``V_i(s) = C(s) + max_a V_{i+1}(s + a)``, moves off the grid excluded by a
    ``-inf`` border; the path is read forwards from ``start``. Ties go to the
    first action of ``actions``, so a plan is deterministic.

    :param reward: (ny, nx) reward C of each grid cell, indexed ``[iy, ix]``.
    :param n_steps: N, number of moves.
    :param start: ``(ix, iy)`` of L_s.
    :param goal: ``(ix, iy)`` of L_f.
    :param actions: ``(dx, dy)`` moves in cells, hover included.
    """
    reward = np.asarray(reward, dtype=np.float64)
    ny, nx = reward.shape
    n_actions = len(actions)
    padded = np.full((ny + 2, nx + 2), -np.inf)
    padded[1 + goal[1], 1 + goal[0]] = reward[goal[1], goal[0]]
    interior = padded[1:-1, 1:-1]
    # Views of the padded value array shifted by each action: candidate V_{i+1}(s + a).
    shifted = [padded[1 + dy:1 + dy + ny, 1 + dx:1 + dx + nx] for dx, dy in actions]
    candidates = np.empty((n_actions, ny, nx))
    policy = np.empty((n_steps, ny, nx), dtype=np.int8)
    best = np.empty((ny, nx))
    for i in range(n_steps - 1, -1, -1):
        for a, view in enumerate(shifted):
            candidates[a] = view
        np.argmax(candidates, axis=0, out=policy[i])
        np.max(candidates, axis=0, out=best)
        np.add(reward, best, out=interior)
    optimal_value = float(padded[1 + start[1], 1 + start[0]])
    if not np.isfinite(optimal_value):
        raise InfeasibleMissionError(f"goal {list(goal)} is not reachable from start {list(start)} in exactly {n_steps} steps")
    moves = np.asarray(actions, dtype=np.int64)
    cells = np.empty((n_steps + 1, 2), dtype=np.int64)
    cells[0] = start
    for i in range(n_steps):
        ix, iy = cells[i]
        cells[i + 1] = cells[i] + moves[policy[i, iy, ix]]
    return DPSolution(cells=cells, optimal_value=optimal_value)
