"""The time-expanded dynamic programme of doc/model.md on a grid of per-step, per-state rewards: one entry, :func:`solve`."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InfeasibleMissionError

#: The full 3 x 3 action set (hover, 4 axis moves, 4 diagonals), for which the max over the actions is separable.
_SQUARE = frozenset((dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1))


@dataclass(frozen=True)
class DPSolution:
    """An optimal path of the DP.

    :param cells: (N+1, 2) integer grid cells ``(ix, iy)`` of s_0..s_N.
    :param optimal_value: ``max J = sum_{i=0}^{N} C(s_i)`` as found by the backward recursion.
    """

    cells: np.ndarray
    optimal_value: float


def _best_next(nxt: np.ndarray, width: int, lo: int, hi: int, offsets: list[int], separable: bool,
               rows: np.ndarray, best: np.ndarray) -> None:
    """``best[c - lo]`` = the best value of step i+1 (``nxt``, flat padded grid) reachable by one action
    from each interior cell c in ``[lo, hi)``; ``rows`` is scratch of size ``nxt.size - 2``.

    With the full 3 x 3 action set the max is separable: first E-W, then N-S."""
    if separable:
        # rows[j] = max(nxt[j], nxt[j+1], nxt[j+2]): the E-W neighbourhood of cell j+1.
        np.maximum(nxt[:-2], nxt[1:-1], out=rows)
        np.maximum(rows, nxt[2:], out=rows)
        # best[c - lo] = max(rows[c-1-W], rows[c-1], rows[c-1+W]) for cells c in [lo, hi).
        np.maximum(rows[:hi - lo], rows[width:width + hi - lo], out=best)
        np.maximum(best, rows[2 * width:2 * width + hi - lo], out=best)
    else:
        best[...] = nxt[lo + offsets[0]:hi + offsets[0]]
        for off in offsets[1:]:
            np.maximum(best, nxt[lo + off:hi + off], out=best)


def solve(
    rewards: np.ndarray,
    start: tuple[int, int],
    goal: tuple[int, int],
    actions: tuple[tuple[int, int], ...],
    allowed: dict[int, np.ndarray] | None = None,
) -> DPSolution:
    """Maximise the summed reward ``sum_{j=0}^{n} C_j(s_j)`` over paths of exactly n moves from ``start`` to ``goal``.

    Backward recursion ``V_n = C_n(L_f)`` (``-inf`` elsewhere),
    ``V_j(s) = C_j(s) + max_a V_{j+1}(s + a)``, moves off the grid excluded by a
    ``-inf`` border; the path is read forwards from ``start``. Ties go to the
    first action of ``actions``, so a plan is deterministic.

    Each V_j is stored flat on the grid padded by one ``-inf`` cell on every side
    (row length ``W = nx + 2``), so that a move ``(dx, dy)`` is the constant offset
    ``dy * W + dx`` and every step is a few contiguous 1-D ufunc calls; with all
    9 actions the max over them is separable (over dx, then over dy).

    A static reward table ``C`` is passed as ``np.broadcast_to(C, (n + 1,) + C.shape)`` (a view, no
    copy): the padded table is then written once, not once per step (the same numbers either way).

    :param rewards: (n+1, ny, nx) reward ``C_j`` of each grid cell at relative step ``j``, indexed
        ``[j, iy, ix]``; ``-inf`` marks a cell that may not be visited at that step (no NaN, no ``+inf``).
    :param start: ``(ix, iy)`` of s_0 (L_s for a whole mission).
    :param goal: ``(ix, iy)`` of s_n (L_f).
    :param actions: ``(dx, dy)`` moves in cells, hover included.
    :param allowed: optional ``{j: (ny, nx) bool}``: at relative step ``j`` only the True cells may be
        visited (a constraint of the smoothing, doc/model.md "Replanning the remainder").
    :raises InfeasibleMissionError: no path of n moves from ``start`` to ``goal`` through allowed cells.
    """
    rewards = np.asarray(rewards, dtype=np.float64)
    n_steps = rewards.shape[0] - 1
    ny, nx = rewards.shape[1:]
    width = nx + 2
    size = (ny + 2) * width
    allowed = allowed or {}
    padded = np.full((ny + 2, width), -np.inf)
    inner = padded[1:-1, 1:-1]
    flat_reward = padded.ravel()
    # A broadcast schedule holds one table for every step: the buffer holding it unmasked is kept
    # (without masks it is written once, before the loop).
    one_table = rewards.strides[0] == 0
    per_step = not one_table or bool(allowed)
    held_unmasked = False

    def load(j: int) -> None:
        """Write C_j (masked by ``allowed[j]``) into the interior of the padded row buffer."""
        nonlocal held_unmasked
        mask = allowed.get(j)
        if one_table and held_unmasked and mask is None:
            return
        inner[...] = rewards[j]
        if mask is not None:
            inner[~mask] = -np.inf
        held_unmasked = mask is None

    # Cells W+1 .. size-W-2 (first to last interior cell) are written each step; the border stays -inf
    # (border cells inside that range get reward -inf + finite = -inf).
    lo, hi = width + 1, size - width - 1
    values = np.full((n_steps + 1, size), -np.inf)
    load(n_steps)
    goal_flat = (goal[1] + 1) * width + goal[0] + 1
    values[n_steps, goal_flat] = flat_reward[goal_flat]
    offsets = [dy * width + dx for dx, dy in actions]
    separable = frozenset(actions) == _SQUARE
    rows = np.empty(size - 2)
    best = np.empty(hi - lo)
    for i in range(n_steps - 1, -1, -1):
        _best_next(values[i + 1], width, lo, hi, offsets, separable, rows, best)
        if per_step:
            load(i)
        np.add(flat_reward[lo:hi], best, out=values[i, lo:hi])
    here = (start[1] + 1) * width + start[0] + 1
    optimal_value = float(values[0, here])
    if not np.isfinite(optimal_value):
        raise InfeasibleMissionError(
            f"goal {list(goal)} is not reachable from start {list(start)} in exactly {n_steps} steps"
            + (" through the allowed cells" if allowed else "")
        )
    moves = np.asarray(actions, dtype=np.int64)
    step_offsets = np.asarray(offsets, dtype=np.int64)
    chosen = np.empty(n_steps, dtype=np.int64)
    flat_values = values.ravel()  # V_{i+1}(here + offset) at flat index (i + 1) * size + here + offset
    for i in range(n_steps):
        a = int(flat_values.take(step_offsets + ((i + 1) * size + here)).argmax())  # first best, in ``actions`` order
        chosen[i] = a
        here += offsets[a]
    cells = np.empty((n_steps + 1, 2), dtype=np.int64)
    cells[0] = start
    np.cumsum(moves[chosen], axis=0, out=cells[1:])
    cells[1:] += cells[0]
    return DPSolution(cells=cells, optimal_value=optimal_value)
