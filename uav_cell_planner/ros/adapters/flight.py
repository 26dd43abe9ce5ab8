"""The flight part of the planner node's vehicle adapter (:mod:`.vehicle`): starting a
verified vehicle-timed mission, flying it by
:meth:`~uav_cell_planner.mavlink.session.VehicleSession.fly` on a thread of its own (the session
decides what is commanded: preparation, the closed loop, rests swapped in, the safe end), and
what the node shows of it.

- ``~/start_mission`` (std_srvs/Trigger): prepares the flight (ready, mission on the vehicle
  verified, GUIDED take-off, hover at the run-up point) and starts it; answers once the vehicle is
  in AUTO (success) or the start failed (the reason). After an override it resumes instead: the
  rest of the last plan's mission is replanned from where the vehicle is with the time left
  (:meth:`~uav_cell_planner.mavlink.session.VehicleSession.resume_mission`), uploaded, verified and
  flown on the old mission clock; refused by name (``RESUME_REFUSED``) when the deadline can no
  longer be met, the flight then stays ``overridden`` and nothing is commanded. A resumed flight
  takes no rest replanned in flight (its flight clock is not offered to the planner). ``mavlink_autostart`` starts it by itself
  after each verified upload, switching to AUTO at ``mission start - runup_s`` on the ROS clock.
- Topics (published through ``node.publish``, so the MCAP recorder writes them):
  ``vehicle_pose`` (geometry_msgs/PoseStamped, map frame, ENU: z = height above home,
  orientation = heading of travel) from telemetry at :data:`POSE_PERIOD_S`; during a flight
  ``planned_pose`` (where the plan puts the vehicle now, same conventions) and
  ``flight_progress`` (std_msgs/Float64MultiArray, the values of :data:`PROGRESS_FIELDS`, labelled
  in ``layout.dim[0].label``), at most every :data:`PROGRESS_PERIOD_S` of vehicle time.
- :meth:`NodeFlight.stop` (the node's *deactivate*): the session's stop, LOITER (the vehicle holds its position;
  commanded on a thread of its own, :meth:`NodeFlight.wait_held`), and the flight ends ``stopped`` (WARN) when its
  link is closed.
- /diagnostics ``uav_cell_planner: flight``: ``idle`` / ``preparing`` / ``flying`` / ``finished``
  / ``failed`` / ``stopped`` / ``overridden`` (a pilot, another ground station or a failsafe switched
  the vehicle out of AUTO: the node commands nothing more, WARN) / ``link lost`` (no telemetry for the
  flight's limit: the vehicle is left to its mission and its failsafe, ERROR); while flying the
  schedule error (s, m), the predicted arrival and the current item (WARN with the predicted arrival
  when the deadline is at risk, WARN ``link lost since t = ... s`` during a telemetry outage, with
  ``link_lost_since_s``); when finished the flight's
  figures (:meth:`~uav_cell_planner.mavlink.flight.FlightReport.summary`), which ``uav-cell-replay --summary`` reports.
"""
from __future__ import annotations

import math
import threading
import time
from typing import Any, Callable

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.qos import QoSProfile
from rclpy.task import Future
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from std_srvs.srv import Trigger

from ...mavlink.flight import FlightError, FlightOptions, vehicle_xy
from ...mavlink.flyable import FlyableMission
from ...mavlink.geodesy import GeoOrigin
from ...mavlink.link import LinkError, Telemetry
from ...mavlink.schedule import Progress
from ...mavlink.session import FlightClockReading, VehicleSession
from ..interfaces import FLIGHT_DIAGNOSTIC as DIAGNOSTIC_NAME, SERVICE_QOS

START_SERVICE = "~/start_mission"
VEHICLE_POSE_TOPIC = "vehicle_pose"
PLANNED_POSE_TOPIC = "planned_pose"
FLIGHT_PROGRESS_TOPIC = "flight_progress"
#: vehicle_pose period, s (wall).
POSE_PERIOD_S = 0.2
#: Shortest vehicle time between two progress messages, s.
PROGRESS_PERIOD_S = 0.2
#: Why a flight ends when the node is destroyed during it (its status is ``stopped``).
SHUTDOWN_REASON = "the node is shutting down"
#: Longest wait of the node's close for the flight thread to end once the link is closed, s.
CLOSE_TIMEOUT_S = 5.0
#: The values of ``flight_progress``, in order.
PROGRESS_FIELDS = ("t_s", "late_s", "behind_m", "error_m", "cross_m", "speed_cmd_mps", "predicted_arrival_s",
                   "mission_seq", "ground_speed_mps")


