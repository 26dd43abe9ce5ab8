"""One vehicle over one MAVLink link: link -> limits -> build -> upload, verified -> fly -> swap the rest.

:class:`VehicleSession` is the one sequence behind ``uav-cell-mission`` (and its ``--fly``) and
the planner node's vehicle adapter (:mod:`uav_cell_planner.ros.adapters.vehicle`): everything
they send to a vehicle is decided here, once. No ROS: callers bring their own threads (the CLI
calls it in line; the node from its worker and flight threads) and show what it reports.

1. :class:`~.link.VehicleLink` opened at construction (our GCS heartbeat at 1 Hz);
2. :meth:`~VehicleSession.limits`: waits for the autopilot, reads its waypoint limits once;
3. :meth:`~VehicleSession.build`: the mission of a plan (:func:`~.build.build_for_plan`: point
   mass, vehicle-timed, or the rest of the mission flying now);
4. :meth:`~VehicleSession.upload` (blocking) or :meth:`~VehicleSession.submit` (on the session's
   :class:`~.upload.MissionUploader` thread, a newer job cancels the running one): the transfer,
   verified by read-back, cleared first unless it is a rest (then written in place over the
   mission flying, only the items that changed); its :class:`UploadReport` says whether the vehicle was
   reached, whether it now holds this vehicle-timed mission, and whether a running flight took it;
5. :meth:`~VehicleSession.fly`: :func:`~.flight.prepare_flight` (ready, read-back, GUIDED
   take-off, run-up point), then :func:`~.flight.fly_on_schedule` as the mission was built (closed
   loop, or its own holds), taking each verified rest at its next position
   (:meth:`~VehicleSession.flight_clock` says from when one can be taken over);
6. the safe end: a flight that fails leaves the vehicle holding its position (LOITER) whenever it
   is armed (after an internal error whatever it reports); :meth:`~VehicleSession.stop` holds
   it at once.

Times: mission clock, s (0 when the vehicle passes L_s); vehicle time is the autopilot's
``time_boot_ms``; wall-clock bounds only where the vehicle does not answer.
"""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Mapping, NamedTuple

import numpy as np

from ..core import Mission as CoreMission, Plan, Planner, RemainderPlan
from ..core.replan_state import earliest_switch_s, switches_in_hold
from ..core.resume import plan_resumed
from .autopilot import Autopilot, autopilot_for
from .build import BuildOptions, build_for_plan
from .flight import (HOLDING_BELOW_MPS, FlightError, FlightOptions, FlightReport, autopilot_of, fly_on_schedule,
                     hold_position, prepare_flight, prepare_resume, vehicle_xy)
from .flyable import FlyableMission, MissionRefused
from .geodesy import GeoOrigin
from .limits import VehicleLimits, read_limits
from .link import LinkError, Telemetry, VehicleLink
from .link_watch import LinkWatch
from .restart_gate import clear_to_restart, restart_switch, wait_clear_to_restart
from .signing import signing_problem
from .mission import BuiltMission
from .results import MessageObserver, Phase, UploadResult, VehicleMission
from .schedule import Progress
from .transfer import DEFAULT_HEARTBEAT_TIMEOUT_S, MissionTransfer
from .upload import MissionUploader, run_transfer
from .urls import check_url

#: What the session sets itself in every transfer (not in ``upload_options``).
_SESSION_OPTIONS = ("cancel", "target_heard", "home_item", "clear_first", "partial_from", "partial_to",
                    "on_message", "heartbeat_timeout_s", "verify_only")

Mission = BuiltMission | FlyableMission


def _quiet(_line: str) -> None:
    pass


def is_rest(mission: Mission) -> bool:
    """True for the rest of a flying mission (:func:`~.flyable.continue_mission`), written in place in flight."""
    return isinstance(mission, FlyableMission) and "continues_at_seq" in mission.built.meta


