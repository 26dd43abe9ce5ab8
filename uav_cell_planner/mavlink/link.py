"""One MAVLink link to a vehicle, shared by the mission transfer, telemetry and commands.

A :class:`VehicleLink` owns a pymavlink connection and one reader thread. Everything the vehicle
sends is read there, once: telemetry updates :class:`Telemetry` (under a lock; read it with
:meth:`VehicleLink.telemetry`), command ACKs and parameter values wake their waiters, and the
heartbeats and MISSION_* messages are also handed to the open :meth:`channel` s (bounded), which is how a
:class:`~.transfer.MissionTransfer` runs on the same link as the flight (it sees a link with
pymavlink's ``recv_match`` / ``mav`` interface). Sending is serialised by a lock, so any thread
may send. Our GCS heartbeat goes out at 1 Hz from the reader thread.

Times: ``time_boot_ms`` of the vehicle (GLOBAL_POSITION_INT), i.e. its simulated time in SITL;
:attr:`Telemetry.vehicle_time_s` is that clock, in seconds.
"""
from __future__ import annotations

import math
import queue
import threading
import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable

from pymavlink.dialects.v20 import common as mavlink

from .autopilot import COPTER_MODES, mode_name
from .connection import GCS_COMPONENT_ID, GCS_SYSTEM_ID, open_link
from .signing import signing_problem

_RESULT_NAMES = {v: e.name for v, e in mavlink.enums["MAV_RESULT"].items()}
#: How often the reader thread polls the connection, s.
POLL_S = 0.05
#: Telemetry streams requested from the vehicle, Hz (ArduPilot's REQUEST_DATA_STREAM).
STREAM_RATE_HZ = 10
#: Most messages a transfer channel holds; the oldest are dropped past it (a transfer reads as they come).
CHANNEL_QUEUE_MAX = 1000


class LinkError(RuntimeError):
    """The link failed (closed, cannot be opened, no answer)."""


@dataclass(frozen=True)
class Telemetry:
    """The latest vehicle state heard on the link (NaN / None / -1 until heard).

    :param heartbeat_wall_s: monotonic wall time of the last autopilot HEARTBEAT, s.
    :param autopilot: MAV_AUTOPILOT of the vehicle (3 = ArduPilot, 12 = PX4).
    :param custom_mode: HEARTBEAT.custom_mode (flight mode number).
    :param armed: the vehicle is armed.
    :param target: (sysid, compid) of the autopilot.
    :param vehicle_time_s: ``time_boot_ms / 1000`` of the last GLOBAL_POSITION_INT, s.
    :param lat_deg, lon_deg: WGS-84 position, deg.
    :param relative_alt_m: height above home, m.
    :param alt_amsl_m: altitude above mean sea level, m.
    :param vel_ned_mps: (north, east, down) ground velocity, m/s.
    :param mission_seq: MISSION_CURRENT.seq.
    :param reached_seq: the last MISSION_ITEM_REACHED.seq.
    :param reached: ``{seq: vehicle_time_s}`` of every MISSION_ITEM_REACHED heard (the time is that
        of the latest position message).
    :param prearm_ok: SYS_STATUS says the pre-arm checks pass (ArduPilot's PREARM_CHECK bit).
    :param gps_fix: GPS_RAW_INT.fix_type (3 = 3D fix).
    :param status_texts: the last STATUSTEXTs (at most 20); ``status_count`` how many were heard.
    """

    heartbeat_wall_s: float = math.nan
    autopilot: int = -1
    custom_mode: int = -1
    armed: bool = False
    target: tuple[int, int] = (0, 0)
    vehicle_time_s: float = math.nan
    lat_deg: float = math.nan
    lon_deg: float = math.nan
    relative_alt_m: float = math.nan
    alt_amsl_m: float = math.nan
    vel_ned_mps: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    mission_seq: int = -1
    reached_seq: int = -1
    reached: dict[int, float] = field(default_factory=dict)
    prearm_ok: bool = False
    gps_fix: int = 0
    status_texts: tuple[str, ...] = ()
    status_count: int = 0

    @property
    def mode_name(self) -> str:
        """Flight mode name in the autopilot's own terms (:func:`~.autopilot.mode_name`), or ``MODE <n>``."""
        return mode_name(self.autopilot, self.custom_mode)

    @property
    def ground_speed_mps(self) -> float:
        """Horizontal ground speed, m/s."""
        return math.hypot(self.vel_ned_mps[0], self.vel_ned_mps[1])


