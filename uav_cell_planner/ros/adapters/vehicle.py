"""The planner node's vehicle adapter (:class:`NodeVehicle`, a
:class:`~uav_cell_planner.ros.adapter.PlannerAdapter`): uploads each plan to the autopilot and
flies it on schedule (:mod:`.flight`), through one kept
:class:`~uav_cell_planner.mavlink.session.VehicleSession` (its link, limits, mission building,
uploads, flight and swaps: every MAVLink decision is the session's; this adapter owns the
threads, parameters, services, topics, files and /diagnostics).

- **Parameters** (:mod:`.vehicle_params`: :data:`MAVLINK_PARAMS` and the booleans of :data:`BOOL_PARAMS`, validated as a
  whole on every change, refused with the reason): ``mavlink_url`` (pymavlink connection string,
  empty disables the link), ``mavlink_upload`` (``on_plan``: every new plan; ``on_service``: only
  on ``~/upload_mission``), ``mavlink_mission`` (``auto``, the default: ``vehicle`` where the
  vehicle reports its limits, else ``point_mass`` with a warning; ``point_mass``: the mission timed
  for a point mass; ``vehicle``: built for the vehicle's limits read over the link, the one
  ``~/start_mission`` flies and a ground station's Start Mission flies on time;
  :mod:`uav_cell_planner.mavlink.build`), ``origin_lat``/``origin_lon``/
  ``origin_alt`` (geodetic anchor of the ``map`` frame), ``mavlink_home_item``,
  ``mavlink_tolerance``, ``mavlink_fly_tolerance``, ``mavlink_legs``, ``mavlink_closed_loop``,
  ``mavlink_autostart`` and the protocol's timeouts and retries. A change applies to the next
  upload; a change of the link (URL, timeouts, retries) cancels the one in flight. During a flight the
  link and ``mavlink_mission`` cannot change (refused by name).
- **Plans** (``on_plan``, executor thread): only stored; this adapter's worker thread builds the
  mission, writes the ``.waypoints`` and ``.plan`` files (:meth:`PlannerNode.run_file`) and hands
  it to the session's uploader (:meth:`~uav_cell_planner.mavlink.session.VehicleSession.submit`). A
  newer plan cancels the upload in flight. While a flight is running, new plans are built and written but not uploaded.
- **Services** ``~/upload_mission`` (std_srvs/Trigger): uploads the last plan, whatever the mode,
  and answers when the upload has ended; ``~/start_mission`` (:mod:`.flight`).
- **Topics**, published through ``node.publish`` (the MCAP recorder writes what it sees there):
  ``mavlink/mission`` (diagnostic_msgs/DiagnosticArray: every mission item, count, clear and ACK
  sent, every ACK received, and each upload's result, one DiagnosticStatus per message, name
  ``mavlink/<direction>/<kind>``), ``vehicle_pose``, ``planned_pose``, ``flight_progress``.
- **Lifecycle** (:class:`~uav_cell_planner.ros.adapter.ManagedAdapter`): the MAVLink link is open
  only while the node is *active*. ``on_activate`` has the worker open it (the GCS heartbeat
  starts; ``vehicle_pose`` follows the vehicle); ``on_deactivate`` cancels the upload in flight
  (reported ``CANCELLED``) and a plan waiting for upload, closes the session (uploader and link) and
  returns once they are closed, within :data:`DEACTIVATE_TIMEOUT_S` (a worker still busy on a slow
  or silent vehicle then has the link closed under it; LOITER's ACK is awaited at most
  :data:`HOLD_TIMEOUT_S`): while inactive nothing is sent to the vehicle, and
  ``~/upload_mission`` and ``~/start_mission`` refuse (``INACTIVE``). A flight in progress is not a
  reason to refuse the transition (a lifecycle manager deactivates on shutdown and reset):
  deactivate commands LOITER first (the vehicle holds its position; a pilot can take over), then
  closes the link, which ends the flight (``uav_cell_planner: flight`` ``stopped``, WARN). The next
  activate opens the link again; the verified mission is kept (a flight checks it by read-back).
- **/diagnostics**: ``uav_cell_planner: mavlink`` and ``uav_cell_planner: flight``. Results arrive
  on other threads; they are stored under a lock and a guard condition wakes the executor, which
  publishes /diagnostics and answers the services. What the vehicle holds comes from the
  transfers' read-back (:attr:`~uav_cell_planner.mavlink.results.UploadResult.vehicle_holds`), never from what was sent:
  key ``vehicle_holds`` (``OURS``, ``EMPTY``, ``OTHER``, ``UNKNOWN``), ``vehicle_holds_plan`` (the
  plan read back, 0 if none) and a ``vehicle holds: ...`` phrase in the message, e.g. after a
  failed upload that was cleaned up ``vehicle holds: nothing (cleared)``. ``verified_plan`` is
  the plan the vehicle was last read back to hold (0 once a read-back showed something else or
  a transfer that reached the vehicle ended without one). A transfer that never reached the
  vehicle (no heartbeat, link not opened, mission not built) leaves the last read-back standing.
"""
from __future__ import annotations