def reached_vehicle(result: UploadResult) -> bool:
    """True if the transfer reached the vehicle (one that ended waiting for the heartbeat sent it nothing)."""
    return result.ok or not (result.vehicle_holds is VehicleMission.UNKNOWN and result.phase is Phase.HEARTBEAT)


@dataclass(frozen=True)
class UploadReport:
    """What an upload of the session did.

    :param result: the transfer's result.
    :param mission: the mission uploaded.
    :param label: the caller's label of it (the node: its plan number).
    :param reached: the transfer reached the vehicle (:func:`reached_vehicle`): what it holds is
        now ``result.vehicle_holds``, no longer what it held before.
    :param verified: the vehicle holds exactly this vehicle-timed mission (it can be flown).
    :param swapped: a verified rest handed to the flight running now (it flies it from its next position).
    """

    result: UploadResult
    mission: Mission
    label: int
    reached: bool
    verified: bool
    swapped: bool


class FlightClockReading(NamedTuple):
    """The mission clock of a running flight (the node's :class:`~uav_cell_planner.ros.adapter.FlightClock` tuple).

    :param t_s: mission time now, s.  :param label: label of the mission flown now (the last swapped in).
    :param earliest_switch_s: earliest mission time at which a rest can take over, s.
    :param hover_xy_m: where the vehicle holds, at rest, when a rest may take over in that hold
        (``earliest_switch_s`` is then now): the rest starts there, velocity 0, map frame, m; else None.
    :param cut: a vehicle that restarts its leg at every write: ``(write_from_s, room_s)``, the earliest
        mission time the rest's write can go out, s, and how long after its write a rest may begin on the
        leg the vehicle then flies, cutting it, s (:func:`~.restart_gate.restart_switch`; the node takes
        the sooner of that and ``earliest_switch_s``,
        :func:`~uav_cell_planner.core.replan_state.earliest_cut_s`); else None.
    """

    t_s: float
    label: int
    earliest_switch_s: float
    hover_xy_m: tuple[float, float] | None = None
    cut: tuple[float, float] | None = None


@dataclass
class _Flight:
    mission: FlyableMission                               # flown now (the last swapped in)
    label: int
    in_auto: bool = False                                 # past prepare (and the caller's before_auto)
    clock: tuple[float, float] | None = None              # (vehicle time of the last position, mission time then), s
    swap: tuple[FlyableMission, int] | None = None        # a verified rest waiting for the loop
    stopping: bool = False                                # stop() held the vehicle: the failure is expected
    on_swapped: Callable[[FlyableMission, int], None] | None = None
    watch: LinkWatch | None = None                        # the telemetry outages, once on the mission
    rest_deadlines: dict[int, float] = field(default_factory=dict)  # job id -> mission time, s (see _late_rests)


