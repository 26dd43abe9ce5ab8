"""The decision grid: ``x_min + j * step`` for every j with the point inside the area (same in y)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .constants import TOLERANCE
from .errors import ScenarioError


@dataclass(frozen=True)
class Grid:
    """Grid points of the map frame, metres. Cell ``(ix, iy)`` is at ``(x0 + ix*step, y0 + iy*step)``.

    Flat point index is ``iy * nx + ix`` (x fastest), the order of :meth:`points`.
    """

    x0: float
    y0: float
    step: float
    nx: int
    ny: int

    @classmethod
    def from_area(cls, area: tuple[float, float, float, float], step: float) -> "Grid":
        x_min, y_min, x_max, y_max = area
        nx = int(math.floor((x_max - x_min) / step + TOLERANCE)) + 1
        ny = int(math.floor((y_max - y_min) / step + TOLERANCE)) + 1
        return cls(x_min, y_min, step, nx, ny)

    @property
    def size(self) -> int:
        return self.nx * self.ny

    def points(self) -> np.ndarray:
        """(ny * nx, 2) all grid points, m, x fastest."""
        xs = self.x0 + np.arange(self.nx) * self.step
        ys = self.y0 + np.arange(self.ny) * self.step
        gx, gy = np.meshgrid(xs, ys)
        return np.column_stack([gx.ravel(), gy.ravel()])

    def xy(self, cells: np.ndarray) -> np.ndarray:
        """(n, 2) positions in m of integer cells ``(ix, iy)`` (n, 2)."""
        cells = np.asarray(cells)
        return np.column_stack([self.x0 + cells[:, 0] * self.step, self.y0 + cells[:, 1] * self.step])

    def cell_of(self, point: tuple[float, float], what: str) -> tuple[int, int]:
        """``(ix, iy)`` of a grid point, or :class:`ScenarioError` naming ``what`` if it is none."""
        ix = _index(point[0], self.x0, self.step)
        iy = _index(point[1], self.y0, self.step)
        if ix is None or iy is None or not (0 <= ix < self.nx and 0 <= iy < self.ny):
            x_max = self.x0 + (self.nx - 1) * self.step
            y_max = self.y0 + (self.ny - 1) * self.step
            raise ScenarioError(
                f"{what} {list(point)} is not a grid point: expected (x0 + i*{self.step:g}, y0 + j*{self.step:g}) "
                f"within [{self.x0:g}, {x_max:g}] x [{self.y0:g}, {y_max:g}] m"
            )
        return ix, iy


def _index(value: float, origin: float, step: float) -> int | None:
    """j with ``origin + j * step == value`` to within TOLERANCE grid units, else None."""
    j = round((value - origin) / step)
    return int(j) if abs((value - origin) / step - j) <= TOLERANCE else None