import sys
import threading
import time
from dataclasses import dataclass, replace
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.task import Future
from std_srvs.srv import Trigger

from ...core import InfeasibleRemainderError, ScenarioError
from ...mavlink.build import build_for_plan
from ...mavlink.flight import FlightError
from ...mavlink.flyable import FlyableMission, MissionRefused
from ...mavlink.geodesy import GeoOrigin
from ...mavlink.link import LinkError
from ...mavlink.mission import BuiltMission
from ...mavlink.results import Phase, UploadResult, UploadStatus, VehicleMission
from ...mavlink.session import UploadReport, VehicleSession
from ..adapter import diagnostic_status
from ..interfaces import SERVICE_QOS
from .flight import CLOSE_TIMEOUT_S, POSE_PERIOD_S, NodeFlight
from .vehicle_outputs import PLAN_SUFFIX, WPL_SUFFIX, MissionOutputs
from .vehicle_params import (BOOL_PARAMS, MAVLINK_PARAMS, MavlinkConfig, config_from_values, current_values,
                             declare_parameters, is_mine, params_yaml_block, refusal)
from .vehicle_status import DIAGNOSTIC_NAME, UploadBoard, board_status, holds_phrase, json_safe, reason_of, summary

__all__ = ["BOOL_PARAMS", "DIAGNOSTIC_NAME", "MAVLINK_PARAMS", "MavlinkConfig", "NodeVehicle", "PLAN_SUFFIX",
           "WPL_SUFFIX", "config_from_values", "holds_phrase", "params_yaml_block", "reason_of"]

UPLOAD_SERVICE = "~/upload_mission"
#: Longest time ``on_deactivate`` blocks the executor, s: LOITER's ACK, the worker closing the uploader and
#: the link, the flight thread ending.
DEACTIVATE_TIMEOUT_S = 3.0
#: Longest wait of ``on_deactivate`` (and ``close``) for LOITER's ACK before the link is closed, s (sent at once).
HOLD_TIMEOUT_S = 1.0
#: Time before ``on_deactivate``'s bound when a busy worker's link is closed under it (its reads end at once), s.
FORCE_CLOSE_MARGIN_S = 1.0


class _NotBuilt(Exception):
    """A mission that could not be built, with the status to report."""

    def __init__(self, message: str, status: UploadStatus = UploadStatus.INVALID_MISSION) -> None:
        super().__init__(message)
        self.status = status


@dataclass
class _Job:
    """One request to build (and maybe upload) the mission of a plan."""

    event: Any
    config: MavlinkConfig
    upload: bool
    reply: Any = None           # rclpy Future of a service call (-> (plan sequence, result)), or None
    built_at: float = 0.0       # perf_counter when the plan reached the extension, s


