"""Plan -> a mission built for the vehicle on the link -> uploaded, verified -> (optionally) flown.

The one sequence behind ``uav-cell-mission --fly`` (and ``--vehicle-timing``), no ROS:

1. open a :class:`~.link.VehicleLink`, wait for the autopilot, read its waypoint limits;
2. build the :class:`~.flyable.FlyableMission` (refused by :class:`~.flyable.MissionRefused`
   before anything is sent when the vehicle cannot fly it on time);
3. upload it over the same link and verify it by reading it back;
4. with ``fly``: :func:`~.flight.prepare_flight` then :func:`~.flight.fly_on_schedule`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from ..core import Plan, sample_times
from .flight import FlightOptions, FlightReport, fly_on_schedule, hold_position, prepare_flight
from .flyable import DEFAULT_ARRIVAL_TOLERANCE, DEFAULT_FLY_TOLERANCE_M, FlyableMission, build_flyable_mission
from .geodesy import GeoOrigin
from .limits import VehicleLimits, read_limits
from .link import VehicleLink
from .transfer import MissionTransfer, UploadResult

#: Sampling of the smoothed plan the mission is built from and the loop tracks, s.
REFERENCE_PERIOD_S = 0.5


def reference_of(plan: Plan):
    """The timed trajectory a flight follows, from the plan's first step (0, or a remainder's switch
    step) to T: the smoothed plan every 0.5 s, or the raw DP legs."""
    t0 = plan.start_time_s
    period = plan.mission.delta if plan.smoothing == "none" else REFERENCE_PERIOD_S
    return plan.trajectory(t0 + sample_times(plan.mission.duration - t0, period))


def flyable_for(plan: Plan, origin: GeoOrigin, limits: VehicleLimits, tolerance_m: float = DEFAULT_FLY_TOLERANCE_M,
                home_item: bool = True, legs: str = "auto", holds: bool = True,
                arrival_tolerance: float = DEFAULT_ARRIVAL_TOLERANCE) -> FlyableMission:
    """The :class:`FlyableMission` of ``plan`` for a vehicle with ``limits`` (raises MissionRefused).

    :param holds: hovers as holds (a mission that flies without the closed loop); the closed loop
        flies it without holds and pauses the mission on the clock instead.

    A remainder plan (``first_step`` > 0, uploaded in flight) has no run-up: its first item is
    where the vehicle will be at the switch step.
    """
    return build_flyable_mission(reference_of(plan), origin, plan.mission.uav_height, limits,
                                 smooth=plan.smoothing != "none", tolerance_m=tolerance_m, home_item=home_item,
                                 legs=legs, holds=holds, run_up=plan.first_step == 0,
                                 arrival_tolerance=arrival_tolerance)


@dataclass
class VehicleRun:
    """What :func:`run_on_vehicle` did: ``limits`` read, ``mission`` built, ``upload`` result, ``report`` of the flight."""

    limits: VehicleLimits | None = None
    mission: FlyableMission | None = None
    upload: UploadResult | None = None
    report: FlightReport | None = None


def run_on_vehicle(url: str, plan: Plan, origin: GeoOrigin, *, fly: bool, tolerance_m: float = DEFAULT_FLY_TOLERANCE_M,
                   home_item: bool = True, legs: str = "auto", heartbeat_timeout_s: float = 3.0,
                   options: FlightOptions = FlightOptions(), upload_options: dict | None = None,
                   on_built: Callable[[FlyableMission], None] = lambda m: None,
                   log: Callable[[str], None] = lambda s: None, run: VehicleRun | None = None,
                   signing_key: bytes | None = None) -> VehicleRun:
    """Steps 1-4 of the module docstring. Fills and returns ``run`` as it goes (so a caller that
    catches an error still sees what was done).

    :param signing_key: MAVLink 2 signing key of the whole link (see :class:`~.link.VehicleLink`), or None.
    :raises LinkError: no link or no autopilot; :raises MissionRefused: the vehicle cannot fly it;
    :raises FlightError: the flight could not start or go on (the vehicle is left in LOITER).
    """
    run = run or VehicleRun()
    with VehicleLink(url, signing_key=signing_key) as link:
        telemetry = link.wait_heartbeat(heartbeat_timeout_s)
        run.limits = read_limits(link, telemetry.autopilot)
        log(f"vehicle limits ({run.limits.source}): speed {run.limits.speed_mps:g} m/s, accel "
            f"{run.limits.accel_mps2:g} m/s^2, jerk {run.limits.jerk_mps3:g} m/s^3")
        run.mission = flyable_for(plan, origin, run.limits, tolerance_m, home_item, legs,
                                  holds=not (fly and options.closed_loop), arrival_tolerance=options.arrival_tolerance)
        on_built(run.mission)
        with link.channel() as channel:
            run.upload = MissionTransfer(channel, run.mission.items, home_item=home_item,
                                         target_system=telemetry.target[0], target_component=telemetry.target[1],
                                         target_heard=True, **(upload_options or {})).run()
        log(f"upload: {run.upload.status.value}: {run.upload.message}")
        if not (fly and run.upload.ok):
            return run
        try:
            prepare_flight(link, run.mission, origin, options, log=log)
            run.report = fly_on_schedule(link, run.mission, origin, plan.mission.v_max, options, log=log)
        except BaseException:
            if link.telemetry().armed:
                hold_position(link)  # never leave the vehicle in AUTO or GUIDED unattended
            raise
    return run
