"""Plan -> the mission uploaded for it: timed for a point mass, or built for a vehicle's limits.

:func:`build_for_plan` is the one place that decides which mission a plan becomes (used by
:class:`~.session.VehicleSession`, hence by ``uav-cell-mission`` and the planner node alike):

- ``auto`` (the default of the CLI and the node): ``vehicle`` where the vehicle reports its
  waypoint limits, else ``point_mass`` (:func:`kind_for`; the session says why);
- ``point_mass``: :func:`~.mission.mission_from_plan` (speeds change at once; no limits needed);
- ``vehicle``: :func:`flyable_for` (:class:`~.flyable.FlyableMission`, refused by
  :class:`~.flyable.MissionRefused` before anything is sent when the vehicle cannot fly it on
  time), padded with spare items so that a rest replanned in flight fits over its tail; a
  remainder plan (``first_step`` > 0) becomes :func:`~.flyable.continue_mission` of the mission
  flying now, or, ``resume``d after a pilot took over (:mod:`uav_cell_planner.core.resume`), a
  mission of its own that starts where the vehicle hovers (no run-up); a point-mass mission is of
  a whole plan only.

Map frame (ENU, m, origin at :class:`~.geodesy.GeoOrigin`), mission clock (s, 0 at L_s).
"""
from __future__ import annotations

from dataclasses import dataclass

from ..core import Plan, sample_times
from .flyable import (DEFAULT_ARRIVAL_TOLERANCE, DEFAULT_FLY_TOLERANCE_M, FlyableMission, build_flyable_mission,
                      continue_mission, pad_mission)
from .geodesy import DEFAULT_ORIGIN, GeoOrigin
from .limits import VehicleLimits
from .mission import DEFAULT_TOLERANCE_M, BuiltMission, mission_from_plan

#: Sampling of the smoothed plan the mission is built from and the loop tracks, s.
REFERENCE_PERIOD_S = 0.5
#: The kinds of mission a plan is uploaded as.
MISSION_KINDS = ("auto", "point_mass", "vehicle")


def reference_of(plan: Plan):
    """The timed trajectory a flight follows, from the plan's first step (0, or a remainder's switch
    step) to T: the smoothed plan every 0.5 s, or the raw DP legs."""
    t0 = plan.start_time_s
    period = plan.mission.delta if plan.smoothing == "none" else REFERENCE_PERIOD_S
    return plan.trajectory(t0 + sample_times(plan.mission.duration - t0, period))


def flyable_for(plan: Plan, origin: GeoOrigin, limits: VehicleLimits, tolerance_m: float = DEFAULT_FLY_TOLERANCE_M,
                home_item: bool = True, legs: str = "auto", holds: bool = True,
                arrival_tolerance: float = DEFAULT_ARRIVAL_TOLERANCE, blend_corners: float = 0.0,
                spline_accel: float = 0.0) -> FlyableMission:
    """The :class:`FlyableMission` of ``plan`` for a vehicle with ``limits`` (raises MissionRefused).

    :param holds: hovers as holds (a mission that flies without the closed loop); the closed loop
        flies it without holds and pauses the mission on the clock instead.
    :param spline_accel: spline legs' speed items timed for this fraction of ``limits.accel_mps2``
        (:func:`~.flyable.spline_item_speeds`); 0: leg averages.

    A remainder plan (``first_step`` > 0, uploaded in flight) has no run-up: its first item is
    where the vehicle will be at the switch step.
    """
    return build_flyable_mission(reference_of(plan), origin, plan.mission.uav_height, limits,
                                 smooth=plan.smoothing != "none", tolerance_m=tolerance_m, home_item=home_item,
                                 legs=legs, holds=holds, run_up=plan.first_step == 0,
                                 arrival_tolerance=arrival_tolerance, blend_corners=blend_corners,
                                 spline_accel_mps2=spline_accel * limits.accel_mps2)