def _pose(stamp_ns: int, frame_id: str, xy: np.ndarray, z: float, heading_rad: float) -> Any:
    msg = PoseStamped()
    msg.header.frame_id = frame_id
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = float(xy[0]), float(xy[1]), float(z)
    msg.pose.orientation.z, msg.pose.orientation.w = math.sin(heading_rad / 2), math.cos(heading_rad / 2)
    return msg


class NodeFlight:
    """Flights of the node (see the module docstring); owned by :class:`~.vehicle.NodeVehicle`.

    :param node: the planner node.
    :param session_for_flight: returns ``(VehicleSession, FlyableMission, plan sequence, origin,
        v_max, FlightOptions)`` of the verified vehicle-timed mission to fly, or raises FlightError saying why there
        is none.
    :param resume_for_flight: after an override: the same tuple plus the vehicle time of mission time 0
        (s) of the resumed rest, uploaded and verified (blocking; called on the flight thread), or
        raises FlightError saying why not (``RESUME_REFUSED`` when the deadline can no longer be met).
    """

    def __init__(self, node: Any, session_for_flight: Callable[[], tuple],
                 resume_for_flight: Callable[[], tuple] | None = None) -> None:
        self.node = node
        self._session_for_flight = session_for_flight
        self._resume_for_flight = resume_for_flight
        self._resumed = False  # the flight running is a resumed rest (no in-flight rests: see flight_clock)
        self._lock = threading.Lock()
        self._state, self._message = "idle", "no flight yet"
        self._values: dict[str, object] = {}
        self._summary: dict[str, object] = {}
        self._thread: threading.Thread | None = None
        self._replies: list[tuple[Any, bool, str]] = []
        self._pending_reply: Any = None
        self._last_progress_vt = -math.inf
        self._qos = QoSProfile(depth=10)
        self.pose_pub = node.create_publisher(PoseStamped, VEHICLE_POSE_TOPIC, self._qos)
        self.planned_pub = node.create_publisher(PoseStamped, PLANNED_POSE_TOPIC, self._qos)
        self.progress_pub = node.create_publisher(Float64MultiArray, FLIGHT_PROGRESS_TOPIC, self._qos)
        self._wake = node.create_guard_condition(self._on_wake)
        node.create_service(Trigger, START_SERVICE, self._on_start, callback_group=ReentrantCallbackGroup(),
                            qos_profile=SERVICE_QOS)
        self._session: VehicleSession | None = None  # the session of the flight (the last started)
        self._sequence = 0                 # plan flown now
        self._stop_reason = ""  # set by stop(): the flight thread ends as "stopped"
        self._closed = False    # close(): the node is being destroyed; the flight thread no longer calls it
        self._hold: threading.Thread | None = None  # stop()'s LOITER command

    # --- telemetry -> vehicle_pose (executor timer of the owner) ---------------------------------------

    def publish_pose(self, session: VehicleSession | None, origin: GeoOrigin) -> None:
        """Publish ``vehicle_pose`` from the session's latest position (if any)."""
        if session is None or session.closed:
            return
        t = session.telemetry()
        if not math.isfinite(t.lat_deg):
            return
        xy = vehicle_xy(t, origin)
        heading = math.atan2(t.vel_ned_mps[0], t.vel_ned_mps[1])  # ENU: from east, counter-clockwise
        self.node.publish(self.pose_pub, _pose(self.node.get_clock().now().nanoseconds, "map", xy, t.relative_alt_m,
                                               heading), self._qos)

    @property
    def flying(self) -> bool:
        with self._lock:
            return self._state in ("preparing", "flying")

    def status(self) -> tuple[str, str]:
        """(status, message) of the flight: ``idle``, ``preparing``, ``flying``, ``finished``, ``failed`` or ``stopped``."""
        with self._lock:
            return self._state, self._message

    def flight_clock(self) -> FlightClockReading | None:
        """(mission time now s, plan flown, earliest switch s) once the mission clock runs, else None
        (:meth:`~uav_cell_planner.mavlink.session.VehicleSession.flight_clock`)."""
        with self._lock:
            if self._state != "flying" or self._session is None or self._resumed:
                return None  # a resumed rest is not a plan of the node's chains: no rest continues it
            session = self._session
        return session.flight_clock()

    def flying_plan(self) -> int | None:
        """The plan a flight prepares or flies (the last swapped in), or None; a resumed rest is none of the node's."""
        with self._lock:
            return self._sequence if self._state in ("preparing", "flying") and not self._resumed else None

    def _on_swapped(self, mission: FlyableMission, sequence: int) -> None:
        """The flight took over the rest of plan ``sequence`` (flight thread)."""
        with self._lock:
            self._sequence = sequence
            self._values["plan"] = sequence
            self._message = f"flying plan {sequence} (replanned in flight)"

    # --- start ------------------------------------------------------------------------------------

    async def _on_start(self, request: Any, response: Any) -> Any:
        """``~/start_mission``: answers when the vehicle is in AUTO, or why it is not."""
        reply = Future()
        problem = self.start(reply)
        if problem:
            response.success, response.message = False, problem
            return response
        response.success, response.message = await reply
        return response

    def start(self, reply: Any = None, start_at_ns: int | None = None) -> str:
        """Start a flight thread; returns '' or why not. ``reply`` (rclpy Future) gets (ok, message)
        once AUTO is on or the start failed; ``start_at_ns``: switch to AUTO at this ROS time. After an
        override (``~/start_mission`` only) it resumes: the rest from where the vehicle is, with the time left."""
        with self._lock:
            if self._state in ("preparing", "flying"):
                return f"a flight is already {self._state}"
            if self._state == "overridden" and start_at_ns is None and self._resume_for_flight is not None:
                self._resumed = True
                self._launch("resuming after the override", reply, self._resume, (self._message,))
            else:
                try:
                    session, mission, sequence, origin, v_max, options = self._session_for_flight()
                except FlightError as err:
                    return str(err)
                self._session, self._sequence, self._resumed = session, sequence, False
                self._values = {"plan": sequence}
                self._launch(f"preparing plan {sequence}", reply, self._fly,
                             (session, mission, sequence, origin, v_max, options, start_at_ns))
        self._kick()
        return ""

    def _launch(self, message: str, reply: Any, target: Callable[..., None], args: tuple) -> None:
        """With the lock held: the state ``preparing`` and the flight thread running ``target(*args)``."""
        self._stop_reason = ""
        self._state, self._message = "preparing", message
        self._pending_reply = reply
        self._last_progress_vt = -math.inf
        self._thread = threading.Thread(target=target, args=args, name="vehicle-flight", daemon=True)
        self._thread.start()

    def _resume(self, overridden: str) -> None:
        """The flight thread of a resume: the resumed rest uploaded and verified, then flown on the old clock;
        refused, the flight stays ``overridden`` (nothing was commanded) and the call says why."""
        assert self._resume_for_flight is not None
        try:
            session, mission, sequence, origin, v_max, options, zero_vt = self._resume_for_flight()
        except FlightError as err:
            with self._lock:
                self._state, self._message = "overridden", f"{overridden}; resume refused: {err}"
            self._log("warning", f"flight: resume refused: {err}")
            self._answer(False, f"resume refused: {err}")  # (and /diagnostics at once)
            return
        with self._lock:
            self._session, self._sequence = session, sequence
            self._values = {"plan": sequence, "resumed_from_s": mission.reference.times_s[0]}
            self._message = f"resuming plan {sequence} from t = {float(mission.reference.times_s[0]):.1f} s"
        self._fly(session, mission, sequence, origin, v_max, options, None, resume_zero_vt=zero_vt)

    def _fly(self, session: VehicleSession, mission: FlyableMission, sequence: int, origin: GeoOrigin, v_max: float,
             options: FlightOptions, start_at_ns: int | None, resume_zero_vt: float | None = None) -> None:
        def before_auto() -> None:
            """At the run-up point: wait for the start time (autostart), then the node shows the flight."""
            if start_at_ns is not None:
                auto_at = start_at_ns - int(mission.runup_s * 1e9)
                while self.node.get_clock().now().nanoseconds < auto_at:
                    if self._stop_reason:
                        raise FlightError("STOPPED", self._stop_reason)
                    time.sleep(0.01)
            resumed = resume_zero_vt is not None
            with self._lock:
                self._state = "flying"
                self._message = f"flying plan {sequence}" + (" (resumed)" if resumed else "")
            self._answer(True, f"plan {sequence}: resumed: the rest from t = {float(mission.reference.times_s[0]):.1f} s "
                         f"(AUTO at its start)" if resumed else f"plan {sequence}: flying (AUTO), mission clock starts at L_s")

        try:
            report = session.fly(mission, origin, v_max, options, label=sequence, before_auto=before_auto,
                                 on_progress=lambda p, t, xy: self._on_progress(p, t, xy, mission),
                                 on_swapped=self._on_swapped, log=self._flight_line, resume_zero_vt=resume_zero_vt)
            summary = report.summary()
            with self._lock:
                self._state = "finished"
                sequence = self._sequence
                self._message = (f"plan {sequence}: goal passed at {report.arrival_s:.2f} s (T = {mission.duration_s:g} s, "
                                 f"{summary['arrival_error_pct']:+.2f} %), median error {summary['error_median_m']:.1f} m")
                self._summary = summary
            self._log("info", f"flight: {self._message}")
        except FlightError as err:
            if err.hands_off and not self._stop_reason:  # a pilot or failsafe took over, or the link is gone
                self._hands_off(sequence, err)
            else:
                self._ended_by_error(sequence, err)
        except Exception as err:
            self._ended_by_error(sequence, err)
        self._kick()

    def _flight_line(self, line: str) -> None:
        """A line of the session's flight: on the node's log; an outage or its end also on /diagnostics at once."""
        self._log("warning" if line.startswith("link lost") else "info", f"flight: {line}")
        if line.startswith(("link lost", "link back")):
            self._kick()

    def _hands_off(self, sequence: int, err: FlightError) -> None:
        """The flight ended with the project no longer in charge: it commands nothing more."""
        state = "overridden" if err.reason == "OVERRIDDEN" else "link lost"
        with self._lock:
            self._state, self._message = state, f"plan {sequence}: {err}"
        self._log("warning" if state == "overridden" else "error", f"flight: {self._message}")
        self._answer(False, self._message)

    def _ended_by_error(self, sequence: int, err: Exception) -> None:
        """The flight ended early: ``stopped`` after :meth:`stop` (LOITER was commanded, the link
        closed under the flight), else ``failed``."""
        if not self._stop_reason:
            self._failed(sequence, err)
            return
        with self._lock:
            self._state, self._message = "stopped", f"plan {sequence}: stopped ({self._stop_reason}): LOITER"
        self._log("warning", f"flight: {self._message}")
        self._answer(False, self._message)

    def _log(self, level: str, message: str) -> None:
        """Log on the node's logger at ``level`` (flight thread), unless the node is being destroyed."""
        if self._closed:
            return
        logger = self.node.get_logger()  # one call site per severity (rclpy refuses a severity change at one)
        if level == "info":
            logger.info(message)
        elif level == "warning":
            logger.warning(message)
        else:
            logger.error(message)

    def _failed(self, sequence: int, err: Exception) -> None:
        """The flight failed (the session left the vehicle holding its position): say why."""
        what = str(err) if isinstance(err, (FlightError, LinkError)) else f"internal error {err!r}"
        with self._lock:
            self._state, self._message = "failed", f"plan {sequence}: {what}"
        self._log("error", f"flight failed: {err if isinstance(err, (FlightError, LinkError)) else repr(err)}")
        self._answer(False, f"plan {sequence}: {what}")

    def stop(self, reason: str) -> bool:
        """End a running flight: the session holds the vehicle's position (LOITER), commanded on a thread
        of its own (:meth:`wait_held` waits for its ACK), so the caller is not blocked; the flight thread
        ends ``stopped`` once the caller closes the link. False if no flight runs."""
        with self._lock:
            thread, session = self._thread, self._session
            if thread is None or not thread.is_alive():
                return False
            self._stop_reason = reason
        if session is not None:
            hold = threading.Thread(target=session.stop, name="vehicle-hold", daemon=True)
            self._hold = hold
            hold.start()
        return True

    def wait_held(self, timeout_s: float) -> bool:
        """Wait at most ``timeout_s`` (s) for :meth:`stop`'s LOITER to be answered; True if it was (or none runs)."""
        hold = self._hold
        if hold is not None:
            hold.join(timeout_s)
        return hold is None or not hold.is_alive()

    def wait_ended(self, timeout_s: float) -> bool:
        """Wait for the flight thread to end (after :meth:`stop` and the link closed); True if it has."""
        thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout_s)
        return thread is None or not thread.is_alive()

    def _answer(self, ok: bool, message: str) -> None:
        with self._lock:
            reply, self._pending_reply = self._pending_reply, None
            if reply is not None:
                self._replies.append((reply, ok, message))
        self._kick()

    def _kick(self) -> None:
        if self._closed:  # the node is being destroyed
            return
        try:
            self._wake.trigger()
        except Exception:  # the node is being destroyed
            pass

    def _on_wake(self) -> None:
        """Guard condition (executor): answer waiting service calls, publish /diagnostics."""
        with self._lock:
            replies, self._replies = self._replies, []
        for reply, ok, message in replies:
            if not reply.done():
                reply.set_result((ok, message))
        self.node.publish_diagnostics()

    # --- in flight (flight thread) ------------------------------------------------------------------

    def _on_progress(self, p: Progress, t: Telemetry, xy: np.ndarray, mission: FlyableMission) -> None:
        if self._closed:  # the node is being destroyed: nothing more is published
            return
        values = {"t_s": p.t_s, "late_s": p.late_s, "behind_m": p.behind_m, "error_m": p.error_m,
                  "cross_m": p.cross_m, "speed_cmd_mps": p.speed_cmd_mps, "predicted_arrival_s": p.predicted_arrival_s,
                  "mission_seq": float(t.mission_seq), "ground_speed_mps": t.ground_speed_mps}
        with self._lock:
            self._values.update(values, deadline_at_risk=p.deadline_at_risk)
        if t.vehicle_time_s - self._last_progress_vt < PROGRESS_PERIOD_S:
            return
        self._last_progress_vt = t.vehicle_time_s
        now = self.node.get_clock().now().nanoseconds
        self.node.publish(self.planned_pub, _pose(now, "map", np.asarray(p.planned_xy_m), mission.height_m,
                                                  p.planned_heading_rad), self._qos)
        msg = Float64MultiArray()
        msg.layout.dim = [MultiArrayDimension(label=",".join(PROGRESS_FIELDS), size=len(PROGRESS_FIELDS),
                                              stride=len(PROGRESS_FIELDS))]
        msg.data = [float(values[f]) for f in PROGRESS_FIELDS]
        self.node.publish(self.progress_pub, msg, self._qos)
        if p.deadline_at_risk:
            self._kick()  # WARN on /diagnostics at once

    # --- status -----------------------------------------------------------------------------------------

    def diagnostic_status(self, diagnostic_status: Callable[..., Any]) -> Any:
        """``uav_cell_planner: flight`` (built with the adapter seam's ``diagnostic_status``)."""
        with self._lock:
            state, message = self._state, self._message
            values = {"status": state, **self._values}
            if state == "finished":
                values.update(self._summary)
        session = self._session
        lost = session.link_lost_since() if session is not None and state == "flying" else None
        level = "ERROR" if state in ("failed", "link lost") else "WARN" if values.get("deadline_at_risk") or \
            state in ("stopped", "overridden") or lost is not None else "OK"
        if lost is not None:
            values["link_lost_since_s"] = lost
            message = f"{message}: link lost since t = {lost:.1f} s (the vehicle flies its mission on its own)"
        elif level == "WARN" and state == "flying":
            message = f"{message}: deadline at risk, predicted arrival {values.get('predicted_arrival_s', math.nan):.1f} s"
        return diagnostic_status(level, DIAGNOSTIC_NAME, message, self.node.get_fully_qualified_name(), values)

    def close(self) -> None:
        """The node is being destroyed: a running flight is stopped (the session's stop: LOITER) and ends
        ``stopped`` (:data:`SHUTDOWN_REASON`) once the owner closes the link (then :meth:`wait_ended`); from
        now on the flight thread no longer calls the node."""
        if self.stop(SHUTDOWN_REASON):
            self.node.get_logger().warning(f"flight: stopping: {SHUTDOWN_REASON}: LOITER commanded")
        self._closed = True
