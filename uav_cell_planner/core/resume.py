"""Resuming a mission after a pilot took over: the rest replanned from where the vehicle is now.

A pilot (or another ground station, a failsafe) took the vehicle out of its mission at some point;
the project stopped commanding (doc/mavlink.md, "The real air"). When the user asks to resume, the
vehicle is somewhere else than the plan put it, hovering, with less time left. The rest of the mission
is planned from that state with the mission's own clock: its deadline T and its step times
``t_i = i delta`` do not change, so the vehicle still reaches the goal at T.

The **resume rule** (:func:`resume_switch`): the rest starts at the first step boundary ``t_i`` at or
after ``now + margin`` (the margin covers planning, the upload and the way to the rest's first item),
at the vehicle's position, from rest (velocity 0: it hovers in LOITER), in the grid cell nearest to it
(the DP's state s_i). The Bezier rest starts exactly at the vehicle (``Q_0 = Q_1 = p``); the raw DP rest
starts at that cell's point, which the vehicle flies to before the rest begins.

Times are mission times, s (0 at L_s, T at L_f); positions m, map frame (ENU).
"""
from __future__ import annotations

import math

import numpy as np

from .arguments import finite_number, finite_pair
from .constants import TOLERANCE
from .errors import InfeasibleRemainderError, ScenarioError
from .mission import Mission
from .planner import Planner
from .plans import RemainderPlan
from .replan_state import Switch


def nearest_cell(mission: Mission, xy_m: np.ndarray) -> tuple[int, int]:
    """``(ix, iy)`` of the grid point nearest to ``xy_m`` (m, map frame), clipped into the grid."""
    grid = mission.grid
    ix = int(np.clip(round((float(xy_m[0]) - grid.x0) / grid.step), 0, grid.nx - 1))
    iy = int(np.clip(round((float(xy_m[1]) - grid.y0) / grid.step), 0, grid.ny - 1))
    return ix, iy


def resume_switch(mission: Mission, now_s: float, margin_s: float, xy_m: np.ndarray | tuple[float, float]) -> Switch:
    """Where a resumed rest starts (the resume rule of the module docstring).

    :param now_s: mission time now, s.  :param margin_s: time the resume needs before the rest starts, s, >= 0.
    :param xy_m: (2,) the vehicle's position now, m, map frame.
    :raises InfeasibleRemainderError: the first step boundary is past T (the deadline cannot be met).
    :raises ScenarioError: a bad argument, named.
    """
    now = finite_number("now_s", now_s, "a finite number of seconds")
    margin = finite_number("margin_s", margin_s, "a finite number of seconds")
    if margin < 0:
        raise ScenarioError(f"margin_s must be >= 0 s, got {margin_s!r}")
    xy = finite_pair("xy_m", xy_m)
    step = max(0, math.ceil((now + margin) / mission.delta - TOLERANCE))
    if step >= mission.n_steps:
        raise InfeasibleRemainderError(
            f"resume refused: the rest could start at t = {step * mission.delta:g} s at the earliest (now "
            f"{now:.1f} s + margin {margin:g} s), at or past the deadline T = {mission.duration:g} s")
    return Switch(step=step, time_s=step * mission.delta, cell=nearest_cell(mission, xy), xy_m=xy,
                  velocity_mps=np.zeros(2))


def plan_resumed(planner: Planner, objective: str, smoothing: str, now_s: float, margin_s: float,
                 xy_m: np.ndarray | tuple[float, float], mission: Mission | None = None) -> RemainderPlan:
    """The optimal rest of ``planner``'s mission from the vehicle at ``xy_m`` hovering at mission time
    ``now_s`` (:func:`resume_switch`), to the goal at T.

    :param mission: per-plan changes as for :meth:`~.planner.Planner.plan` (default: the planner's).
    :raises InfeasibleRemainderError: named ``resume refused``: the goal cannot be reached by T from
        there (too little time left at v_max), or the rest could only start at T.
    :raises ScenarioError: a bad argument, named.
    """
    mission = mission or planner.mission
    switch = resume_switch(mission, now_s, margin_s, xy_m)
    try:
        return planner.plan_remainder(objective, from_step=switch.step, from_cell=switch.cell,
                                      start_velocity=switch.velocity_mps,
                                      start_xy=switch.xy_m if smoothing == "bezier" else None,
                                      smoothing=smoothing, mission=mission)
    except InfeasibleRemainderError as err:
        text = str(err).removesuffix("; keep the previous plan")
        raise InfeasibleRemainderError(f"resume refused: {text}: the deadline can no longer be met from "
                                       f"{[round(v, 1) for v in switch.xy_m.tolist()]} m") from None


__all__ = ["nearest_cell", "plan_resumed", "resume_switch"]
