"""Time-varying rewards C_j(s) of moving UEs (doc/model.md, "Moving UEs"): snapshots, reachability, tables.

A reward schedule holds, per objective, one reward row per *snapshot*: the UE positions predicted by
the motion model at the snapshot time ``tau_b``. Step ``j`` (mission time ``j * delta``) uses snapshot
``b(j) = j // r`` with ``r = period_steps``, and ``tau_b = (b r + (r - 1) / 2) delta`` (the middle of the
steps it serves), so ``r = 1`` is exact: ``tau_j = j delta``. Rows are filled lazily and only at the
cells a DP can visit (:func:`reachable`), each snapshot in cache-sized blocks of positions, all the
objectives of a block sharing one rate computation; the memory is ``O(snapshots x cells)`` floats,
never ``snapshots x cells x UEs``.

With a cell stride ``c > 1`` a snapshot is computed only at the *knot* cells, every c-th column and row
(and the last), and a cell between knots gets the bilinear interpolation of its four knots (the
rewards of one UE layout vary smoothly over the UAV's position at its height); ``c = 1`` computes
every cell, exactly as before.
"""
from __future__ import annotations

import math
from typing import Iterable

import numpy as np

from .errors import ScenarioError
from .grid import Grid
from .layout import Layout
from .mission import Mission
from .objectives import check_objective, reward_table
from .radio import RadioModel


def step_distance(actions: tuple[tuple[int, int], ...], grid: Grid, cell: tuple[int, int]) -> np.ndarray:
    """(ny, nx) fewest moves from ``cell`` to every cell with ``actions`` (hover included); ``inf``: never.

    Chebyshev distance with diagonals, Manhattan with axis moves only, 0 at ``cell`` and ``inf``
    elsewhere with hover alone (the rule of :func:`~.actions.min_steps`; the grid is a rectangle,
    so these distances are reachable on it).
    """
    dx = np.abs(np.arange(grid.nx) - cell[0])[None, :]
    dy = np.abs(np.arange(grid.ny) - cell[1])[:, None]
    if (1, 1) in actions:
        return np.maximum(dx, dy).astype(np.float64)
    if (1, 0) in actions:
        return (dx + dy).astype(np.float64)
    out = np.full((grid.ny, grid.nx), np.inf)
    out[cell[1], cell[0]] = 0.0
    return out


def reachable(
    actions: tuple[tuple[int, int], ...], grid: Grid, start: tuple[int, int], goal: tuple[int, int], n_steps: int
) -> np.ndarray:
    """(n+1, ny, nx) bool: cell ``s`` at relative step ``j`` lies on some path of n moves from ``start`` to ``goal``.

    ``d(start, s) <= j`` and ``d(s, goal) <= n - j``; the DP's values at the other cells never reach its path.
    """
    j = np.arange(n_steps + 1, dtype=np.float64)[:, None, None]
    return (step_distance(actions, grid, start)[None] <= j) & (step_distance(actions, grid, goal)[None] <= n_steps - j)


