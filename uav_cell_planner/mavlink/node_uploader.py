"""Planner-node extension that uploads each plan to an autopilot: ``uav_cell_planner.mavlink.node_uploader:attach``.

Attach it after the MCAP recorder (it uses ``node.mcap_log``). Through the node's seams
(:mod:`uav_cell_planner.ros.extensions`):

- **Parameters** (:data:`MAVLINK_PARAMS`, validated as a whole on every change, refused with the
  reason): ``mavlink_url`` (pymavlink connection string, empty disables uploading),
  ``mavlink_upload`` (``on_plan``: every new plan; ``on_service``: only on ``~/upload_mission``),
  ``origin_lat``/``origin_lon``/``origin_alt`` (geodetic anchor of the ``map`` frame),
  ``mavlink_home_item``, ``mavlink_tolerance`` and the protocol's timeouts and retries. A change
  applies to the next upload; a change of the link (URL, timeouts, retries) cancels the one in flight.
- **Plan listener** (executor thread): only stores the plan and wakes this extension's worker
  thread, which builds the mission (7 ms for the paper plan, more than the 2 ms of planning, so
  not on the executor), writes the ``.waypoints`` file and hands the items to a
  :class:`~.upload.MissionUploader` (its own thread). A newer plan cancels the upload in flight.
- **Service** ``~/upload_mission`` (std_srvs/Trigger): uploads the last plan, whatever the mode,
  and answers when the upload has ended (success = verified, message = the result). It is an
  ``async`` callback in its own reentrant callback group awaiting an rclpy Future, so the
  executor goes on planning and publishing while the upload runs.
- **/diagnostics**: ``uav_cell_planner: mavlink`` (:meth:`NodeUploader.diagnostic_status`).
  Results arrive on the uploader's thread; they are stored under a lock and a guard condition
  (``trigger()`` is thread-safe) wakes the executor, which publishes /diagnostics and answers the
  service there: no ROS entity is used from a foreign thread.
- **MCAP log** (``node.mcap_log``, thread-safe): every mission item, count, clear and ACK sent,
  every ACK received, and the result of each upload (kind ``UPLOAD_RESULT``) on ``/mavlink/mission``.
- **WPL file**: the mission of the latest plan (each plan, uploaded or not) as QGC WPL 110 in
  ``<log base name>_mission.waypoints`` next to the MCAP file (or next to where the default log
  would go when recording is off), replaced atomically: one file per run, always the mission the
  vehicle should hold; the MCAP log keeps every one that was sent.
"""
from __future__ import annotations

import json
import math
import os
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from ..core import ScenarioError
from ..ros.parameters import ParamSpec
from .geodesy import DEFAULT_ORIGIN, GeoOrigin
from .mission import DEFAULT_TOLERANCE_M, BuiltMission, mission_from_plan
from .upload import (DEFAULT_HEARTBEAT_TIMEOUT_S, DEFAULT_ITEM_TIMEOUT_S, DEFAULT_RETRIES, DEFAULT_TIMEOUT_S,
                     MissionTransfer, MissionUploader, Phase, UploadResult, UploadStatus, check_url)
from .wpl import write_wpl

DIAGNOSTIC_NAME = "uav_cell_planner: mavlink"
UPLOAD_SERVICE = "~/upload_mission"
MODES = ("on_plan", "on_service")
#: Suffix of the WPL file after the log's base name.
WPL_SUFFIX = "_mission.waypoints"
#: Messages recorded in the MCAP log, by direction (the read-back's requests and items are not).
RECORDED = {"sent": frozenset({"MISSION_CLEAR_ALL", "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ACK"}),
            "received": frozenset({"MISSION_ACK"})}

_HOME_ITEM = "mavlink_home_item"