class _Channel:
    """A link-like view for one :class:`~.transfer.MissionTransfer`: ``recv_match`` reads a copy of
    the messages a transfer reads (HEARTBEAT and MISSION_*; not the telemetry) that the reader thread
    received while the channel is open, at most :data:`CHANNEL_QUEUE_MAX` (the oldest dropped, counted in
    ``dropped``); ``mav`` sends under the link's lock."""

    def __init__(self, link: "VehicleLink") -> None:
        self._link = link
        self._queue: queue.Queue[Any] = queue.Queue(CHANNEL_QUEUE_MAX)
        self.dropped = 0
        self.mav = _LockedMav(link)

    def put(self, msg: Any) -> None:
        """Queue ``msg`` if a transfer reads its kind (the oldest goes when full)."""
        kind = msg.get_type()
        if kind != "HEARTBEAT" and not kind.startswith("MISSION_"):
            return
        while True:
            try:
                self._queue.put_nowait(msg)
                return
            except queue.Full:
                try:
                    self._queue.get_nowait()
                    self.dropped += 1
                except queue.Empty:
                    pass

    def recv_match(self, blocking: bool = True, timeout: float | None = None) -> Any:
        if self._link.closed:
            raise OSError("vehicle link closed")
        try:
            return self._queue.get(block=blocking, timeout=timeout)
        except queue.Empty:
            return None

    def close(self) -> None:
        self._link._drop_channel(self)

    def __enter__(self) -> "_Channel":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class _AckWaiter:
    """One :meth:`VehicleLink.command_long` call waiting for its COMMAND_ACK (``ack`` once it came)."""

    __slots__ = ("ack", "command")

    def __init__(self, command: int) -> None:
        self.command = command
        self.ack: Any = None


class _LockedMav:
    """pymavlink's ``mav`` object with ``send`` (and ``*_send``) serialised by the link's lock."""

    def __init__(self, link: "VehicleLink") -> None:
        self._link = link

    def send(self, msg: Any) -> None:
        self._link.send(msg)

    def __getattr__(self, name: str) -> Any:
        attr = getattr(self._link.connection.mav, name)
        if name.endswith("_send") and callable(attr):
            encode = getattr(self._link.connection.mav, name[:-5] + "_encode")
            return lambda *args: self._link.send(encode(*args))
        return attr


