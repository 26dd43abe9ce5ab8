"""The mission: everything of a scenario but the UE and MBS positions.

All lengths are metres in the local ENU ``map`` frame (x east, y north),
heights are above ground, times are seconds, powers dBm, the carrier MHz.
Field names are the scenario-file keys of doc/model.md with nested keys joined by
``_`` (``uav: {height}`` -> ``uav_height``), which are also the ROS parameter
names of the planner node.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from .constants import TOLERANCE
from .errors import InfeasibleMissionError, ScenarioError
from .actions import available_actions, min_steps
from .grid import Grid
from .radio import check_link_budget


@dataclass(frozen=True)
class Mission:
    """Mission parameters, defaults from the paper's numerical section (doc/model.md).

    :param area: ``(x_min, y_min, x_max, y_max)`` of the square area, m, map frame.
    :param grid_step: spacing of the decision grid, m.
    :param start: L_s, ``(x, y)`` m; must be a grid point.
    :param goal: L_f, ``(x, y)`` m; must be a grid point.
    :param duration: T, the mission deadline, s; a multiple of ``delta``.
    :param delta: decision interval, s.
    :param v_max: UAV speed limit, m/s.
    :param carrier_mhz: carrier frequency f_c, MHz.
    :param uav_height: UAV flight height H, m above ground.
    :param uav_power_dbm: UAV transmit power, dBm.
    :param mbs_height: MBS antenna height, m.
    :param mbs_power_dbm: MBS transmit power, dBm.
    :param ue_height: UE height, m.
    :param outage_threshold: a UE is in outage below this rate, bps/Hz.
    """

    area: tuple[float, float, float, float] = (0.0, 0.0, 1000.0, 1000.0)
    grid_step: float = 100.0
    start: tuple[float, float] = (0.0, 0.0)
    goal: tuple[float, float] = (1000.0, 1000.0)
    duration: float = 240.0
    delta: float = 8.0
    v_max: float = 17.7
    carrier_mhz: float = 1500.0
    uav_height: float = 120.0
    uav_power_dbm: float = 30.0
    mbs_height: float = 30.0
    mbs_power_dbm: float = 46.0
    ue_height: float = 2.0
    outage_threshold: float = 0.05

    def __post_init__(self) -> None:
        # Normalise tuples to floats so that equal missions compare and hash equal.
        object.__setattr__(self, "area", _float_tuple("area", self.area, 4))
        object.__setattr__(self, "start", _float_tuple("start", self.start, 2))
        object.__setattr__(self, "goal", _float_tuple("goal", self.goal, 2))
        for name in _SCALARS:
            object.__setattr__(self, name, _finite_float(name, getattr(self, name)))
        _validate(self)

    @property
    def n_steps(self) -> int:
        """N = T / delta, the number of decision steps."""
        return int(round(self.duration / self.delta))

    @property
    def grid(self) -> Grid:
        """The decision grid of this mission."""
        return Grid.from_area(self.area, self.grid_step)

    def replace(self, **changes: Any) -> "Mission":
        """A validated copy with ``changes`` applied (raises :class:`ScenarioError`)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Flat dictionary of the fields (tuples as lists), e.g. for ROS parameters or JSON."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

    def planner_key(self) -> tuple[tuple[str, Any], ...]:
        """The fields a :class:`~uav_cell_planner.core.Planner` is built for (all but :data:`PER_PLAN_FIELDS`).

        Two missions with equal keys can share one Planner (radio model, reward tables, outage
        threshold of its evaluation); hashable, for caches.
        """
        return tuple((f.name, getattr(self, f.name)) for f in dataclasses.fields(self)
                     if f.name not in PER_PLAN_FIELDS)

    def planner_changes(self, other: "Mission") -> list[str]:
        """Names of the fields outside :data:`PER_PLAN_FIELDS` in which ``other`` differs (they need a new Planner)."""
        return [name for (name, mine), (_, theirs) in zip(self.planner_key(), other.planner_key()) if mine != theirs]


#: Mission fields that :meth:`Planner.plan(mission=...) <uav_cell_planner.core.Planner.plan>` may change on
#: the same Planner (they only change the dynamic programme); every other field (area, grid, radio,
#: outage threshold) needs a new Planner. The one definition: the node and ``--check`` use it too.
PER_PLAN_FIELDS: tuple[str, ...] = ("duration", "delta", "v_max", "start", "goal")


_SCALARS = (
    "grid_step", "duration", "delta", "v_max", "carrier_mhz", "uav_height", "uav_power_dbm",
    "mbs_height", "mbs_power_dbm", "ue_height", "outage_threshold",
)