#: The extension's parameters (``mavlink_home_item``, a bool, is declared apart: ParamSpec has no bool).
MAVLINK_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("mavlink_url", "", "pymavlink connection string of the autopilot (udpout:HOST:PORT, udpin:HOST:PORT, "
              "tcp:HOST:PORT, tcpin:HOST:PORT); empty disables uploading", "string"),
    ParamSpec("mavlink_upload", MODES[0], "when to upload: on_plan (every new plan) or on_service (only when "
              "~/upload_mission is called)", "string", choices=MODES),
    ParamSpec("origin_lat", DEFAULT_ORIGIN.lat_deg, "latitude of the map frame origin, deg north (WGS-84)", "double",
              minimum=-90.0, maximum=90.0),
    ParamSpec("origin_lon", DEFAULT_ORIGIN.lon_deg, "longitude of the map frame origin, deg east (WGS-84)", "double",
              minimum=-180.0, maximum=180.0),
    ParamSpec("origin_alt", DEFAULT_ORIGIN.alt_m, "WGS-84 ellipsoidal height of the map frame origin (the ground), m",
              "double", minimum=-1000.0, maximum=10000.0),
    ParamSpec("mavlink_tolerance", DEFAULT_TOLERANCE_M, "largest distance of the mission from the plan at any "
              "time when merging legs, m", "double", minimum=0.0, maximum=100.0),
    ParamSpec("mavlink_timeout", DEFAULT_TIMEOUT_S, "mission protocol timeout per operation (clear, count, "
              "request list, silence between requests), s", "double", minimum=0.0, maximum=60.0,
              exclusive_minimum=True),
    ParamSpec("mavlink_item_timeout", DEFAULT_ITEM_TIMEOUT_S, "per-item re-request timeout of the read-back, s",
              "double", minimum=0.0, maximum=10.0, exclusive_minimum=True),
    ParamSpec("mavlink_retries", DEFAULT_RETRIES, "re-sends per awaited answer before an upload fails", "integer",
              minimum=0, maximum=100),
    ParamSpec("mavlink_heartbeat_timeout", DEFAULT_HEARTBEAT_TIMEOUT_S, "how long to wait for the autopilot's "
              "heartbeat before NO_HEARTBEAT, s", "double", minimum=0.0, maximum=60.0, exclusive_minimum=True),
)
_HOME_ITEM_DESCRIPTION = "item 0 is home (ArduPilot's convention); false for PX4"
_SPECS = {s.name: s for s in MAVLINK_PARAMS}
_LINK_FIELDS = ("url", "timeout_s", "item_timeout_s", "retries", "heartbeat_timeout_s", "home_item")


@dataclass(frozen=True)
class MavlinkConfig:
    """The validated parameters (see :data:`MAVLINK_PARAMS` for units)."""

    url: str
    mode: str
    origin: GeoOrigin
    home_item: bool
    tolerance_m: float
    timeout_s: float
    item_timeout_s: float
    retries: int
    heartbeat_timeout_s: float

    @property
    def enabled(self) -> bool:
        return bool(self.url)

    @property
    def link_key(self) -> tuple:
        """What the uploader is made with: a change needs a new one."""
        return tuple(getattr(self, f) for f in _LINK_FIELDS)

    def uploader_options(self) -> dict[str, Any]:
        return {"timeout_s": self.timeout_s, "item_timeout_s": self.item_timeout_s, "retries": self.retries,
                "heartbeat_timeout_s": self.heartbeat_timeout_s, "home_item": self.home_item}


def config_from_values(values: Mapping[str, Any]) -> MavlinkConfig:
    """Validated config from coerced parameter values (missing names take their defaults).

    :raises ValueError: a malformed URL or an invalid option, naming the value.
    """
    v = {s.name: s.default for s in MAVLINK_PARAMS} | {_HOME_ITEM: True} | dict(values)
    url = str(v["mavlink_url"]).strip()
    if url:
        check_url(url)
    config = MavlinkConfig(
        url=url, mode=v["mavlink_upload"],
        origin=GeoOrigin(float(v["origin_lat"]), float(v["origin_lon"]), float(v["origin_alt"])),
        home_item=bool(v[_HOME_ITEM]), tolerance_m=float(v["mavlink_tolerance"]),
        timeout_s=float(v["mavlink_timeout"]), item_timeout_s=float(v["mavlink_item_timeout"]),
        retries=int(v["mavlink_retries"]), heartbeat_timeout_s=float(v["mavlink_heartbeat_timeout"]))
    MissionTransfer(None, (), **config.uploader_options())  # raises ValueError for a bad option
    return config


