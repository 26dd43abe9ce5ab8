"""``uav-cell-mission``: plan a scenario, build its timed MAVLink mission and upload it, verified;
with ``--fly``, fly it on schedule with the closed loop. A thin user of
:class:`~uav_cell_planner.mavlink.session.VehicleSession` (the planner node's vehicle adapter runs
the same).

Exit codes: 0 only when the autopilot accepted the mission and the read-back matched (and, with
``--fly``, the flight ended at the goal); 1 a named upload failure; 2 a user error (bad scenario,
URL or option); 3 the vehicle cannot fly the plan on time (the limit is named, nothing is
uploaded, or it holds an item the autopilot rejects); 4 the flight could not start or go on (the
reason is named; the vehicle is left holding its position: ArduCopter LOITER, PX4 AUTO.LOITER);
130 Ctrl-C (the vehicle is left holding its position). ArduCopter or PX4 is read from the
vehicle's heartbeat (:mod:`uav_cell_planner.mavlink.autopilot`).

A flight a pilot took over (``OVERRIDDEN``) prints the vehicle time of its mission clock's 0;
``--fly --resume-clock S`` then resumes it (:mod:`uav_cell_planner.core.resume`): the rest is
replanned from where the vehicle hovers now with the time left, uploaded, verified and flown to
the goal at T, or refused by name (exit 3) when the deadline can no longer be met.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass
from typing import Callable

from ..core import InfeasibleRemainderError, Plan, Planner
from ..mavlink.build import MISSION_KINDS, BuildOptions, build_for_plan
from ..mavlink.geodesy import DEFAULT_ORIGIN, GeoOrigin
from ..mavlink.mission import DEFAULT_TOLERANCE_M, BuiltMission
from ..mavlink.qgc_plan import write_plan
from ..mavlink.upload import (DEFAULT_HEARTBEAT_TIMEOUT_S, DEFAULT_ITEM_TIMEOUT_S, DEFAULT_RETRIES, DEFAULT_TIMEOUT_S,
                              check_url, read_signing_key)
from ..mavlink.flight import FlightError, FlightOptions, FlightReport
from ..mavlink.flyable import DEFAULT_FLY_TOLERANCE_M, LEG_KINDS, FlyableMission, MissionRefused
from ..mavlink.limits import VehicleLimits
from ..mavlink.link import LinkError
from ..mavlink.predict import predict_flight
from ..mavlink.results import Phase, UploadResult, UploadStatus
from ..mavlink.session import VehicleSession
from ..mavlink.wpl import write_wpl
from .common import add_scenario_arguments, fail, run_cli, scenario_from_args

EXIT_UPLOAD_FAILED = 1
EXIT_REFUSED = 3
EXIT_FLIGHT_FAILED = 4
EXIT_INTERRUPTED = 130
#: --resume-margin default: vehicle time between the resume request and the rest's start, s.
DEFAULT_RESUME_MARGIN_S = 10.0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="uav-cell-mission",
        description="Plan the UAV trajectory of a scenario, turn it into a timed MAVLink mission "
        "(waypoints, speeds, holds) and upload it to an autopilot, verified by reading it back.",
    )
    add_scenario_arguments(parser)
    parser.add_argument("--url", required=True,
                        help="connection string: pymavlink's udpout:127.0.0.1:14550, udpin:HOST:PORT, "
                        "tcp:127.0.0.1:5760, tcpin:HOST:PORT, or MAVSDK's udp://:14540 (listen), udpout://, tcp://")
    parser.add_argument("--signing-key-file", metavar="FILE",
                        help="MAVLink 2 signing key: a file holding 64 hex digits, 32 raw bytes or a passphrase "
                        "(its SHA-256, as MAVProxy's 'signing setup' and QGroundControl use); never printed")
    o = DEFAULT_ORIGIN
    parser.add_argument("--origin-lat", type=float, default=o.lat_deg,
                        help=f"map origin latitude, deg (default {o.lat_deg}, ArduPilot SITL home)")
    parser.add_argument("--origin-lon", type=float, default=o.lon_deg,
                        help=f"map origin longitude, deg (default {o.lon_deg})")
    parser.add_argument("--origin-alt", type=float, default=o.alt_m,
                        help=f"map origin WGS-84 height, m (default {o.alt_m:g})")
    parser.add_argument("--tolerance", type=float, default=DEFAULT_TOLERANCE_M,
                        help=f"max distance of the mission from the plan at any time, m (default {DEFAULT_TOLERANCE_M:g})")
    parser.add_argument("--no-home-item", action="store_true", help="do not make item 0 a home item (PX4 style)")
    parser.add_argument("--wpl", metavar="OUT.waypoints", help="also write the mission as a QGC WPL 110 file")
    parser.add_argument("--plan-file", metavar="OUT.plan", help="also write the mission as a QGroundControl .plan file")
    parser.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT_S,
                        help=f"mission protocol timeout, s (default {DEFAULT_TIMEOUT_S:g})")
    parser.add_argument("--item-timeout", type=float, default=DEFAULT_ITEM_TIMEOUT_S,
                        help=f"per-item timeout on read-back, s (default {DEFAULT_ITEM_TIMEOUT_S:g})")
    parser.add_argument("--retries", type=int, default=DEFAULT_RETRIES,
                        help=f"re-sends per message (default {DEFAULT_RETRIES})")
    parser.add_argument("--heartbeat-timeout", type=float, default=DEFAULT_HEARTBEAT_TIMEOUT_S,
                        help=f"how long to wait for the autopilot's heartbeat, s (default {DEFAULT_HEARTBEAT_TIMEOUT_S:g})")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    fly = parser.add_argument_group("flying on schedule (the mission is built for the vehicle's limits, read over MAVLink)")
    fly.add_argument("--fly", action="store_true",
                     help="after the verified upload: wait until ready, arm, take off (ArduCopter GUIDED, PX4 "
                     "AUTO.LOITER), fly to the run-up point, start the mission (AUTO, AUTO.MISSION) and fly on "
                     "schedule to the goal (then hold: LOITER, AUTO.LOITER)")
    fly.add_argument("--vehicle-timing", action="store_true",
                     help="build the mission for the vehicle's limits (as --fly does) but only upload it "
                     "(the same as --mission vehicle)")
    parser.add_argument("--mission", choices=MISSION_KINDS, default="auto",
                        help="the mission uploaded: auto (default: the vehicle-timed mission, with holds and speed "
                        "items, where the vehicle reports its waypoint limits, ready for a ground station's Start "
                        "Mission; else point_mass, with a warning), point_mass (timed for instant speed changes) or "
                        "vehicle")
    fly.add_argument("--open-loop", action="store_true", help="with --fly: no speed corrections in flight")
    fly.add_argument("--legs", choices=LEG_KINDS, default="auto",
                     help="mission legs from L_s to L_f: spline, waypoint (straight) or auto (default: splines for "
                     "a smoothed plan, straight legs for the raw DP path)")
    fly.add_argument("--fly-tolerance", type=float, default=DEFAULT_FLY_TOLERANCE_M,
                     help=f"simplification tolerance of a vehicle-timed mission, m (default {DEFAULT_FLY_TOLERANCE_M:g})")
    fly.add_argument("--ready-timeout", type=float, default=FlightOptions.ready_timeout_s,
                     help=f"how long to wait for the vehicle to be ready, s (default {FlightOptions.ready_timeout_s:g})")
    fly.add_argument("--link-loss-limit", type=float, default=FlightOptions.link_loss_limit_s,
                     help="vehicle time without telemetry after which --fly stops commanding and leaves the vehicle "
                     "to its mission and its own failsafe, s (default "
                     f"{FlightOptions.link_loss_limit_s:g}); a shorter outage is waited out and the closed loop resumes")
    fly.add_argument("--resume-clock", type=float, metavar="S",
                     help="with --fly: resume the mission whose clock's 0 was at vehicle time S s (printed when a "
                     "flight is overridden): the rest is replanned from where the vehicle hovers, with the time "
                     "left to T, and flown (refused, exit 3, when the deadline can no longer be met)")
    fly.add_argument("--resume-margin", type=float, default=DEFAULT_RESUME_MARGIN_S,
                     help="with --resume-clock: vehicle time from now before the resumed rest starts (planning, "
                     f"upload, read-back), s (default {DEFAULT_RESUME_MARGIN_S:g})")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)

    def body() -> int:
        try:
            check_url(args.url)
            origin = GeoOrigin(args.origin_lat, args.origin_lon, args.origin_alt)
            key = read_signing_key(args.signing_key_file) if args.signing_key_file else None
        except ValueError as err:
            fail(str(err))
        scenario = scenario_from_args(args)
        planner = Planner(scenario.mission, scenario.layout)
        plan = planner.plan(args.objective, smoothing=args.smoothing)
        if args.fly or args.vehicle_timing or args.resume_clock is not None or _vehicle_timed(args, key):
            return _on_vehicle(args, plan, origin, key, planner)
        try:
            built = build_for_plan(plan, BuildOptions(kind="point_mass", origin=origin, home_item=not args.no_home_item,
                                                      tolerance_m=args.tolerance))
        except ValueError as err:
            fail(str(err))
        assert isinstance(built, BuiltMission)
        if args.wpl:
            try:
                write_wpl(args.wpl, built.items)
            except OSError as err:
                fail(f"cannot write {args.wpl}: {err.strerror or err}")
        if args.plan_file:
            try:
                write_plan(args.plan_file, built)
            except OSError as err:
                fail(f"cannot write {args.plan_file}: {err.strerror or err}")
        try:
            result = _upload(args, built, key)
        except ValueError as err:
            fail(str(err))
        doc = {"objective": plan.objective, "objective_value": plan.objective_value, "smoothing": plan.smoothing,
               "items": len(built.items), "waypoints": int(built.nav_seq.size),
               "speed_changes": len(built.items) - int(built.nav_seq.size) - int(built.home_item),
               "duration_s": plan.mission.duration, "tolerance_m": built.tolerance_m,
               "origin": [origin.lat_deg, origin.lon_deg, origin.alt_m], "wpl": args.wpl, "url": args.url,
               "upload": result.to_dict()}
        if args.json:
            json.dump(doc, sys.stdout)
            sys.stdout.write("\n")
        else:
            print(_summary(doc))
        if not result.ok:
            fail(f"upload failed: {result.status.value}: {result.message}", EXIT_UPLOAD_FAILED)
        return 0

    return run_cli(body)


@dataclass
class VehicleRun:
    """What ``--vehicle-timing`` / ``--fly`` did: ``limits`` read, ``mission`` built, ``upload`` result,
    ``report`` of the flight (filled as it goes: an error still shows what was done)."""

    limits: VehicleLimits | None = None
    mission: FlyableMission | None = None
    upload: UploadResult | None = None
    report: FlightReport | None = None
    mission_zero_vt: float | None = None  # vehicle time of mission time 0 of the flight, s
    resumed_plan: Plan | None = None      # the rest flown by --resume-clock


def run_on_vehicle(args: argparse.Namespace, plan: Plan, origin: GeoOrigin, key: bytes | None, run: VehicleRun,
                   log: Callable[[str], None], on_built: Callable[[FlyableMission], None],
                   planner: Planner | None = None) -> VehicleRun:
    """The :class:`~uav_cell_planner.mavlink.session.VehicleSession` steps of ``--vehicle-timing``
    (limits, build, upload verified) and ``--fly`` (then the flight), filling ``run``; with
    ``--resume-clock`` the mission flown is the rest of ``planner``'s from where the vehicle is.

    :raises LinkError: no link or no autopilot; :raises MissionRefused: the vehicle cannot fly it;
    :raises InfeasibleRemainderError: ``resume refused``: the deadline can no longer be met;
    :raises FlightError: the flight could not start or go on (the session leaves the vehicle in LOITER).
    """
    options = FlightOptions(closed_loop=not args.open_loop, ready_timeout_s=args.ready_timeout,
                            link_loss_limit_s=args.link_loss_limit)
    build = BuildOptions(kind="vehicle", origin=origin, home_item=not args.no_home_item,
                         fly_tolerance_m=args.fly_tolerance, legs=args.legs,
                         holds=not (args.fly and options.closed_loop), arrival_tolerance=options.arrival_tolerance)
    with _session(args, key, log) as session:
        run.limits = session.limits()
        resume = args.resume_clock is not None
        if resume:
            assert planner is not None
            mission, rest, _ = session.resume_mission(planner, args.objective, args.smoothing, build,
                                                      args.resume_margin, zero_vt=args.resume_clock,
                                                      wait_s=args.ready_timeout)
            plan = run.resumed_plan = rest
        else:
            built = session.build(plan, build)
            assert isinstance(built, FlyableMission)
            mission = built
        run.mission = mission
        on_built(mission)
        run.upload = session.upload(mission).result
        log(f"upload: {run.upload.status.value}: {run.upload.message}")
        try:
            if args.fly and run.upload.ok:
                run.report = session.fly(mission, origin, plan.mission.v_max, options,
                                         resume_zero_vt=args.resume_clock)
        finally:
            run.mission_zero_vt = session.mission_zero_vt() if not resume else args.resume_clock
    return run


def _session(args: argparse.Namespace, key: bytes | None, log: Callable[[str], None] = lambda s: None) -> VehicleSession:
    """The one :class:`~uav_cell_planner.mavlink.session.VehicleSession` of this run (raises LinkError)."""
    return VehicleSession(args.url, signing_key=key, heartbeat_timeout_s=args.heartbeat_timeout,
                          upload_options=dict(timeout_s=args.timeout, item_timeout_s=args.item_timeout,
                                              retries=args.retries), log=log)


def _upload(args: argparse.Namespace, built: BuiltMission, key: bytes | None) -> UploadResult:
    """The point-mass mission uploaded and verified by the session; a link that cannot be opened is
    ``CONNECTION_ERROR`` (raises ValueError for a bad option)."""
    began = time.monotonic()
    try:
        session = _session(args, key)
    except LinkError as err:
        return UploadResult(UploadStatus.CONNECTION_ERROR, str(err), Phase.HEARTBEAT,
                            total_s=time.monotonic() - began, item_count=len(built.items))
    with session:
        return session.upload(built).result


def _vehicle_timed(args: argparse.Namespace, key: bytes | None) -> bool:
    """``--mission``: True for the vehicle-timed mission (``vehicle``, or ``auto`` with a vehicle
    that reports its waypoint limits); ``auto`` otherwise warns why it is the point-mass one."""
    if args.mission != "auto":
        return bool(args.mission == "vehicle")
    try:
        with _session(args, key) as session:
            session.log = lambda line: print(f"uav-cell-mission: {line}", file=sys.stderr) \
                if line.startswith("warning") else None
            return session.limits_if_reported() is not None
    except LinkError:
        return False  # the point-mass upload then reports what the link does


def _on_vehicle(args: argparse.Namespace, plan: Plan, origin: GeoOrigin, key: bytes | None,
                planner: Planner | None = None) -> int:
    """``--fly`` / ``--vehicle-timing``: the mission built for the vehicle, uploaded, maybe flown."""
    if args.resume_clock is not None and not (args.fly and math.isfinite(args.resume_clock)):
        fail("--resume-clock needs --fly and a finite vehicle time, s")
    if not (math.isfinite(args.resume_margin) and args.resume_margin >= 0):
        fail(f"--resume-margin must be a finite time >= 0 s, got {args.resume_margin}")
    if not (args.ready_timeout > 0 and args.fly_tolerance >= 0):
        fail("--ready-timeout must be > 0 s and --fly-tolerance >= 0 m")
    if not (math.isfinite(args.link_loss_limit) and args.link_loss_limit >= FlightOptions.link_gap_s):
        fail(f"--link-loss-limit must be a finite time >= {FlightOptions.link_gap_s:g} s, got {args.link_loss_limit}")

    def write_files(mission: FlyableMission) -> None:
        for path, write in ((args.wpl, lambda p: write_wpl(p, mission.items)),
                            (args.plan_file, lambda p: write_plan(p, mission.built))):
            if path:
                try:
                    write(path)
                except OSError as err:
                    fail(f"cannot write {path}: {err.strerror or err}")

    log = (lambda s: None) if args.json else (lambda s: print(s, file=sys.stderr, flush=True))
    run = VehicleRun()
    code = 0
    try:
        run_on_vehicle(args, plan, origin, key, run, log, write_files, planner)
    except (MissionRefused, InfeasibleRemainderError) as err:
        fail(f"refused: {err} (nothing was uploaded)", EXIT_REFUSED)
    except LinkError as err:
        fail(f"upload failed: {err}", EXIT_UPLOAD_FAILED)
    except FlightError as err:
        if err.hands_off:  # a pilot or failsafe took over, or the link was silent past its limit
            print(f"uav-cell-mission: error: flight ended: {err}", file=sys.stderr)
            if err.reason == "OVERRIDDEN" and run.mission_zero_vt is not None:
                print(f"uav-cell-mission: to resume from where the vehicle will be: the same command with "
                      f"--resume-clock {run.mission_zero_vt:.3f}", file=sys.stderr)
        else:
            print(f"uav-cell-mission: error: flight failed: {err}", file=sys.stderr)
        run.report = run.report or err.report
        code = EXIT_FLIGHT_FAILED
    except KeyboardInterrupt:
        print("uav-cell-mission: interrupted: the vehicle was put in LOITER", file=sys.stderr)
        code = EXIT_INTERRUPTED
    doc = {"objective": plan.objective, "objective_value": plan.objective_value, "smoothing": plan.smoothing,
           "duration_s": plan.mission.duration, "url": args.url,
           "limits": run.limits.to_dict() if run.limits else None,
           "items": len(run.mission.items) if run.mission else None,
           "legs": args.legs, "runup_s": run.mission.runup_s if run.mission else None,
           "predicted_arrival_s": _predicted_arrival(run, plan),
           "upload": run.upload.to_dict() if run.upload else None,
           "flight": run.report.summary() if run.report else None,
           "mission_zero_vt_s": run.mission_zero_vt,
           "resumed_from_s": run.resumed_plan.start_time_s if run.resumed_plan is not None else None}
    if args.json:
        json.dump(doc, sys.stdout)
        sys.stdout.write("\n")
    else:
        print(json.dumps(doc, indent=1))
    if code:
        return code
    if run.upload is None or not run.upload.ok:
        fail(f"upload failed: {run.upload.status.value}: {run.upload.message}" if run.upload else "upload failed",
             EXIT_UPLOAD_FAILED)
    return 0


def _predicted_arrival(run: VehicleRun, plan: Plan) -> float | None:
    """The closed-loop arrival :mod:`~uav_cell_planner.mavlink.predict` predicts for the mission built, s."""
    if run.mission is None or run.limits is None:
        return None
    cap = min(plan.mission.v_max, run.limits.speed_mps)
    return predict_flight(run.mission.reference, cap, run.limits.accel_mps2, run.limits.jerk_mps3).arrival_s


def _s(seconds: float | None) -> str:
    return "-" if seconds is None else f"{seconds:.3f} s"


def _summary(doc: dict) -> str:
    up = doc["upload"]
    lines = [
        f"objective        {doc['objective']}  J = {doc['objective_value']:.6g} ({doc['smoothing']})",
        f"mission          {doc['items']} items: {doc['waypoints']} waypoints, {doc['speed_changes']} speed changes, "
        f"T = {doc['duration_s']:g} s, tolerance {doc['tolerance_m']:g} m",
        f"upload           {up['status']} to {doc['url']} (sys {up['target'][0]}, comp {up['target'][1]}): "
        f"{up['message']}",
        f"timings          upload {_s(up['upload_s'])}, read-back {_s(up['readback_s'])}, "
        f"total {_s(up['total_s'])}, {up['retries']} retries",
    ]
    if doc["wpl"]:
        lines.append(f"WPL file         {doc['wpl']}")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