class VehicleSession:
    """One vehicle on one link (see the module docstring); thread-safe.

    :param url: pymavlink connection string (:func:`~.urls.check_url`).
    :param signing_key: 32-byte MAVLink 2 signing key of the whole link, or None.
    :param heartbeat_timeout_s: how long to wait for the autopilot's heartbeat (limits, transfers), s.
    :param upload_options: keyword arguments of :class:`~.transfer.MissionTransfer` for every
        transfer (timeouts, retries, budget...; not the ones the session sets, :data:`_SESSION_OPTIONS`).
    :param on_message: observer of every mission-protocol message sent and received (transfer threads).
    :param log: one line per step worth telling (limits read; the flight's own lines).
    :raises LinkError: the link cannot be opened.  :raises ValueError: a malformed URL, key or option.
    """

    def __init__(self, url: str, *, signing_key: bytes | None = None,
                 heartbeat_timeout_s: float = DEFAULT_HEARTBEAT_TIMEOUT_S,
                 upload_options: Mapping[str, Any] | None = None, on_message: MessageObserver | None = None,
                 log: Callable[[str], None] = _quiet) -> None:
        check_url(url)
        self._options = self._checked(heartbeat_timeout_s, upload_options)
        self.url = url
        self.signing_key = signing_key
        self.on_message = on_message
        self.log = log
        self._lock = threading.RLock()
        self._limits: VehicleLimits | None = None
        self._no_limits: str | None = None  # why the vehicle reports no limits (kind auto), once known
        self._uploader: MissionUploader | None = None
        self._jobs: dict[int, tuple[Mission, int, Callable[[int, UploadReport], None]]] = {}
        self._flight: _Flight | None = None
        self._mission_zero_vt: float | None = None  # vehicle time of mission time 0 of the last flight on its clock
        self.link = VehicleLink(url, signing_key=signing_key)

    @staticmethod
    def _checked(heartbeat_timeout_s: float, upload_options: Mapping[str, Any] | None) -> dict[str, Any]:
        options = dict(upload_options or {})
        for name in _SESSION_OPTIONS:
            if name in options:
                raise ValueError(f"VehicleSession sets {name} itself; do not pass it in upload_options")
        options["heartbeat_timeout_s"] = heartbeat_timeout_s
        MissionTransfer(None, (), **options)  # a bad option is a ValueError now
        return options

    # ----- the link ------------------------------------------------------------------------
    @property
    def closed(self) -> bool:
        """The link is closed (by :meth:`close`, or lost: :attr:`lost` says why)."""
        return self.link.closed

    @property
    def lost(self) -> str | None:
        return self.link.lost

    def telemetry(self) -> Telemetry:
        """The latest vehicle state heard on the link."""
        return self.link.telemetry()

    def close(self) -> None:
        """Cancel the uploads (each reported ``CANCELLED``) and close the link (idempotent)."""
        self.close_uploader()
        self.link.close()

    def __enter__(self) -> "VehicleSession":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # ----- limits and build ----------------------------------------------------------------
    def limits(self) -> VehicleLimits:
        """The vehicle's waypoint limits, read once per session (waits for its heartbeat first).

        :raises LinkError: no heartbeat or a parameter not reported.  :raises ValueError: an
            autopilot without known limits, or a limit <= 0.
        """
        with self._lock:
            if self._limits is not None:
                return self._limits
        telemetry = self.link.wait_heartbeat(self._options["heartbeat_timeout_s"])
        limits = read_limits(self.link, telemetry.autopilot)
        with self._lock:
            self._limits = limits
        self.log(f"vehicle limits ({limits.source}): speed {limits.speed_mps:g} m/s, accel "
                 f"{limits.accel_mps2:g} m/s^2, jerk {limits.jerk_mps3:g} m/s^3")
        return limits

    def limits_if_reported(self) -> VehicleLimits | None:
        """:meth:`limits`, or None (said once in the log, and remembered) where the vehicle reports
        none: an autopilot without known limits, or a parameter not answered.

        :raises LinkError: no heartbeat (the link's problem, not the vehicle's limits)."""
        with self._lock:
            if self._no_limits is not None:
                return None
        self.link.wait_heartbeat(self._options["heartbeat_timeout_s"])
        try:
            return self.limits()
        except (LinkError, ValueError) as err:
            if isinstance(err, LinkError) and signing_problem(self.link.connection):
                raise  # the link's problem (its signing), not the vehicle's limits
            with self._lock:
                self._no_limits = str(err)
            self.log(f"warning: the vehicle reports no waypoint limits ({err}): the point-mass mission is "
                     f"uploaded, timed for instant speed changes (a ground station's Start Mission flies it "
                     f"off schedule); name the mission kind to choose it")
            return None

    def autopilot(self) -> Autopilot:
        """The vehicle's :class:`~.autopilot.Autopilot` (from its heartbeat; ArduCopter's conventions
        for one this package does not know)."""
        return autopilot_of(self.link)

    def build(self, plan: Plan, options: BuildOptions, resume: bool = False) -> Mission:
        """The mission of ``plan`` for this vehicle (:func:`~.build.build_for_plan`; a remainder plan
        continues the mission flying now, or with ``resume`` is the resumed rest of a mission a pilot
        took over, :func:`~uav_cell_planner.core.resume.plan_resumed`, a mission of its own).

        A vehicle-timed mission is built as the vehicle's autopilot takes it (its home item, its leg
        kind for ``legs="auto"``), and refused (:class:`~.flyable.MissionRefused`, ``limit``
        ``mission items``) before anything is sent when it holds an item the autopilot rejects.

        :raises FlightError: ``BUSY``: ``resume`` while a flight runs.
        :raises LinkError, ValueError: from :meth:`limits` (vehicle-timed only; a resume needs them);
            :raises MissionRefused: the vehicle cannot fly it on time, or would reject it, or a
            rest during a telemetry outage of the flight (limit ``link``);
            :raises ValueError: no mission.
        """
        if resume and self.flying:
            raise FlightError("BUSY", "a flight is running: a mission is resumed only after it ended")
        lost = self.link_lost_since() if plan.first_step > 0 else None
        if lost is not None:  # nothing half-written: the vehicle flies the mission it has on its own
            raise MissionRefused(f"the link is silent since t = {lost:.1f} s: a rest is not written during a "
                                 f"telemetry outage (the vehicle flies the mission it has)", "link")
        if options.kind == "point_mass" and not resume:
            return build_for_plan(plan, options, None, self.flying_mission())
        if options.kind == "auto" and not resume:
            limits_or_none = self.limits_if_reported()
            if limits_or_none is None:
                return build_for_plan(plan, options, None, self.flying_mission())
        limits = self.limits()
        autopilot = self.autopilot()
        if autopilot_for(self.link.telemetry().autopilot) is not None:  # else the caller's options
            options = replace(options, home_item=autopilot.home_item, legs=autopilot.leg_kind(options.legs),
                              blend_corners=autopilot.turn_accel_scale if autopilot.blend_corners else 0.0,
                              spline_accel=autopilot.spline_accel_scale, cut_legs=autopilot.cuts_legs)
        mission = build_for_plan(plan, options, limits, self.flying_mission(), resume=resume)
        refusal = autopilot.refusal(mission.items)
        if refusal is not None:
            raise MissionRefused(refusal, "mission items")
        return mission

    def resume_mission(self, planner: Planner, objective: str, smoothing: str, options: BuildOptions,
                       margin_s: float, zero_vt: float | None = None, mission: CoreMission | None = None,
                       wait_s: float = 10.0) -> tuple[FlyableMission, RemainderPlan, float]:
        """The resumed rest of a mission a pilot took over, planned from where the vehicle is now
        (:func:`~uav_cell_planner.core.resume.plan_resumed`, ``planner``'s layout, ``objective`` and
        ``smoothing``, the time left to T) and built as a mission of its own (:meth:`build`): what
        ``uav-cell-mission --resume-clock`` and the node's ``~/start_mission`` after an override upload
        and :meth:`fly` with ``resume_zero_vt``. Returns ``(mission, rest, zero_vt)``.

        :param margin_s: vehicle time from now before the rest starts (planning, upload, read-back), s.
        :param zero_vt: vehicle time of mission time 0, s (default: :meth:`mission_zero_vt`, the last
            flight of this session).  :param mission: the plan's mission (per-plan changes).
        :param wait_s: how long to wait for a position, s (wall).
        :raises FlightError: ``NO_MISSION`` (no clock to resume), ``NOT_READY`` (no position), ``BUSY``.
        :raises InfeasibleRemainderError: ``resume refused``: the deadline can no longer be met.
        :raises MissionRefused, LinkError, ValueError: as :meth:`build`.
        """
        zero = self.mission_zero_vt() if zero_vt is None else float(zero_vt)
        if zero is None:
            raise FlightError("NO_MISSION", "no flight to resume: none of this session reached its mission clock")
        if self.link.wait_for(lambda t: math.isfinite(t.lat_deg), wait_s) is None:
            raise FlightError("NOT_READY", f"no position from the vehicle within {wait_s:g} s")
        now = self.mission_time_s(zero)
        xy = vehicle_xy(self.telemetry(), options.origin)
        rest = plan_resumed(planner, objective, smoothing, now, margin_s, xy, mission=mission)
        self.log(f"resume at t = {now:.1f} s of the mission clock (T = {rest.mission.duration:g} s) from "
                 f"({xy[0]:.1f}, {xy[1]:.1f}) m: the rest starts at t = {rest.start_time_s:g} s, "
                 f"J = {rest.objective_value:.6g}")
        built = self.build(rest, options, resume=True)
        assert isinstance(built, FlyableMission)
        return built, rest, zero

    # ----- uploads -------------------------------------------------------------------------
    def _write(self, mission: Mission) -> dict[str, Any]:
        """How ``mission`` is written, as the autopilot takes it (:mod:`.autopilot`): ArduCopter:
        cleared first, unless it is a rest, written over the mission the vehicle flies (ArduPilot
        refuses to clear the mission it flies in AUTO) in place, from its first changed item to its
        last (ArduCopter restarts its leg once per item written in AUTO). PX4: never cleared (its
        upload is atomic: a rejected one leaves the mission it had, and no cleanup clears it after),
        a rest as the whole list with no item marked current (PX4 has no partial write; it keeps
        the seq it flies)."""
        built = mission.built if isinstance(mission, FlyableMission) else mission
        autopilot = self.autopilot()
        write: dict[str, Any] = {"home_item": built.home_item,
                                 "clear_first": autopilot.clear_first and not is_rest(mission)}
        if is_rest(mission) and autopilot.partial_write:
            write.update(partial_from=int(built.meta["changed_from_seq"]),
                         partial_to=int(built.meta["changed_through_seq"]))
        return write

    def _items(self, mission: Mission) -> list:
        """The items sent for ``mission`` (a rest: :meth:`~.autopilot.Autopilot.rewrite_items`, given
        where the vehicle is now)."""
        if not is_rest(mission):
            return list(mission.items)
        t = self.telemetry()
        here = (round(t.lat_deg * 1e7), round(t.lon_deg * 1e7)) if math.isfinite(t.lat_deg + t.lon_deg) else None
        return self.autopilot().rewrite_items(mission.items, here)

    def upload(self, mission: Mission, label: int = 0, cancel: threading.Event | None = None) -> UploadReport:
        """Upload ``mission`` and verify it by read-back, on the caller's thread (never raises for link
        or vehicle problems: the result says)."""
        result = run_transfer(self.link, self._items(mission), cancel=cancel, on_message=self.on_message,
                              **self._options, **self._write(mission))
        return self._ended(mission, label, result)

    def submit(self, mission: Mission, callback: Callable[[int, UploadReport], None], label: int = 0) -> int:
        """Upload ``mission`` on the session's uploader thread (a newer job cancels this one); returns
        the job id. ``callback(job_id, report)`` is called once per job, on that thread. Never blocks."""
        with self._lock:
            if self._uploader is None:
                self._uploader = MissionUploader(self.url, self._on_result, link=self.link,
                                                 on_message=self.on_message, **self._options)
            write = self._write(mission)
            items = self._items(mission)
            job_id = self._uploader.submit(items, clear_first=write["clear_first"],
                                           partial_from=write.get("partial_from"),
                                           partial_to=write.get("partial_to"), home_item=write["home_item"],
                                           before=self._restart_gate(mission, items))
            self._jobs[job_id] = (mission, label, callback)
            flight = self._flight
            if flight is not None and is_rest(mission) and "partial_from" not in write:
                assert isinstance(mission, FlyableMission)
                flight.rest_deadlines[job_id] = float(mission.built.meta["continues_at_s"])
        return job_id

    def _restart_gate(self, mission: Mission, items: list) -> Callable[[threading.Event], None] | None:
        """For a rest written in flight to an autopilot that restarts its leg at every write: what holds
        the write back until the vehicle is clear of the waypoint it flies to (:mod:`.restart_gate`)."""
        if not (is_rest(mission) and isinstance(mission, FlyableMission) and self.autopilot().restarts_on_write):
            return None
        accel, speed_up = mission.limits.accel_mps2, self.autopilot().restart_speed_up_scale
        changed_from = int(mission.built.meta.get("changed_from_seq", len(items)))

        def gate(cancel: threading.Event) -> None:
            waited = wait_clear_to_restart(self.link, items, accel, cancel, speed_up_scale=speed_up,
                                           changed_from=changed_from)
            if waited > 0:
                self.log(f"the rest's write waited {waited:.1f} s (vehicle time) for the vehicle to clear "
                         f"the waypoint it flies to (its leg restarts at the write)")
        return gate

    def _late_rests(self, flight: _Flight, t_s: float) -> None:
        """Cancel the upload of every rest not on the vehicle by the planned arrival at the last waypoint
        it keeps (mission time ``t_s``, s): written as a whole list (PX4 stores it atomically, so the
        vehicle keeps the mission it flies), a rest landing later would be flown from where the vehicle
        no longer is (measured on PX4 SITL: a rest verified 73 s late left the vehicle 143 m off the
        plan, +2.8 %). A partial write (ArduCopter) is never cut: it would leave half a rest."""
        with self._lock:
            late = [job for job, deadline in flight.rest_deadlines.items() if t_s > deadline]
            for job in late:
                del flight.rest_deadlines[job]
            uploader = self._uploader
        for job in late:
            if uploader is not None and uploader.cancel_job(job):
                self.log(f"t = {t_s:.1f} s: the rest of upload {job} was not on the vehicle by its kept "
                         f"waypoint: cancelled, the flying mission stays")

    def cancel_uploads(self) -> None:
        """Cancel the running and the waiting upload (reported ``CANCELLED``); never blocks."""
        with self._lock:
            uploader = self._uploader
        if uploader is not None:
            uploader.cancel()

    def close_uploader(self) -> None:
        """Cancel the uploads and stop the uploader thread (waits for it; its jobs are reported)."""
        with self._lock:
            uploader, self._uploader = self._uploader, None
        if uploader is not None:
            uploader.close()

    def reconfigure(self, heartbeat_timeout_s: float, upload_options: Mapping[str, Any] | None = None) -> None:
        """New transfer options for the next uploads, on the same link (the running ones are cancelled)."""
        options = self._checked(heartbeat_timeout_s, upload_options)
        self.close_uploader()
        with self._lock:
            self._options = options

    def _on_result(self, job_id: int, result: UploadResult) -> None:
        with self._lock:
            job = self._jobs.pop(job_id, None)
            if self._flight is not None:
                self._flight.rest_deadlines.pop(job_id, None)
        if job is None:
            return
        mission, label, callback = job
        callback(job_id, self._ended(mission, label, result))

    def _ended(self, mission: Mission, label: int, result: UploadResult) -> UploadReport:
        """The upload's report; a verified rest goes to the running flight."""
        verified = result.ok and isinstance(mission, FlyableMission)
        swapped = False
        if verified and is_rest(mission):
            assert isinstance(mission, FlyableMission)
            with self._lock:
                flight = self._flight
                if flight is not None and flight.in_auto:
                    flight.swap, swapped = (mission, label), True
        return UploadReport(result, mission, label, reached_vehicle(result), verified, swapped)

    # ----- flight --------------------------------------------------------------------------
    @property
    def flying(self) -> bool:
        """A flight runs (preparing or on its mission)."""
        with self._lock:
            return self._flight is not None

    def flying_mission(self) -> FlyableMission | None:
        """The mission flown now (the last swapped in), once the flight is past its preparation."""
        with self._lock:
            flight = self._flight
            return flight.mission if flight is not None and flight.in_auto else None

    def flight_clock(self) -> FlightClockReading | None:
        """The mission clock of the flight once it runs, else None.

        The mission time is that of the last position plus the vehicle time since (the link's
        clock), so it stays right between positions. The earliest switch is the core's rule
        (:func:`~uav_cell_planner.core.replan_state.earliest_switch_s`, measured on ArduCopter) for this
        autopilot and the waypoint the vehicle flies to; a vehicle that restarts its leg at every write
        may also take a rest over on that leg (``cut``); in a long hold the reading offers the hold's
        position (:func:`~uav_cell_planner.core.replan_state.switches_in_hold`)."""
        with self._lock:
            flight = self._flight
            if flight is None or flight.clock is None:
                return None
            (vt, t), label, built = flight.clock, flight.label, flight.mission.built
            accel = flight.mission.limits.accel_mps2
        telemetry = self.link.telemetry()
        now = t + max(0.0, telemetry.vehicle_time_s - vt)
        w = int(np.searchsorted(built.nav_seq, telemetry.mission_seq))  # the waypoint flown to
        autopilot = self.autopilot()
        cut: tuple[float, float] | None = None
        if autopilot.restarts_on_write:
            scale = autopilot.restart_speed_up_scale
            earliest, cut = restart_switch(built, now, w, clear_to_restart(telemetry, built.items, accel, scale),
                                           telemetry.ground_speed_mps, accel, scale)
        else:
            earliest = earliest_switch_s(built.arrival_s, w)
        if not autopilot.cuts_legs:
            cut = None
        # In a long hold (ArduCopter: a rest written in place restarts the hold, at rest) the rest starts there.
        holding = (autopilot.partial_write and w < built.nav_seq.size
                   and built.nav_seq[w] == telemetry.mission_seq and built.hold_s[w] > 0
                   and telemetry.ground_speed_mps < HOLDING_BELOW_MPS and now >= float(built.arrival_s[w]) - 1.0)
        in_hold = holding and switches_in_hold(float(built.arrival_s[w] + built.hold_s[w]), now)
        hover = (float(built.nav_xy_m[w][0]), float(built.nav_xy_m[w][1])) if in_hold else None
        return FlightClockReading(now, label, earliest, hover, None if in_hold else cut)

    def mission_zero_vt(self) -> float | None:
        """Vehicle time of mission time 0 of the last flight that reached its mission clock, s (its
        ``time_boot_ms``; it outlives the flight and this process: a resume in another process takes
        it, ``uav-cell-mission --resume-clock``), or None."""
        with self._lock:
            return self._mission_zero_vt

    def mission_time_s(self, zero_vt: float) -> float:
        """Mission time now, s, on the clock whose mission time 0 is vehicle time ``zero_vt``, s
        (the latest vehicle time heard on the link)."""
        return self.link.telemetry().vehicle_time_s - zero_vt

    def link_lost_since(self) -> float | None:
        """Mission time, s, of the last position before the current telemetry outage of the flight
        (see :mod:`.link_watch`), or None while positions arrive (or no flight runs)."""
        with self._lock:
            flight = self._flight
            watch = flight.watch if flight is not None else None
        since = watch.lost_since_s if watch is not None else None
        return None if since is None or watch is None else watch.to_mission_s(since)

    def fly(self, mission: FlyableMission, origin: GeoOrigin, v_max_mps: float,
            options: FlightOptions = FlightOptions(), *, label: int = 0,
            before_auto: Callable[[], None] | None = None,
            on_progress: Callable[[Progress, Telemetry, np.ndarray], None] | None = None,
            on_swapped: Callable[[FlyableMission, int], None] | None = None,
            log: Callable[[str], None] | None = None, resume_zero_vt: float | None = None) -> FlightReport:
        """Fly the verified ``mission`` on schedule to its end (blocking; ends in LOITER).

        With ``options.closed_loop`` the speed is corrected from the schedule error; a mission
        built with holds hovers by them (the loop never pauses it: ArduCopter would hold twice),
        one without is paused on the clock by the loop. A failure leaves the vehicle holding its
        position unless it ended hands off (see :mod:`.flight`) and is raised.

        :param origin: geodetic anchor of the map frame.  :param v_max_mps: the plan's speed limit, m/s.
        :param before_auto: called once the vehicle hovers at the run-up point, before AUTO (e.g. to
            wait for a start time); what it raises ends the flight.
        :param on_progress: each position on the mission clock (the flight's thread).
        :param on_swapped: ``(mission, label)`` of each rest the flight took over.
        :param log: the flight's lines (default: the session's ``log``).
        :param resume_zero_vt: ``mission`` is a resumed rest (:meth:`build` with ``resume``): the
            vehicle time of mission time 0 of the flight it resumes, s. The vehicle, in the air where
            the pilot left it, flies to its first item and hovers there until the rest starts
            (:func:`~.flight.prepare_resume`), then flies it on that clock.
        :raises FlightError: ``BUSY`` (a flight runs), or why it could not start or go on; :raises LinkError.
        """
        say = log or self.log
        watch = LinkWatch(options.link_gap_s, options.link_loss_limit_s, log=say)
        flight = _Flight(mission, label, on_swapped=on_swapped, watch=watch)
        with self._lock:
            if self._flight is not None:
                raise FlightError("BUSY", "a flight is already running on this vehicle")
            self._flight = flight

        def progress(p: Progress, t: Telemetry, xy: np.ndarray) -> None:
            with self._lock:
                flight.clock = (t.vehicle_time_s, p.t_s)
                self._mission_zero_vt = t.vehicle_time_s - p.t_s
                late = bool(flight.rest_deadlines)
            if late:
                self._late_rests(flight, p.t_s)
            if on_progress is not None:
                on_progress(p, t, xy)

        try:
            if resume_zero_vt is None:
                prepare_flight(self.link, mission, origin, options, log=say)
            else:
                prepare_resume(self.link, mission, origin, options, log=say)
            if before_auto is not None:
                before_auto()
            with self._lock:
                flight.in_auto = True
            return fly_on_schedule(self.link, mission, origin, v_max_mps, options, on_progress=progress,
                                   log=say, swaps=lambda: self._take_swap(flight), watch=watch,
                                   mission_zero_vt=resume_zero_vt)
        except BaseException as err:
            self._safe_end(flight, err)
            raise
        finally:
            with self._lock:
                self._flight = None

    def _take_swap(self, flight: _Flight) -> FlyableMission | None:
        with self._lock:
            pending, flight.swap = flight.swap, None
            if pending is None:
                return None
            flight.mission, flight.label = pending
        if flight.on_swapped is not None:
            flight.on_swapped(*pending)
        return pending[0]

    def _safe_end(self, flight: _Flight, err: BaseException) -> None:
        """After a failed flight: hold position if the vehicle is armed, or after an internal error
        (a bug) whatever it reports; not when :meth:`stop` held it already, the link is gone, or the
        flight ended hands off (a pilot or failsafe took over, the link was silent past its limit)."""
        with self._lock:
            stopping = flight.stopping
        if stopping or self.link.closed or (isinstance(err, FlightError) and err.hands_off):
            return
        expected = isinstance(err, (FlightError, LinkError, KeyboardInterrupt))
        if not expected or self.link.telemetry().armed:
            hold_position(self.link)  # never leave the vehicle in AUTO or GUIDED unattended

    def stop(self) -> bool:
        """End a running flight: LOITER now (the vehicle holds its position; a pilot can take over);
        the flight ends with an error once it notices (or the link is closed). True if one ran."""
        with self._lock:
            flight = self._flight
            if flight is None:
                return False
            flight.stopping = True
        if not self.link.closed:
            hold_position(self.link)
        return True


__all__ = ["FlightClockReading", "UploadReport", "VehicleSession", "is_rest", "reached_vehicle"]