class RewardSchedule:
    """Lazily filled time-varying reward rows of one layout and one step timing.

    :param mission: the mission (grid, radio, ``delta``, ``n_steps``).
    :param layout: the moving layout (positions at ``layout.time_s``, velocities).
    :param period_steps: r, steps per snapshot (1: a snapshot per step, exact).
    :param cell_stride: c, grid cells between the knots a snapshot is computed at (1: every cell, exact).
    """

    def __init__(self, mission: Mission, layout: Layout, period_steps: int = 1, cell_stride: int = 1) -> None:
        self.mission = mission
        self.layout = layout
        self.period_steps = check_period(period_steps)
        self.cell_stride = check_stride(cell_stride)
        self.grid = mission.grid
        r = self.period_steps
        self.n_snapshots = math.ceil((mission.n_steps + 1) / r)
        #: (B,) mission time of each snapshot, s.
        self.times_s = (np.arange(self.n_snapshots) * r + (r - 1) / 2.0) * mission.delta
        #: (N+1,) snapshot index of every step.
        self.snapshot_of_step = np.arange(mission.n_steps + 1) // r
        self._x_axis = _Knots(self.grid.nx, self.cell_stride)
        self._y_axis = _Knots(self.grid.ny, self.cell_stride)
        #: (Q, 2) positions of the knot cells (every cell with c = 1), m, row-major as the grid's.
        self._points = self.grid.points().reshape(self.grid.ny, self.grid.nx, 2)[
            np.ix_(self._y_axis.knots, self._x_axis.knots)].reshape(-1, 2)
        self._tables: dict[str, np.ndarray] = {}
        self._done: dict[str, np.ndarray] = {}
        #: Snapshot-cell pairs whose rates were computed (for the benchmarks).
        self.computed_pairs = 0

    def radio_at(self, t_s: float) -> RadioModel:
        """The radio model with the UEs where the motion model puts them at mission time ``t_s``."""
        ue = self.layout.ue_positions_at(t_s, self.mission.area)
        return RadioModel(self.mission, Layout(mbs_xy=self.layout.mbs_xy, ue_xy=ue))

    def fill(self, objectives: Iterable[str], needed_steps: np.ndarray, first_step: int = 0) -> None:
        """Compute the rows of ``objectives`` at the cells ``needed_steps`` (n+1, P) marks for steps first_step..

        Cells already computed for every one of ``objectives`` are skipped.
        """
        names = [check_objective(o) for o in objectives]
        n_cells = self._points.shape[0]
        for name in names:
            if name not in self._tables:
                self._tables[name] = np.full((self.n_snapshots, n_cells), np.nan)
                self._done[name] = np.zeros((self.n_snapshots, n_cells), dtype=bool)
        needed_steps = needed_steps.reshape(needed_steps.shape[0], self.grid.size)
        snapshots = self.snapshot_of_step[first_step:first_step + needed_steps.shape[0]]
        needed_cells = np.zeros((self.n_snapshots, self.grid.size), dtype=bool)
        for k in range(self.period_steps):  # a snapshot serves the union of its steps' cells
            needed_cells[snapshots[k::self.period_steps]] |= needed_steps[k::self.period_steps]
        needed = self._knots_needed(needed_cells.reshape(self.n_snapshots, self.grid.ny, self.grid.nx))
        done = self._done[names[0]].copy()
        for name in names[1:]:
            done &= self._done[name]
        missing = needed & ~done
        for b in np.flatnonzero(missing.any(axis=1)):
            cells = np.flatnonzero(missing[b])
            tables = reward_table(self.radio_at(float(self.times_s[b])), self._points[cells], names)
            for name in names:
                self._tables[name][b, cells] = tables[name]
                self._done[name][b, cells] = True
            self.computed_pairs += cells.size

    def steps(self, objective: str, first_step: int, alive: np.ndarray) -> np.ndarray:
        """(n+1, ny, nx) ``C_j`` for steps first_step..first_step+n, ``-inf`` outside ``alive`` (n+1, ny, nx).

        The rows at ``alive`` must have been filled (:meth:`fill`).
        """
        n1 = alive.shape[0]
        snapshots = self.snapshot_of_step[first_step:first_step + n1]
        if self.cell_stride > 1:  # interpolate each snapshot once, then give every step its snapshot's
            used, of_step = np.unique(snapshots, return_inverse=True)
            rows = self._interpolated(self._tables[objective][used])[of_step]
        else:
            rows = self._tables[objective][snapshots]
        flat_alive = alive.reshape(n1, -1)
        out = np.where(flat_alive, rows, -np.inf)
        if np.isnan(out).any():  # a programming error, never user input
            raise RuntimeError("reward schedule used before it was filled")
        return out.reshape(alive.shape)

    def _knots_needed(self, cells: np.ndarray) -> np.ndarray:
        """(n, Q) knots the interpolation of the (n, ny, nx) marked cells reads (the cells themselves if c = 1)."""
        if self.cell_stride == 1:
            return cells.reshape(cells.shape[0], -1)
        x, y = self._x_axis, self._y_axis
        n, n_knots = cells.shape[0], y.knots.size * x.knots.size
        step, iy, ix = np.nonzero(cells)
        read = [step * n_knots + ky[iy] * x.knots.size + kx[ix] for ky in (y.below, y.above) for kx in (x.below, x.above)]
        counts: np.ndarray = np.bincount(np.concatenate(read), minlength=n * n_knots)
        return (counts > 0).reshape(n, n_knots)

    def _interpolated(self, rows: np.ndarray) -> np.ndarray:
        """(n, ny * nx) bilinear interpolation of (n, Q) knot rows (NaN where a knot read is unfilled)."""
        x, y = self._x_axis, self._y_axis
        knots = rows.reshape(rows.shape[0], y.knots.size, x.knots.size)
        along_x = knots[:, :, x.below] * (1.0 - x.weight) + knots[:, :, x.above] * x.weight
        both: np.ndarray = along_x[:, y.below, :] * (1.0 - y.weight)[:, None] + along_x[:, y.above, :] * y.weight[:, None]
        return both.reshape(rows.shape[0], -1)

    def full(self, objective: str, first_step: int = 0) -> np.ndarray:
        """(N+1-first_step, ny, nx) ``C_j`` at every cell (fills what is missing)."""
        n1 = self.mission.n_steps + 1 - first_step
        everything = np.ones((n1, self.grid.ny, self.grid.nx), dtype=bool)
        self.fill([objective], everything, first_step)
        return self.steps(objective, first_step, everything)


class _Knots:
    """The knots of one grid axis of ``n`` cells every ``stride`` cells (and the last one), and for each
    cell the knots below and above it with the weight of the one above (linear interpolation)."""

    def __init__(self, n: int, stride: int) -> None:
        #: (K,) cell indices of the knots.
        self.knots = np.unique(np.r_[np.arange(0, n, stride), n - 1])
        cell = np.arange(n)
        #: (n,) index (into knots) of the knot at or below each cell, and of the one above.
        self.below = np.clip(np.searchsorted(self.knots, cell, side="right") - 1, 0, max(0, self.knots.size - 2))
        self.above = np.minimum(self.below + 1, self.knots.size - 1)
        span = self.knots[self.above] - self.knots[self.below]
        #: (n,) weight of the knot above: 0 at a knot, so a knot cell is its own value exactly.
        self.weight = np.where(span > 0, (cell - self.knots[self.below]) / np.maximum(span, 1), 0.0)


def check_stride(cell_stride: object) -> int:
    """``cell_stride`` as an int >= 1, or :class:`ScenarioError` naming it."""
    return _at_least_one(cell_stride, "cell_stride (grid cells between the reward knots)")


def check_period(period_steps: object) -> int:
    """``period_steps`` as an int >= 1, or :class:`ScenarioError` naming it."""
    return _at_least_one(period_steps, "period_steps (steps per reward snapshot)")


def _at_least_one(value: object, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ScenarioError(f"{what} must be an integer >= 1, got {value!r}")
    return int(value)