class NodeVehicle:
    """The vehicle adapter; see the module docstring."""

    def __init__(self, node: Any) -> None:
        self.node = node
        self._lock = threading.Lock()
        self._cv = threading.Condition(self._lock)
        declare_parameters(node)
        try:
            self.config = config_from_values(current_values(node))
        except ValueError as err:  # the planner's main() reports a ScenarioError in one line, exit 2
            raise ScenarioError(str(err)) from None
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._applied)

        self.outputs = MissionOutputs(node)
        self.wpl_path, self.plan_path = self.outputs.wpl_path, self.outputs.plan_path
        self._session: VehicleSession | None = None  # the kept session (worker thread opens and closes it)
        self._session_options: tuple | None = None    # the link_key its upload options were set from
        self._link_error = ""
        self._verified: tuple[FlyableMission, int, GeoOrigin, float] | None = None  # flyable mission on the vehicle
        self._board = UploadBoard()  # what /diagnostics shows (guarded by _lock)
        self._job: _Job | None = None             # waiting for the worker
        self._jobs: dict[int, _Job] = {}          # session upload job id -> job
        self._current_upload = 0                  # upload job id whose result the status shows
        self._done: list[tuple[_Job, UploadResult]] = []  # results to hand to the executor
        self._retire = False      # close the session's uploader (link parameters changed)
        self._closed = False
        self._active = False      # lifecycle: the link may be open (on_activate .. on_deactivate)
        self._link_request = 0    # incremented by on_activate/on_deactivate (guarded by _lock)
        self._link_done = 0       # the last request the worker has carried out

        self._wake = node.create_guard_condition(self._on_results)
        group = ReentrantCallbackGroup()
        self._service = node.create_service(Trigger, UPLOAD_SERVICE, self._on_service, callback_group=group,
                                            qos_profile=SERVICE_QOS)
        self.flight = NodeFlight(node, self._flight_request, self._resume_request)
        node.create_timer(POSE_PERIOD_S, lambda: self.flight.publish_pose(self._session, self.config.origin))
        self._thread = threading.Thread(target=self._work, name="mavlink-mission", daemon=True)
        self._thread.start()
        if self.config.enabled:
            node.get_logger().info(f"MAVLink: uploading {self.config.mode.replace('_', ' ')} to {self.config.url}; "
                                   f"mission file {self.wpl_path}")
        else:
            node.get_logger().info(f"MAVLink upload disabled (mavlink_url is empty); mission file {self.wpl_path}")

    # --- parameters ------------------------------------------------------------------------------

    def _validate(self, params: list) -> SetParametersResult:
        """The node's on-set-parameters callback: this adapter's parameters validated as a whole."""
        reason = refusal(self.node, params, self.config, self.flight.flying)
        return SetParametersResult(successful=not reason, reason=reason)

    def _applied(self, params: list) -> None:
        if not any(is_mine(p.name) for p in params):
            return
        config = config_from_values(current_values(self.node))
        with self._lock:
            old, self.config = self.config, config
            if old.link_key != config.link_key:
                if self._session is not None:
                    self._session.cancel_uploads()  # non-blocking; the worker closes the uploader (or the link)
                    self._retire = True
                if self._active:  # the worker opens the new link now (or closes the old one: mavlink_url empty)
                    self._link_request += 1
                self._cv.notify_all()
            if not config.enabled:
                self._board.state, self._board.message = "disabled", "disabled (mavlink_url is empty)"
            elif self._board.state == "disabled" and not self._active:
                self._board.state, self._board.message = "inactive", "inactive: MAVLink link closed"
            elif self._board.state == "disabled":
                self._board.state, self._board.message = "idle", "enabled: the next plan (or ~/upload_mission) is uploaded"
        self.node.get_logger().info(f"MAVLink parameters changed: {', '.join(p.name for p in params)}")
        self.node.publish_diagnostics()

    # --- inputs (executor thread) ----------------------------------------------------------------

    def on_plan(self, event: Any) -> None:
        """A new plan: hand it to the worker (build, mission files, upload in on_plan mode; not
        while a flight is running: in-flight replanning is not built yet)."""
        config = self.config
        in_flight = event.plan.first_step > 0  # the node replanned the rest of the flying mission
        if in_flight:
            upload = config.enabled and self.flight.flying
        else:
            upload = config.enabled and config.mode == "on_plan" and not self.flight.flying
            if self.flight.flying and config.enabled and config.mode == "on_plan":
                self.node.get_logger().warning(f"MAVLink: plan {event.sequence} not uploaded: a flight is running")
        self._enqueue(_Job(event, config, upload=upload, built_at=time.perf_counter()))

    def flying_plan(self) -> int | None:
        """:class:`~uav_cell_planner.ros.adapter.FlyingPlan`: the plan a flight prepares or flies, if any."""
        return self.flight.flying_plan()

    def flight_clock(self) -> tuple | None:
        """:class:`~uav_cell_planner.ros.adapter.FlightClock`: the mission clock of the flight, if one flies."""
        return self.flight.flight_clock()

    def on_message(self, record: Any) -> None:
        """Adapter interface: this adapter needs none of the node's messages."""

    def on_activate(self) -> None:
        """Lifecycle: the worker opens the link (if ``mavlink_url`` is set); does not wait for it."""
        with self._cv:
            self._active = True
            self._link_request += 1
            if self._board.state == "inactive":
                self._board.state = "idle"
                self._board.message = "no plan yet" if not self._board.latest_plan else \
                    "active again: the next plan (or ~/upload_mission) is uploaded"
            self._cv.notify_all()

    def on_deactivate(self) -> None:
        """Lifecycle: LOITER if a flight runs; cancel uploads; returns once the uploader and link are
        closed, within :data:`DEACTIVATE_TIMEOUT_S` (a worker still busy then, e.g. reading from a silent
        vehicle, has its link closed under it)."""
        deadline = time.monotonic() + DEACTIVATE_TIMEOUT_S
        flying = self.flight.stop("the node was deactivated")  # LOITER: the vehicle holds its position
        if flying:
            self.node.get_logger().warning("MAVLink: deactivated during a flight: LOITER commanded; closing the "
                                           "link ends the flight")
            self.flight.wait_held(HOLD_TIMEOUT_S)
        with self._cv:
            self._active = False
            dropped, self._job, session = self._job, None, self._session
            if session is not None:
                session.cancel_uploads()  # non-blocking: the worker closes it and the link
            self._link_request += 1
            request = self._link_request
            self._cv.notify_all()
        done = self._wait_link_done(request, deadline - FORCE_CLOSE_MARGIN_S)
        if not done and session is not None:
            session.link.close()  # the worker is busy on this link: what it waits for ends now
            done = self._wait_link_done(request, deadline)
        with self._cv:
            self._board.state, self._board.message = "inactive", "inactive: MAVLink link closed"
        if flying and not self.flight.wait_ended(max(0.0, deadline - time.monotonic())):
            self.node.get_logger().error("MAVLink: the flight thread did not end after the link closed")
        if dropped is not None and dropped.reply is not None:
            self._finish_later(dropped, UploadResult(UploadStatus.CANCELLED, "the node was deactivated",
                                                     Phase.HEARTBEAT, total_s=0.0))
        if not done:
            self.node.get_logger().error(f"MAVLink: the link was not closed within {DEACTIVATE_TIMEOUT_S:g} s of "
                                         f"deactivate; it closes when the worker is free")

    def _wait_link_done(self, request: int, until: float) -> bool:
        """Wait until the worker carried out link request ``request`` (or closed), at most until monotonic ``until``, s."""
        with self._cv:
            return self._cv.wait_for(lambda: self._link_done >= request or self._closed,
                                     max(0.0, until - time.monotonic()))

    def diagnostics(self) -> list[Any]:
        """``uav_cell_planner: mavlink`` and ``uav_cell_planner: flight``."""
        return [self.diagnostic_status(), self.flight.diagnostic_status(diagnostic_status)]

    async def _on_service(self, request: Any, response: Any) -> Any:
        """``~/upload_mission``: upload the last plan now; answers when the upload has ended."""
        config, event = self.config, self.node.last_plan
        if not self._active:
            response.success, response.message = False, "INACTIVE: the node is not active (MAVLink link closed)"
            return response
        if not config.enabled:
            response.success, response.message = False, "MAVLink upload disabled: mavlink_url is empty"
            return response
        if event is None:
            response.success, response.message = False, "no plan yet"
            return response
        reply = Future()
        self._enqueue(_Job(event, config, upload=True, reply=reply, built_at=time.perf_counter()))
        sequence, result = await reply  # the plan uploaded: a newer one if it came before the upload began
        response.success = result.ok
        response.message = f"plan {sequence}: {summary(result)}"
        return response

    def _enqueue(self, job: _Job) -> None:
        with self._cv:
            if self._closed or not self._active:
                return
            superseded, self._job = self._job, job
            if superseded is not None and superseded.reply is not None and not job.upload:
                # a service call still waiting uploads the plan that is newest when it starts
                job.upload, job.reply, job.config, superseded = True, superseded.reply, superseded.config, None
            if job.upload:
                self._board.last_plan = job.event.sequence
                self._board.state = "uploading"
                self._board.message = f"uploading plan {job.event.sequence} to {job.config.url}"
            elif not job.config.enabled:
                self._board.state, self._board.message = "disabled", "disabled (mavlink_url is empty)"
            else:  # on_service: the vehicle keeps what it has
                held = f"; vehicle holds: {holds_phrase(*self._board.holds)}"
                self._board.state = "idle"
                self._board.message = f"plan {job.event.sequence} not uploaded: waiting for ~/upload_mission{held}"
            self._board.latest_plan = job.event.sequence
            self._cv.notify_all()
        if superseded is not None and superseded.reply is not None:
            self._finish_later(superseded, UploadResult(UploadStatus.CANCELLED, "superseded by a newer plan",
                                                        Phase.HEARTBEAT, total_s=0.0))
        self.node.publish_diagnostics()

    # --- worker thread ------------------------------------------------------------------------------

    def _work(self) -> None:
        while True:
            with self._cv:
                while (self._job is None and not self._closed and not self._retire
                       and self._link_done == self._link_request):
                    self._cv.wait()
                if self._closed:
                    return
                job, self._job = self._job, None
                retire, self._retire = self._retire, False
                request, active, config = self._link_request, self._active, self.config
            if (retire or not active) and self._session is not None:
                self._session.close_uploader()  # reports what it still had as CANCELLED
            if request != self._link_done:  # a lifecycle transition or a new link: open or close the link
                if (not active or not config.enabled) and self._session is not None:
                    self._close_session()
                elif active and config.enabled:
                    self._session_for(config)  # an error is kept in _link_error; the next upload tries again
                with self._cv:
                    self._link_done = request
                    self._cv.notify_all()
            if job is None:
                continue
            if not active:
                self._cancel_deactivated(job)
                continue
            try:
                self._run(job)
            except Exception as err:  # a bug here (or a link closed under it by deactivate) must not kill the worker
                if self._active:
                    self._not_uploaded(job, f"mission not built: {err!r}")
                else:
                    self._cancel_deactivated(job)

    def _run(self, job: _Job) -> None:
        config, event = job.config, job.event
        began = time.perf_counter()
        session: VehicleSession | None = None
        if config.enabled and (job.upload or config.mission != "point_mass"):
            session = self._session_for(config)
            if session is None:
                self._not_uploaded(job, f"cannot open {config.url}: {self._link_error}", UploadStatus.CONNECTION_ERROR)
                return
        try:
            mission = self._build(job, session)
        except _NotBuilt as err:
            if not self._active:  # deactivated meanwhile (its link may have been closed under the build)
                self._cancel_deactivated(job)
            else:
                self._not_uploaded(job, str(err), err.status)
            return
        built = mission.built if isinstance(mission, FlyableMission) else mission
        build_ms = (time.perf_counter() - began) * 1e3
        self._write_files(built)
        with self._lock:
            self._board.build_ms, self._board.items = build_ms, len(built.items)
        if not self._active:  # deactivated meanwhile: nothing more is sent; a service call is answered
            self._cancel_deactivated(job)
            return
        if not job.upload or session is None:
            return
        with self._lock:
            job_id = session.submit(mission, self._on_report, label=event.sequence)
            self._jobs[job_id] = job
            self._current_upload = job_id
            self._board.last_plan = event.sequence

    def _cancel_deactivated(self, job: _Job) -> None:
        """``job`` taken by the worker is not uploaded: the node was deactivated (a service call is answered)."""
        if job.reply is not None:
            self._finish_later(job, UploadResult(UploadStatus.CANCELLED, "the node was deactivated",
                                                 Phase.HEARTBEAT, total_s=0.0))

    def _build(self, job: _Job, session: VehicleSession | None) -> BuiltMission | FlyableMission:
        """The mission of ``job``'s plan, by the session (a vehicle-timed one: limits read once per link)."""
        config, plan = job.config, job.event.plan
        options = config.build_options()
        try:
            if config.mission == "point_mass" or (config.mission == "auto" and session is None):
                return build_for_plan(plan, replace(options, kind="point_mass"))  # also without a link: the files
            if session is None:
                raise _NotBuilt("a vehicle-timed mission needs the vehicle's limits: mavlink_url is empty")
            try:
                if config.mission == "vehicle":
                    session.limits()
                elif session.limits_if_reported() is None:  # auto, and the vehicle reports no limits
                    return build_for_plan(plan, replace(options, kind="point_mass"))
            except LinkError as err:
                if config.mission == "auto":
                    raise _NotBuilt(f"NO_HEARTBEAT: {err}", UploadStatus.NO_HEARTBEAT) from None
                raise _NotBuilt(f"cannot read the vehicle's limits: {err}", UploadStatus.NO_HEARTBEAT) from None
            except ValueError as err:
                raise _NotBuilt(f"cannot read the vehicle's limits: {err}") from None
            if plan.first_step > 0 and session.flying_mission() is None:
                raise _NotBuilt("the rest of a mission, but no flight is running")
            return session.build(plan, options)
        except MissionRefused as err:
            raise _NotBuilt(f"refused: {err}") from None
        except ValueError as err:
            raise _NotBuilt(f"mission not built: {err}") from None

    def _session_for(self, config: MavlinkConfig) -> VehicleSession | None:
        """The kept session on ``config.url`` (opened, or reopened after its link was lost or the URL or
        key changed; new upload options for a change of the others)."""
        session = self._session
        if session is not None and (session.closed or (session.url, session.signing_key) != config.session_key):
            self._close_session()
            session = None
        if session is None:
            try:
                session = VehicleSession(config.url, signing_key=config.signing_key,
                                         heartbeat_timeout_s=config.heartbeat_timeout_s,
                                         upload_options=config.upload_options(), on_message=self.outputs.record_message,
                                         log=lambda s: self.node.get_logger().info(f"MAVLink: {s}"))
            except LinkError as err:
                self._link_error = str(err)
                return None
            with self._lock:
                self._session, self._session_options, self._link_error = session, config.link_key, ""
        elif self._session_options != config.link_key:
            session.reconfigure(config.heartbeat_timeout_s, config.upload_options())  # cancels its uploads
            self._session_options = config.link_key
        return session

    def _close_session(self) -> None:
        with self._lock:
            session, self._session = self._session, None
        if session is not None:
            session.close()  # reports its uploads CANCELLED

    def _flight_request(self) -> tuple:
        """For :class:`~.flight.NodeFlight`: the session and the verified vehicle-timed mission to fly."""
        config = self.config
        if not self._active:
            raise FlightError("INACTIVE", "the node is not active (MAVLink link closed)")
        if not config.enabled:
            raise FlightError("NO_LINK", "mavlink_url is empty")
        if config.mission == "point_mass":
            raise FlightError("NOT_VEHICLE_TIMED", "the mission is timed for a point mass: set "
                              "mavlink_mission:=auto or vehicle to fly on schedule")
        with self._lock:
            verified, session = self._verified, self._session
        if verified is None or session is None or session.closed:
            raise FlightError("NO_MISSION", "no verified vehicle-timed mission on the vehicle yet")
        mission, sequence, origin, v_max = verified
        return session, mission, sequence, origin, v_max, config.flight_options()

    def _resume_request(self) -> tuple:
        """For :class:`~.flight.NodeFlight` after an override (flight thread, blocking): the rest of the last
        plan's mission from where the vehicle is, with the time left (the session's
        :meth:`~uav_cell_planner.mavlink.session.VehicleSession.resume_mission` on that plan's planner: its
        layout, objective and smoothing), uploaded and verified; the tuple of :meth:`_flight_request` plus
        the vehicle time of mission time 0, s. Raises FlightError saying why not."""
        config = self.config
        if not self._active:
            raise FlightError("INACTIVE", "the node is not active (MAVLink link closed)")
        with self._lock:
            session = self._session
        event = self.node.last_plan
        if session is None or session.closed:
            raise FlightError("NO_LINK", "the MAVLink link is closed")
        if event is None:
            raise FlightError("NO_MISSION", "no plan to resume")
        options = replace(config.build_options(), kind="vehicle", spare_factor=1)
        plan = event.plan
        try:
            mission, rest, zero_vt = session.resume_mission(event.planner, plan.objective, plan.smoothing, options,
                                                            config.resume_margin_s, mission=plan.mission)
        except InfeasibleRemainderError as err:
            raise FlightError("RESUME_REFUSED", str(err)) from None
        except (MissionRefused, LinkError, ValueError) as err:
            raise FlightError("RESUME_REFUSED", f"the resumed rest cannot be built: {err}") from None
        report = session.upload(mission, label=event.sequence)
        if not report.verified:
            raise FlightError("RESUME_REFUSED", f"the resumed rest was not uploaded: {report.result.status.value}: "
                              f"{report.result.message}")
        self.node.get_logger().info(f"MAVLink: plan {event.sequence}: the resumed rest from t = "
                                    f"{rest.start_time_s:g} s is on the vehicle, verified")
        return session, mission, event.sequence, config.origin, plan.mission.v_max, config.flight_options(), zero_vt

    def _not_uploaded(self, job: _Job, why: str, status: UploadStatus = UploadStatus.INVALID_MISSION) -> None:
        """``job``'s mission could not be built or sent (shown if nothing newer waits)."""
        result = UploadResult(status, why, Phase.HEARTBEAT, total_s=0.0)
        with self._lock:
            if self._job is None:
                self._board.state, self._board.message, self._board.last = "failed", f"plan {job.event.sequence}: {why}", result
                self._board.counts["failed"] += 1
        self._finish_later(job, result)

    def _write_files(self, built: BuiltMission) -> None:
        """The mission files next to the log (:class:`~.vehicle_outputs.MissionOutputs`); an error is logged once."""
        error = self.outputs.write_files(built)
        with self._lock:
            if error and error != self._board.wpl_error:
                self.node.get_logger().error(error)
            self._board.wpl_error = error

    # --- results (uploader thread -> executor) -------------------------------------------------------

    def _on_report(self, job_id: int, report: UploadReport) -> None:
        """The session's upload callback (its uploader thread)."""
        result = report.result
        with self._lock:
            job = self._jobs.pop(job_id, None)
        if job is None:
            return
        values = {k: json_safe(v) for k, v in result.to_dict().items()} | {"plan": job.event.sequence}
        self.outputs.publish_record("received", "UPLOAD_RESULT", values)
        with self._lock:
            self._read_back(job, report)
            if report.verified:
                assert isinstance(report.mission, FlyableMission)
                self._verified = (report.mission, job.event.sequence, job.config.origin, job.event.plan.mission.v_max)
            elif result.ok or report.reached:
                self._verified = None  # the vehicle now holds a point-mass mission, or not this one
        if report.swapped:
            self.node.get_logger().info(f"MAVLink: plan {job.event.sequence} (the rest of the mission) is on "
                                        f"the vehicle: swapping it in")
        elif report.verified and job.event.plan.first_step == 0 and job.config.autostart:
            problem = self.flight.start(start_at_ns=job.event.mission_start_ns)
            if problem:
                self.node.get_logger().warning(f"MAVLink: autostart of plan {job.event.sequence}: {problem}")
        with self._lock:
            if job_id == self._current_upload:
                self._board.last = result
                self._board.plan_to_result_s = time.perf_counter() - job.built_at
                message = f"plan {job.event.sequence}: {summary(result)}"
                if not result.ok:
                    message += f"; vehicle holds: {holds_phrase(*self._board.holds)}"
                if result.ok:
                    self._board.state, self._board.message = "verified", message
                elif result.status is not UploadStatus.CANCELLED:
                    self._board.state, self._board.message = "failed", message
                elif self._job is None:  # cancelled and nothing newer waiting (e.g. the link changed)
                    self._board.state, self._board.message = "cancelled", message
            key = "verified" if result.ok else "cancelled" if result.status is UploadStatus.CANCELLED else "failed"
            self._board.counts[key] += 1
        self._finish_later(job, result)

    def _read_back(self, job: _Job, report: UploadReport) -> None:
        """Take what the vehicle holds from ``report`` (under ``_lock``), if the transfer reached it."""
        if not report.reached:
            return
        holds = VehicleMission.OURS if report.result.ok else report.result.vehicle_holds
        plan = job.event.sequence if holds is VehicleMission.OURS else 0
        self._board.holds = (holds, plan, report.result.vehicle_items)
        self._board.verified_plan = plan

    def _finish_later(self, job: _Job, result: UploadResult) -> None:
        """Queue ``result`` for the executor (publish /diagnostics, answer a service call)."""
        with self._lock:
            self._done.append((job, result))
        try:
            self._wake.trigger()
        except Exception:  # the node is being destroyed
            pass

    def _on_results(self) -> None:
        """Guard condition callback (executor thread)."""
        with self._lock:
            done, self._done = self._done, []
        for job, result in done:
            if result.status is UploadStatus.CANCELLED:
                self.node.get_logger().info(f"MAVLink upload of plan {job.event.sequence} cancelled: {result.message}")
            elif result.ok:
                self.node.get_logger().info(f"MAVLink: plan {job.event.sequence}: {summary(result)}")
            else:
                self.node.get_logger().error(f"MAVLink upload of plan {job.event.sequence} failed: "
                                             f"{reason_of(result)}: {result.message}")
            if job.reply is not None and not job.reply.done():
                job.reply.set_result((job.event.sequence, result))
        if done:
            self.node.publish_diagnostics()

    # --- outputs ----------------------------------------------------------------------------------

    def diagnostic_status(self) -> Any:
        """``uav_cell_planner: mavlink`` (:func:`~.vehicle_status.board_status`)."""
        with self._lock:
            board, config, session = self._board, self.config, self._session
            values = board.values(config, session is not None and not session.closed, str(self.wpl_path))
            values["records_not_published"] = self.outputs.records_not_published
            state, message, last, wpl_error = board.state, board.message, board.last, board.wpl_error
        return board_status(config, state, message, last, values, wpl_error, self.node.get_fully_qualified_name())

    def close(self) -> None:
        """Stop the worker, leave a flying vehicle holding its position (the flight ends ``stopped``: the
        node is shutting down), cancel the upload in flight (reported CANCELLED), close the session and
        wait for the flight thread (at most :data:`~.flight.CLOSE_TIMEOUT_S`)."""
        with self._cv:
            self._closed = True
            self._cv.notify_all()
        self._thread.join(5.0)  # the worker owns the session until it has ended
        self.flight.close()  # a flight: LOITER; it ends "stopped" once the link is closed
        self.flight.wait_held(HOLD_TIMEOUT_S)
        self._close_session()
        if not self.flight.wait_ended(CLOSE_TIMEOUT_S):
            self.node.get_logger().error(f"MAVLink: the flight thread did not end within {CLOSE_TIMEOUT_S:g} s of "
                                         f"closing the link")


if __name__ == "__main__":
    sys.stdout.write(params_yaml_block())
