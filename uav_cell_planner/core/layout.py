"""UE and MBS positions, their validation, and seeded random layouts."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ScenarioError
from .constants import TOLERANCE
from .mission import Mission


@dataclass(frozen=True, eq=False)
class Layout:
    """Positions of the network, map frame, metres.

    :param mbs_xy: ``(M, 2)`` macro base station positions, in transmitter order.
    :param ue_xy: ``(K, 2)`` user equipment positions.
    """

    mbs_xy: np.ndarray
    ue_xy: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "mbs_xy", _positions("mbs positions", self.mbs_xy))
        object.__setattr__(self, "ue_xy", _positions("ue positions", self.ue_xy))

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, Layout)
            and np.array_equal(self.mbs_xy, other.mbs_xy)
            and np.array_equal(self.ue_xy, other.ue_xy)
        )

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