class VehicleLink:
    """A kept MAVLink link to one autopilot (see the module docstring).

    :param url: pymavlink connection string (``tcp:127.0.0.1:5760``, ``udpout:HOST:PORT``, ...).
    :param on_message: optional observer of every message received (on the reader thread; its
        errors are swallowed and counted in :attr:`observer_errors`).
    :param signing_key: 32-byte MAVLink 2 signing key (:func:`~.signing.signing_key`): everything
        sent on the link (telemetry requests, commands, parameters, mission transfers) is signed and
        only messages signed with it are accepted. None: unsigned.
    :raises LinkError: the connection cannot be opened.
    :raises ValueError: a malformed URL or key.
    """

    def __init__(self, url: str, on_message: Callable[[Any], None] | None = None,
                 signing_key: bytes | None = None) -> None:
        try:
            self.connection = open_link(url, signing_key=signing_key)
        except OSError as err:
            raise LinkError(f"cannot open {url}: {err}") from err
        if hasattr(self.connection, "handle_eof"):  # pymavlink TCP: prints and returns b"" forever on EOF
            self.connection.handle_eof = _raise_eof
        self.url = url
        self.lost: str | None = None   # why the reader stopped (peer closed the link), None while alive
        self.on_message = on_message
        self.observer_errors = 0
        self.closed = False
        self._send_lock = threading.Lock()
        self._state_lock = threading.Condition()
        self._telemetry = Telemetry()
        self._channels: list[_Channel] = []
        self._ack_waiters: list[_AckWaiter] = []  # command_long calls waiting, in the order they sent
        self._params: dict[str, float] = {}
        self._streams_requested = False
        self._next_heartbeat = 0.0
        self._thread = threading.Thread(target=self._read_loop, name="vehicle-link", daemon=True)
        self._thread.start()

    # ----- reading -------------------------------------------------------------------------
    def telemetry(self) -> Telemetry:
        """A snapshot of the latest vehicle state."""
        with self._state_lock:
            return self._telemetry

    def wait_for(self, predicate: Callable[[Telemetry], bool], timeout_s: float) -> Telemetry | None:
        """Block until ``predicate(telemetry)`` holds (checked on every message); None on timeout."""
        deadline = time.monotonic() + timeout_s
        with self._state_lock:
            while not predicate(self._telemetry):
                left = deadline - time.monotonic()
                if left <= 0 or self.closed:
                    return None
                self._state_lock.wait(min(left, 0.2))
            return self._telemetry

    def wait_heartbeat(self, timeout_s: float) -> Telemetry:
        """The telemetry once an autopilot heartbeat was heard; :class:`LinkError` after ``timeout_s``."""
        got = self.wait_for(lambda t: t.target != (0, 0), timeout_s)
        if got is None:
            raise self._unanswered(f"no autopilot heartbeat on {self.url} within {timeout_s:g} s")
        return got

    def channel(self) -> _Channel:
        """A link-like view receiving the mission protocol's messages from now on until closed (for a mission transfer)."""
        ch = _Channel(self)
        with self._state_lock:
            self._channels.append(ch)
        return ch

    def _drop_channel(self, ch: _Channel) -> None:
        with self._state_lock:
            if ch in self._channels:
                self._channels.remove(ch)

    # ----- sending -------------------------------------------------------------------------
    def send(self, msg: Any) -> None:
        """Send one encoded pymavlink message (any thread)."""
        if self.closed:
            raise OSError("vehicle link closed")
        with self._send_lock:
            self.connection.mav.send(msg)

    def command_long(self, command: int, params: tuple[float, ...] = (), timeout_s: float = 2.0,
                     retries: int = 2) -> int:
        """Send COMMAND_LONG ``command`` and wait for its COMMAND_ACK; returns the MAV_RESULT.

        Re-sent (confirmation 1, 2, ...) after ``timeout_s`` (s) without an answer. Each call has its
        own waiter: callers of the same command on other threads (a stop on the executor, the flight
        thread) each get one of the ACKs, in the order they sent (COMMAND_ACK names the command only).

        :raises LinkError: no ACK after ``retries + 1`` tries, or the link was closed.
        """
        p = list(params) + [0.0] * (7 - len(params))
        sysid, compid = self.telemetry().target
        waiter = _AckWaiter(command)
        try:
            for attempt in range(retries + 1):
                msg = self.connection.mav.command_long_encode(sysid or 1, compid or 1, command, attempt, *p)
                self._send_waiting(msg, waiter if attempt == 0 else None)
                deadline = time.monotonic() + timeout_s
                with self._state_lock:
                    while waiter.ack is None and time.monotonic() < deadline and not self.closed:
                        self._state_lock.wait(min(0.1, max(0.0, deadline - time.monotonic())))
                    if waiter.ack is not None:
                        return int(waiter.ack.result)
        finally:
            with self._state_lock:
                if waiter in self._ack_waiters:
                    self._ack_waiters.remove(waiter)
        raise self._unanswered(f"no COMMAND_ACK to {command_name(command)} after {retries + 1} tries")

    def _send_waiting(self, msg: Any, waiter: _AckWaiter | None) -> None:
        """Send ``msg``; with ``waiter``, register it in the same step (waiters queue in sending order)."""
        if self.closed:  # e.g. the node closed the link while a hold was being commanded
            raise LinkError("vehicle link closed")
        with self._send_lock:
            if waiter is not None:
                with self._state_lock:
                    self._ack_waiters.append(waiter)
            self.connection.mav.send(msg)

    def _deliver_ack(self, msg: Any) -> None:
        """COMMAND_ACK ``msg`` to the first call of its command still without one (under ``_state_lock``)."""
        for waiter in self._ack_waiters:
            if waiter.command == msg.command and waiter.ack is None:
                waiter.ack = msg
                return

    def send_command(self, command: int, params: tuple[float, ...] = ()) -> None:
        """Send COMMAND_LONG ``command`` without waiting for its ACK (e.g. a speed change in flight)."""
        p = list(params) + [0.0] * (7 - len(params))
        sysid, compid = self.telemetry().target
        self.send(self.connection.mav.command_long_encode(sysid or 1, compid or 1, command, 0, *p))

    def read_param(self, name: str, timeout_s: float = 1.0, retries: int = 2) -> float:
        """The value of vehicle parameter ``name`` (PARAM_REQUEST_READ).

        :raises LinkError: no PARAM_VALUE for it after ``retries + 1`` tries.
        """
        sysid, compid = self.telemetry().target
        for _ in range(retries + 1):
            with self._state_lock:
                self._params.pop(name, None)
            self.send(self.connection.mav.param_request_read_encode(sysid or 1, compid or 1, name.encode(), -1))
            deadline = time.monotonic() + timeout_s
            with self._state_lock:
                while name not in self._params and time.monotonic() < deadline and not self.closed:
                    self._state_lock.wait(0.1)
                if name in self._params:
                    return self._params[name]
        raise self._unanswered(f"vehicle did not report parameter {name} after {retries + 1} tries")

    def set_param(self, name: str, value: float, timeout_s: float = 1.0) -> float:
        """Set vehicle parameter ``name`` (PARAM_SET) and return the value it reports back."""
        sysid, compid = self.telemetry().target
        with self._state_lock:
            self._params.pop(name, None)
        self.send(self.connection.mav.param_set_encode(sysid or 1, compid or 1, name.encode(), float(value),
                                                       mavlink.MAV_PARAM_TYPE_REAL32))
        with self._state_lock:
            deadline = time.monotonic() + timeout_s
            while name not in self._params and time.monotonic() < deadline:
                self._state_lock.wait(0.1)
            if name not in self._params:
                raise self._unanswered(f"vehicle did not confirm parameter {name}")
            return self._params[name]

    def _unanswered(self, message: str) -> LinkError:
        """The error for a vehicle that did not answer: ``message``, and why where MAVLink 2 signing
        explains it (:func:`~.signing.signing_problem`: it signs and we have no key, ...)."""
        why = signing_problem(self.connection)
        return LinkError(f"{message}: {why}" if why else message)

    def close(self) -> None:
        """Stop the reader thread and close the connection (idempotent)."""
        self.closed = True
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(2.0)
        with self._state_lock:
            self._state_lock.notify_all()
        try:
            self.connection.close()
        except OSError:
            pass

    def __enter__(self) -> "VehicleLink":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # ----- the reader thread ---------------------------------------------------------------
    def _read_loop(self) -> None:
        while not self.closed:
            now = time.monotonic()
            if now >= self._next_heartbeat:
                self._next_heartbeat = now + 1.0
                try:
                    self.send(self.connection.mav.heartbeat_encode(
                        mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE))
                except OSError:
                    pass  # e.g. UDP port unreachable before the vehicle listens
            try:
                msg = self.connection.recv_match(blocking=True, timeout=POLL_S)
            except ConnectionError as err:  # the peer closed the link: nothing more will come
                self.lost = f"link to {self.url} lost: {err}"
                self.closed = True
                with self._state_lock:
                    self._state_lock.notify_all()
                return
            except OSError:
                if self.closed:
                    return
                time.sleep(POLL_S)
                continue
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            self._dispatch(msg)

    def _dispatch(self, msg: Any) -> None:
        kind = msg.get_type()
        with self._state_lock:
            t = self._telemetry
            new = self._update(t, kind, msg)
            if new is not t:
                self._telemetry = new
            if kind == "COMMAND_ACK":
                self._deliver_ack(msg)
            elif kind == "PARAM_VALUE":
                self._params[msg.param_id] = float(msg.param_value)
            for ch in self._channels:
                ch.put(msg)
            self._state_lock.notify_all()
        if kind == "HEARTBEAT" and not self._streams_requested and new.target != (0, 0):
            self._streams_requested = True
            self._request_streams(new.target)
        if self.on_message is not None:
            try:
                self.on_message(msg)
            except Exception:
                self.observer_errors += 1

    def _request_streams(self, target: tuple[int, int]) -> None:
        """Ask for position, mission progress and status at :data:`STREAM_RATE_HZ` (ArduPilot), and
        GLOBAL_POSITION_INT by SET_MESSAGE_INTERVAL (PX4 and newer ArduPilot)."""
        try:
            self.send(self.connection.mav.request_data_stream_encode(
                target[0], target[1], mavlink.MAV_DATA_STREAM_ALL, STREAM_RATE_HZ, 1))
            for msg_id in (mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mavlink.MAVLINK_MSG_ID_MISSION_CURRENT):
                self.send(self.connection.mav.command_long_encode(
                    target[0], target[1], mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id,
                    1e6 / STREAM_RATE_HZ, 0, 0, 0, 0, 0))
        except OSError:
            pass

    @staticmethod
    def _update(t: Telemetry, kind: str, msg: Any) -> Telemetry:
        if kind == "HEARTBEAT":
            if msg.type == mavlink.MAV_TYPE_GCS or msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
                return t
            target = t.target if t.target != (0, 0) else (msg.get_srcSystem(), msg.get_srcComponent())
            if (msg.get_srcSystem(), msg.get_srcComponent()) != target:
                return t
            return replace(t, heartbeat_wall_s=time.monotonic(), autopilot=msg.autopilot,
                           custom_mode=msg.custom_mode, target=target,
                           armed=bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED))
        if kind == "GLOBAL_POSITION_INT":
            return replace(t, vehicle_time_s=msg.time_boot_ms / 1000.0, lat_deg=msg.lat / 1e7, lon_deg=msg.lon / 1e7,
                           relative_alt_m=msg.relative_alt / 1000.0, alt_amsl_m=msg.alt / 1000.0,
                           vel_ned_mps=(msg.vx / 100.0, msg.vy / 100.0, msg.vz / 100.0))
        if kind == "MISSION_CURRENT":
            return t if msg.seq == t.mission_seq else replace(t, mission_seq=msg.seq)
        if kind == "MISSION_ITEM_REACHED":
            if msg.seq in t.reached:
                return t
            return replace(t, reached_seq=msg.seq, reached={**t.reached, msg.seq: t.vehicle_time_s})
        if kind == "SYS_STATUS":
            ok = bool(msg.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK)
            return t if ok == t.prearm_ok else replace(t, prearm_ok=ok)
        if kind == "GPS_RAW_INT":
            return t if msg.fix_type == t.gps_fix else replace(t, gps_fix=msg.fix_type)
        if kind == "STATUSTEXT":
            return replace(t, status_texts=(t.status_texts + (msg.text,))[-20:], status_count=t.status_count + 1)
        return t

    def clear_reached(self) -> None:
        """Forget the MISSION_ITEM_REACHED seen so far (before a new mission starts)."""
        with self._state_lock:
            self._telemetry = replace(self._telemetry, reached={}, reached_seq=-1)


def _raise_eof() -> None:
    raise ConnectionError("the vehicle closed the connection (EOF)")


def command_name(command: int) -> str:
    """``MAV_CMD_...`` name of ``command``."""
    entry = mavlink.enums["MAV_CMD"].get(command)
    return entry.name if entry is not None else f"MAV_CMD {command}"


def result_name(result: int) -> str:
    """``MAV_RESULT_...`` name of ``result``."""
    return _RESULT_NAMES.get(result, f"MAV_RESULT {result}")


__all__ = ["COPTER_MODES", "GCS_COMPONENT_ID", "GCS_SYSTEM_ID", "LinkError", "Telemetry", "VehicleLink",
           "command_name", "result_name"]