def params_yaml_block() -> str:
    """This extension's lines of ``config/planner.yaml`` (under ``ros__parameters``), with the defaults."""
    lines = ["    # --- MAVLink upload (uav_cell_planner.mavlink.node_uploader) ---"]
    for spec in MAVLINK_PARAMS:
        value = json.dumps(spec.default) if isinstance(spec.default, str) else repr(spec.default)
        lines += [f"    # {spec.description}", f"    {spec.name}: {value}"]
    lines += [f"    # {_HOME_ITEM_DESCRIPTION}", f"    {_HOME_ITEM}: true"]
    return "\n".join(lines) + "\n"


def wpl_path_for(log_path: Path | None, default_log: Path) -> Path:
    """``<base>_mission.waypoints`` next to ``log_path`` (the MCAP file), else next to ``default_log``."""
    base = Path(log_path) if log_path is not None else Path(default_log)
    return base.with_name(base.stem + WPL_SUFFIX)


def _json_safe(value: Any) -> Any:
    return None if isinstance(value, float) and math.isnan(value) else value


def reason_of(result: UploadResult) -> str:
    """The named reason of a failed upload: ``NO_HEARTBEAT``, ``ERROR_ACK:MAV_MISSION_NO_SPACE``, ..."""
    if result.status is UploadStatus.ERROR_ACK and result.mav_result:
        return f"{result.status.value}:{result.mav_result}"
    return result.status.value


@dataclass
class _Job:
    """One request to build (and maybe upload) the mission of a plan."""

    event: Any
    config: MavlinkConfig
    upload: bool
    reply: Any = None           # rclpy Future of a service call (-> (plan sequence, result)), or None
    built_at: float = 0.0       # perf_counter when the plan reached the extension, s