@dataclass(frozen=True)
class BuildOptions:
    """How plans become missions.

    :param kind: ``auto``, ``point_mass`` or ``vehicle`` (:data:`MISSION_KINDS`).
    :param origin: geodetic anchor of the map frame.
    :param home_item: item 0 is home (ArduPilot's convention).
    :param tolerance_m: point mass: largest distance of the mission from the plan when merging legs, m.
    :param fly_tolerance_m: vehicle: space-time simplification tolerance, m.
    :param legs: vehicle: ``auto``, ``spline`` or ``waypoint`` legs.
    :param holds: vehicle: hovers as holds even for the raw DP path (flown without the closed
        loop); a smoothed plan always has its holds (:func:`holds_for`).
    :param spare_factor: vehicle: upload this many times the mission's items (spare copies of its
        last waypoint), room for a rest written over the tail in flight; 1: none.
    :param arrival_tolerance: vehicle: fraction of T the vehicle-timed arrival may be late.
    :param blend_corners: vehicle, straight legs, > 0: acceptance radii for turning at speed with this
        fraction of the waypoint acceleration (:func:`~.flyable.blend_radii`; the autopilot decides:
        :attr:`~.autopilot.Autopilot.turn_accel_scale`); 0: none.
    :param spline_accel: vehicle, spline legs, > 0: their speed items timed for this fraction of the
        waypoint acceleration (the autopilot decides: :attr:`~.autopilot.Autopilot.spline_accel_scale`);
        0: leg averages.
    :param cut_legs: vehicle: a rest written in flight cuts the leg it begins on (the autopilot
        decides: :attr:`~.autopilot.Autopilot.cuts_legs`; :func:`~.flyable.continue_mission`).
    """

    kind: str = "vehicle"
    origin: GeoOrigin = DEFAULT_ORIGIN
    home_item: bool = True
    tolerance_m: float = DEFAULT_TOLERANCE_M
    fly_tolerance_m: float = DEFAULT_FLY_TOLERANCE_M
    legs: str = "auto"
    holds: bool = False
    spare_factor: int = 1
    arrival_tolerance: float = DEFAULT_ARRIVAL_TOLERANCE
    blend_corners: float = 0.0
    spline_accel: float = 0.0
    cut_legs: bool = False

    def __post_init__(self) -> None:
        if self.kind not in MISSION_KINDS:
            raise ValueError(f"mission kind must be one of {', '.join(MISSION_KINDS)}, got {self.kind!r}")
        if not (isinstance(self.spare_factor, int) and self.spare_factor >= 1):
            raise ValueError(f"spare_factor must be an int >= 1, got {self.spare_factor!r}")


def holds_for(plan: Plan, options: BuildOptions) -> bool:
    """Whether the vehicle-timed mission of ``plan`` hovers by holds of its own.

    A smoothed plan always does: the closed loop then corrects only its speed, and the vehicle
    hovers where the plan hovers by itself, through a telemetry outage too (measured on ArduCopter
    SITL, T = 240 s, a 20 s outage at t = 43 s: without holds the vehicle flew through the hover and
    stayed 122 m (median) off the plan; with them +0.8 s and a few metres). The raw DP path is held
    only without the closed loop (``options.holds``); with it the loop pauses it on the clock, which
    flies its corners on time.
    """
    return options.holds or plan.smoothing != "none"


def kind_for(kind: str, limits: VehicleLimits | None) -> str:
    """The mission kind that ``kind`` means for a vehicle that reported ``limits`` (None: it did not):
    ``auto`` is the vehicle-timed mission, which a ground station's "Start Mission" flies on time
    (measured on ArduCopter SITL: within 1.3 % of T, where the point-mass mission took +25 %), and
    the point-mass one only where there are no limits to time it with."""
    if kind == "auto":
        return "vehicle" if limits is not None else "point_mass"
    return kind


def build_for_plan(plan: Plan, options: BuildOptions, limits: VehicleLimits | None = None,
                   flying: FlyableMission | None = None, resume: bool = False) -> BuiltMission | FlyableMission:
    """The mission of ``plan`` (see the module docstring).

    :param limits: the vehicle's limits (needed for ``vehicle``).
    :param flying: the mission flying now (needed for a remainder plan of ``vehicle``).
    :param resume: ``plan`` is a resumed rest (no flight runs): a vehicle-timed mission of its own,
        its first item where the rest starts.
    :raises MissionRefused: the vehicle cannot fly it on time (names the limit).
    :raises ValueError: no limits, a remainder without a flight, or a plan that makes no mission.
    """
    if resume and (plan.first_step == 0 or kind_for(options.kind, limits) == "point_mass"):
        raise ValueError("a resumed mission is the vehicle-timed rest of a mission (it needs the vehicle's limits)")
    if kind_for(options.kind, limits) == "point_mass":
        return mission_from_plan(plan, options.origin, tolerance_m=options.tolerance_m, home_item=options.home_item)
    if limits is None:
        raise ValueError("a vehicle-timed mission needs the vehicle's limits")
    if plan.first_step > 0 and not resume:
        if flying is None:
            raise ValueError("the rest of a mission, but no flight is running")
        return continue_mission(flying, reference_of(plan), options.origin, keep_until_s=plan.start_time_s,
                                smooth=plan.smoothing != "none", tolerance_m=options.fly_tolerance_m,
                                legs=options.legs, holds=holds_for(plan, options),
                                blend_corners=options.blend_corners,
                                spline_accel_mps2=options.spline_accel * limits.accel_mps2,
                                cut_leg=options.cut_legs)
    mission = flyable_for(plan, options.origin, limits, options.fly_tolerance_m, options.home_item, options.legs,
                          holds=holds_for(plan, options), arrival_tolerance=options.arrival_tolerance,
                          blend_corners=options.blend_corners, spline_accel=options.spline_accel)
    if options.spare_factor > 1:
        mission = pad_mission(mission, options.spare_factor * len(mission.items))
    return mission