def _finite_float(name: str, value: Any) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ScenarioError(f"{name} must be a number, got {value!r}") from None
    if isinstance(value, bool) or not math.isfinite(number):
        raise ScenarioError(f"{name} must be a finite number, got {value!r}")
    return number


def _float_tuple(name: str, value: Any, length: int) -> tuple[float, ...]:
    try:
        items = list(value)
    except TypeError:
        raise ScenarioError(f"{name} must be a list of {length} numbers, got {value!r}") from None
    if len(items) != length:
        raise ScenarioError(f"{name} must be a list of {length} numbers, got {value!r}")
    return tuple(_finite_float(name, v) for v in items)


#: Largest dynamic programme a Mission may need: (N + 1) steps x grid cells values (float64, 160 MB,
#: and as many back-pointers). A larger one is refused with its size instead of exhausting memory.
MAX_DP_VALUES = 20_000_000


def _validate(m: Mission) -> None:
    x_min, y_min, x_max, y_max = m.area
    if not (x_max > x_min and y_max > y_min):
        raise ScenarioError(f"area must be [x_min, y_min, x_max, y_max] with x_max > x_min and y_max > y_min, got {list(m.area)}")
    for name in ("grid_step", "delta", "duration", "carrier_mhz", "uav_height", "mbs_height", "ue_height"):
        if getattr(m, name) <= 0:
            raise ScenarioError(f"{name} must be > 0, got {getattr(m, name)!r}")
    if m.v_max < 0:
        raise ScenarioError(f"v_max must be >= 0 m/s, got {m.v_max!r}")
    if m.outage_threshold < 0:
        raise ScenarioError(f"outage_threshold must be >= 0 bps/Hz, got {m.outage_threshold!r}")
    for name in ("uav_height", "mbs_height"):
        if getattr(m, name) <= m.ue_height:
            raise ScenarioError(
                f"{name} must be above ue_height ({m.ue_height:g} m) for the Hata model, got {getattr(m, name)!r}"
            )
    ratio = m.duration / m.delta
    if abs(ratio - round(ratio)) > TOLERANCE:
        raise ScenarioError(f"duration {m.duration:g} s is not a multiple of delta {m.delta:g} s")
    grid = m.grid
    check_reachable(m, grid.cell_of(m.start, "start"), grid.cell_of(m.goal, "goal"))
    size = (m.n_steps + 1) * grid.nx * grid.ny
    if size > MAX_DP_VALUES:
        raise ScenarioError(
            f"mission too large to plan: {_count(m.n_steps + 1)} steps (duration / delta + 1) x {_count(grid.nx)} x "
            f"{_count(grid.ny)} cells (area / grid_step) = {_count(size)} values, more than {MAX_DP_VALUES:.3g}; "
            "use a larger delta or grid_step, a shorter duration or a smaller area")
    check_link_budget(m)


def _count(n: int) -> str:
    """``n`` for a message: exact when short, else ``~1e<digits>`` (also past float's range)."""
    return str(n) if n < 10**9 else f"~1e{len(str(n)) - 1}"


def check_reachable(m: Mission, start: tuple[int, int], goal: tuple[int, int]) -> None:
    """Raise :class:`InfeasibleMissionError` unless the goal is reachable in exactly N steps."""
    actions = available_actions(m)
    needed = min_steps(actions, start, goal)
    if needed is None:
        step_m = m.v_max * m.delta
        raise InfeasibleMissionError(
            f"mission infeasible: goal {list(m.goal)} cannot be reached from start {list(m.start)} in any "
            f"duration: at v_max {m.v_max:g} m/s the UAV flies {step_m:g} m per decision interval of "
            f"{m.delta:g} s, less than the grid step {m.grid_step:g} m, so no move is possible"
        )
    if needed > m.n_steps:
        raise InfeasibleMissionError(
            f"mission infeasible: duration {m.duration:g} s ({m.n_steps} steps of {m.delta:g} s) is shorter than "
            f"the minimum {needed * m.delta:g} s ({needed} steps) from start {list(m.start)} to goal "
            f"{list(m.goal)} at v_max {m.v_max:g} m/s"
        )


def minimum_steps(m: Mission) -> int | None:
    """Fewest decision steps from start to goal with the mission's actions (None: unreachable)."""
    grid = m.grid
    return min_steps(available_actions(m), grid.cell_of(m.start, "start"), grid.cell_of(m.goal, "goal"))


#: The defaults of doc/model.md, the single source for every adapter.
DEFAULT_MISSION = Mission()