class NodeUploader:
    """The attached adapter; see the module docstring."""

    def __init__(self, node: Any) -> None:
        from rcl_interfaces.msg import ParameterDescriptor, ParameterType
        from rclpy.callback_groups import ReentrantCallbackGroup
        from std_srvs.srv import Trigger

        from ..log.recorder import default_log_path

        self.node = node
        self._lock = threading.Lock()
        self._cv = threading.Condition(self._lock)
        for spec in MAVLINK_PARAMS:
            node.declare_parameter(spec.name, spec.default, spec.descriptor())
        node.declare_parameter(_HOME_ITEM, True, ParameterDescriptor(
            description=_HOME_ITEM_DESCRIPTION, type=ParameterType.PARAMETER_BOOL))
        try:
            self.config = config_from_values(self._values())
        except ValueError as err:  # the planner's main() reports a ScenarioError in one line, exit 2
            raise ScenarioError(str(err)) from None
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._applied)

        if not hasattr(node, "mcap_log"):
            node.get_logger().warning("MAVLink adapter attached without the MCAP recorder before it: "
                                      "MAVLink messages are not logged")
        log = getattr(node, "mcap_log", None)
        log_path = getattr(getattr(log, "recorder", None), "path", None) if log is not None else None
        self.wpl_path = wpl_path_for(log_path, default_log_path())
        # State shown on /diagnostics (guarded by _lock).
        self._state = "idle"
        self._message = "no plan yet"
        self._last: UploadResult | None = None
        self._last_plan = 0       # plan of the last upload started
        self._latest_plan = 0     # newest plan seen
        self._verified_plan = 0   # plan of the last verified upload
        self._items = 0
        self._build_ms = math.nan
        self._plan_to_result_s = math.nan
        self._counts = {"verified": 0, "failed": 0, "cancelled": 0}
        self._wpl_error = ""
        self._job: _Job | None = None             # waiting for the worker
        self._jobs: dict[int, _Job] = {}          # uploader job id -> job
        self._current_upload = 0                  # uploader job id whose result the status shows
        self._done: list[tuple[_Job, UploadResult]] = []  # results to hand to the executor
        self._uploader: MissionUploader | None = None
        self._uploader_key: tuple | None = None
        self._retire = False      # close the uploader (link parameters changed)
        self._closed = False

        self._wake = node.create_guard_condition(self._on_results)
        group = ReentrantCallbackGroup()
        self._service = node.create_service(Trigger, UPLOAD_SERVICE, self._on_service, callback_group=group)
        node.plan_listeners.append(self.on_plan)
        node.diagnostic_providers.append(self.diagnostic_status)
        self._thread = threading.Thread(target=self._work, name="mavlink-mission", daemon=True)
        self._thread.start()
        if self.config.enabled:
            node.get_logger().info(f"MAVLink: uploading {self.config.mode.replace('_', ' ')} to {self.config.url}; "
                                   f"mission file {self.wpl_path}")
        else:
            node.get_logger().info(f"MAVLink upload disabled (mavlink_url is empty); mission file {self.wpl_path}")

    # --- parameters ------------------------------------------------------------------------------

    def _values(self, changed: Mapping[str, Any] | None = None) -> dict[str, Any]:
        values = {name: spec.coerce(self.node.get_parameter(name)) for name, spec in _SPECS.items()}
        values[_HOME_ITEM] = self.node.get_parameter(_HOME_ITEM).value
        return values | dict(changed or {})

    def _validate(self, params: list) -> Any:
        from rcl_interfaces.msg import SetParametersResult
        from rclpy.parameter import Parameter

        mine = [p for p in params if p.name in _SPECS or p.name == _HOME_ITEM]
        if not mine:
            return SetParametersResult(successful=True)
        try:
            changed = {}
            for p in mine:
                if p.name == _HOME_ITEM:
                    if p.type_ != Parameter.Type.BOOL:
                        raise ScenarioError(f"parameter {_HOME_ITEM} must be true or false, got {p.value!r}")
                    changed[p.name] = p.value
                else:
                    changed[p.name] = _SPECS[p.name].coerce(p)
            config_from_values(self._values(changed))
        except (ScenarioError, ValueError) as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _applied(self, params: list) -> None:
        if not any(p.name in _SPECS or p.name == _HOME_ITEM for p in params):
            return
        config = config_from_values(self._values())
        with self._lock:
            old, self.config = self.config, config
            if old.link_key != config.link_key and self._uploader is not None:
                self._uploader.cancel()  # non-blocking; the worker closes it and its link
                self._retire = True
                self._cv.notify_all()
            if not config.enabled:
                self._state, self._message = "disabled", "disabled (mavlink_url is empty)"
            elif self._state == "disabled":
                self._state, self._message = "idle", "enabled: the next plan (or ~/upload_mission) is uploaded"
        self.node.get_logger().info(f"MAVLink parameters changed: {', '.join(p.name for p in params)}")
        self.node.publish_diagnostics()

    # --- inputs (executor thread) ----------------------------------------------------------------

    def on_plan(self, event: Any) -> None:
        """Plan listener: hand the plan to the worker (build, WPL file, upload in on_plan mode)."""
        config = self.config
        self._enqueue(_Job(event, config, upload=config.enabled and config.mode == "on_plan",
                           built_at=time.perf_counter()))

    async def _on_service(self, request: Any, response: Any) -> Any:
        """``~/upload_mission``: upload the last plan now; answers when the upload has ended."""
        from rclpy.task import Future

        config, event = self.config, self.node.last_plan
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
        response.message = f"plan {sequence}: {self._summary(result)}"
        return response

    def _enqueue(self, job: _Job) -> None:
        with self._cv:
            if self._closed:
                return
            superseded, self._job = self._job, job
            if superseded is not None and superseded.reply is not None and not job.upload:
                # a service call still waiting uploads the plan that is newest when it starts
                job.upload, job.reply, job.config, superseded = True, superseded.reply, superseded.config, None
            if job.upload:
                self._last_plan = job.event.sequence
                self._state = "uploading"
                self._message = f"uploading plan {job.event.sequence} to {job.config.url}"
            elif not job.config.enabled:
                self._state, self._message = "disabled", "disabled (mavlink_url is empty)"
            else:  # on_service: the vehicle keeps what it has
                held = f"; the vehicle holds plan {self._verified_plan}" if self._verified_plan else ""
                self._state = "idle"
                self._message = f"plan {job.event.sequence} not uploaded: waiting for ~/upload_mission{held}"
            self._latest_plan = job.event.sequence
            self._cv.notify_all()
        if superseded is not None and superseded.reply is not None:
            self._finish_later(superseded, UploadResult(UploadStatus.CANCELLED, "superseded by a newer plan",
                                                        Phase.HEARTBEAT, total_s=0.0))
        self.node.publish_diagnostics()

    # --- worker thread ------------------------------------------------------------------------------

    def _work(self) -> None:
        while True:
            with self._cv:
                while self._job is None and not self._closed and not self._retire:
                    self._cv.wait()
                if self._closed:
                    return
                job, self._job = self._job, None
                retire, self._retire = self._retire, False
            if retire and self._uploader is not None:
                uploader, self._uploader = self._uploader, None
                uploader.close()  # reports what it still had as CANCELLED
            if job is None:
                continue
            try:
                self._run(job)
            except Exception as err:  # a bug here must not kill the worker
                self._not_uploaded(job, f"mission not built: {err!r}")

    def _run(self, job: _Job) -> None:
        config, event = job.config, job.event
        began = time.perf_counter()
        try:
            built = mission_from_plan(event.plan, config.origin, tolerance_m=config.tolerance_m,
                                      home_item=config.home_item)
        except ValueError as err:
            self._not_uploaded(job, f"mission not built: {err}")
            return
        build_ms = (time.perf_counter() - began) * 1e3
        self._write_wpl(built)
        with self._lock:
            self._build_ms, self._items = build_ms, len(built.items)
        if not job.upload:
            return
        uploader = self._uploader_for(config)
        with self._lock:
            job_id = uploader.submit(built.items)
            self._jobs[job_id] = job
            self._current_upload = job_id
            self._last_plan = event.sequence

    def _not_uploaded(self, job: _Job, why: str) -> None:
        """``job``'s mission could not be built: INVALID_MISSION (shown if nothing newer waits)."""
        result = UploadResult(UploadStatus.INVALID_MISSION, why, Phase.HEARTBEAT, total_s=0.0)
        with self._lock:
            if self._job is None:
                self._state, self._message, self._last = "failed", f"plan {job.event.sequence}: {why}", result
                self._counts["failed"] += 1
        self._finish_later(job, result)

    def _uploader_for(self, config: MavlinkConfig) -> MissionUploader:
        if self._uploader is not None and self._uploader_key == config.link_key:
            return self._uploader
        if self._uploader is not None:
            self._uploader.close()  # cancels and reports what it had (worker thread: may wait)
        options = config.uploader_options()
        if getattr(self.node, "mcap_log", None) is not None:
            options["on_message"] = self._record_message
        self._uploader = MissionUploader(config.url, self._on_result, keep_link=True, **options)
        self._uploader_key = config.link_key
        return self._uploader

    def _write_wpl(self, built: BuiltMission) -> None:
        tmp = self.wpl_path.with_name(self.wpl_path.name + ".tmp")
        try:
            self.wpl_path.parent.mkdir(parents=True, exist_ok=True)
            write_wpl(tmp, built.items)
            os.replace(tmp, self.wpl_path)
            error = ""
        except OSError as err:
            error = f"cannot write {self.wpl_path}: {err.strerror or err}"
        with self._lock:
            if error and error != self._wpl_error:
                self.node.get_logger().error(error)
            self._wpl_error = error

    # --- results (uploader thread -> executor) -------------------------------------------------------

    def _record_message(self, direction: str, fields: dict) -> None:
        """``on_message`` observer of the transfers (uploader thread): into the MCAP log."""
        log = getattr(self.node, "mcap_log", None)
        kind = str(fields.get("mavpackettype", ""))
        if log is None or kind not in RECORDED[direction]:
            return
        values = {k: v for k, v in fields.items() if k != "mavpackettype"}
        log.record_mavlink(direction, kind, values, self.node.get_clock().now().nanoseconds)

    def _on_result(self, job_id: int, result: UploadResult) -> None:
        """MissionUploader callback (its worker thread)."""
        with self._lock:
            job = self._jobs.pop(job_id, None)
        if job is None:
            return
        log = getattr(self.node, "mcap_log", None)
        if log is not None:
            values = {k: _json_safe(v) for k, v in result.to_dict().items()} | {"plan": job.event.sequence}
            log.record_mavlink("received", "UPLOAD_RESULT", values, self.node.get_clock().now().nanoseconds)
        with self._lock:
            if job_id == self._current_upload:
                self._last = result
                self._plan_to_result_s = time.perf_counter() - job.built_at
                message = f"plan {job.event.sequence}: {self._summary(result)}"
                if result.ok:
                    self._state, self._message = "verified", message
                    self._verified_plan = job.event.sequence
                elif result.status is not UploadStatus.CANCELLED:
                    self._state, self._message = "failed", message
                elif self._job is None:  # cancelled and nothing newer waiting (e.g. the link changed)
                    self._state, self._message = "cancelled", message
            key = "verified" if result.ok else "cancelled" if result.status is UploadStatus.CANCELLED else "failed"
            self._counts[key] += 1
        self._finish_later(job, result)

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
                self.node.get_logger().info(f"MAVLink: plan {job.event.sequence}: {self._summary(result)}")
            else:
                self.node.get_logger().error(f"MAVLink upload of plan {job.event.sequence} failed: "
                                             f"{reason_of(result)}: {result.message}")
            if job.reply is not None and not job.reply.done():
                job.reply.set_result((job.event.sequence, result))
        if done:
            self.node.publish_diagnostics()

    @staticmethod
    def _summary(result: UploadResult) -> str:
        if result.ok:
            return (f"{result.item_count} items uploaded and verified (upload {result.upload_s:.3f} s, "
                    f"read-back {result.readback_s:.3f} s, {result.retries} retries)")
        return f"{reason_of(result)}: {result.message}"

    # --- outputs ----------------------------------------------------------------------------------

    def diagnostic_status(self) -> Any:
        """``uav_cell_planner: mavlink``: OK verified / uploading / idle / disabled, ERROR with the reason."""
        from ..ros import conversions as conv

        with self._lock:
            config, state, message, last = self.config, self._state, self._message, self._last
            values: dict[str, object] = {
                "status": state, "url": config.url, "mode": config.mode, "plan": self._last_plan,
                "latest_plan": self._latest_plan, "verified_plan": self._verified_plan,
                "items": self._items, "build_ms": self._build_ms, "wpl": str(self.wpl_path),
                "uploads_verified": self._counts["verified"], "uploads_failed": self._counts["failed"],
                "uploads_cancelled": self._counts["cancelled"], "plan_to_result_s": self._plan_to_result_s,
            }
            wpl_error = self._wpl_error
        if not config.enabled:
            state, message = "disabled", "disabled (mavlink_url is empty)"
            values["status"] = state
        if last is not None:
            values |= {"reason": "" if last.ok else reason_of(last), "result": last.status.value,
                       "upload_s": last.upload_s, "readback_s": last.readback_s, "total_s": last.total_s,
                       "retries": last.retries, "target": f"{last.target[0]}/{last.target[1]}"}
        values["wpl_error"] = wpl_error
        level = "ERROR" if state == "failed" else "WARN" if wpl_error or state == "cancelled" else "OK"
        return conv.diagnostic_status(level, DIAGNOSTIC_NAME, message or state, self.node.get_fully_qualified_name(),
                                      values)

    def close(self) -> None:
        """Stop the worker, cancel the upload in flight (reported CANCELLED) and stop the uploader."""
        with self._cv:
            self._closed = True
            self._cv.notify_all()
        self._thread.join(5.0)  # the worker owns the uploader until it has ended
        uploader, self._uploader = self._uploader, None
        if uploader is not None:
            uploader.close()


def attach(node: Any) -> NodeUploader:
    """Extension entry point: upload ``node``'s plans over MAVLink (see the module docstring)."""
    return NodeUploader(node)


if __name__ == "__main__":
    sys.stdout.write(params_yaml_block())
