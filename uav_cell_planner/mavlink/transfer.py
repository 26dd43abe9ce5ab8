"""The MAVLink mission upload protocol, as an explicit state machine with named results.

The transfer runs over any open link object with pymavlink's ``recv_match`` / ``mav`` interface
(a pymavlink connection, or a :class:`~.link.VehicleLink` channel); opening links and running
transfers off the caller's thread is :mod:`.upload`.

One transfer (:class:`MissionTransfer`) runs these phases, each with its own timeout and retry
budget (defaults from the MAVLink mission protocol: 1.5 s per operation, 250 ms per item on
download, 5 retries):

``HEARTBEAT``      wait for an autopilot's HEARTBEAT (our GCS heartbeat goes out at 1 Hz); its
                   sysid/compid become the target.
``CLEAR``          MISSION_CLEAR_ALL until MISSION_ACK (a MISSION_COUNT of 0 deadlocks MAVSDK,
                   so an empty mission is a clear and nothing else).
``COUNT``          MISSION_COUNT until the first request; resent on timeout.
``ITEMS``          answer every MISSION_REQUEST_INT *and* legacy MISSION_REQUEST with
                   MISSION_ITEM_INT, duplicates and out-of-order requests included; the
                   vehicle drives re-requests.
``ACK``            all items sent, waiting for MISSION_ACK. Only MAV_MISSION_ACCEPTED counts.
                   Silence for ``timeout_s`` in ITEMS or ACK (the vehicle gave up, or the final
                   ACK was lost) restarts the upload from COUNT, at most ``retries`` times.
``READBACK_COUNT`` MISSION_REQUEST_LIST until MISSION_COUNT.
``READBACK_ITEMS`` MISSION_REQUEST_INT per item (re-requested after ``item_timeout_s``), then
                   MISSION_ACK(ACCEPTED); the read mission is compared item by item.

Every way out is an :class:`UploadStatus`; ``SUCCESS`` only after an ACCEPTED upload whose
read-back matches. The design follows MAVSDK's ``mavlink_mission_transfer_client.cpp`` and
QGroundControl's ``PlanManager`` (see ``doc/mavlink.md`` for where it differs).
"""
from __future__ import annotations

import enum
import math
import os
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

from pymavlink.dialects.v20 import common as mavlink

from .mission import MAV_FRAME_MISSION, MissionItem

#: Equivalent frames: an autopilot may report the float-frame name for an _INT frame (ArduPilot does).
_FRAME_CLASS = {
    mavlink.MAV_FRAME_GLOBAL: 0, mavlink.MAV_FRAME_GLOBAL_INT: 0,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT: 3, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: 3,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT: 10, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: 10,
}
#: Messages of the mission protocol a vehicle sends us (others, e.g. MISSION_CURRENT, are telemetry).
_PROTOCOL_KINDS = frozenset({"MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK", "MISSION_COUNT",
                             "MISSION_ITEM_INT"})
_MISSION_RESULT_NAMES = {v: e.name for v, e in mavlink.enums["MAV_MISSION_RESULT"].items()}

#: Our MAVLink identity: a ground station (sysid 255, MAV_COMP_ID_MISSIONPLANNER).
GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = mavlink.MAV_COMP_ID_MISSIONPLANNER

URL_PREFIXES = ("udpin:", "udpout:", "udp:", "udpbcast:", "tcp:", "tcpin:")
#: How often an idle :class:`MissionUploader` with a kept link reads it, s.
IDLE_POLL_S = 0.1

#: Protocol defaults (MAVLink mission protocol): per-operation timeout, s; read-back per-item
#: timeout, s; re-sends per awaited answer; how long to wait for an autopilot heartbeat, s.
DEFAULT_TIMEOUT_S = 1.5
DEFAULT_ITEM_TIMEOUT_S = 0.25
DEFAULT_RETRIES = 5
DEFAULT_HEARTBEAT_TIMEOUT_S = 3.0

#: ``on_message(direction, fields)`` observer of a transfer: ``direction`` is ``"sent"`` or
#: ``"received"``, ``fields`` the message as ``pymavlink`` ``to_dict()`` (``mavpackettype`` = kind).
MessageObserver = Callable[[str, dict], None]


class UploadStatus(str, enum.Enum):
    """How an upload ended. Only ``SUCCESS`` means the vehicle holds exactly our mission."""

    SUCCESS = "SUCCESS"
    NO_HEARTBEAT = "NO_HEARTBEAT"            #: no autopilot heartbeat within heartbeat_timeout_s
    TIMEOUT = "TIMEOUT"                      #: the vehicle stopped answering (retries exhausted)
    ERROR_ACK = "ERROR_ACK"                  #: the vehicle answered a MISSION_ACK other than ACCEPTED
    PROTOCOL_ERROR = "PROTOCOL_ERROR"        #: the vehicle broke the protocol (e.g. asked for item >= count)
    READBACK_MISMATCH = "READBACK_MISMATCH"  #: accepted, but what the vehicle holds differs from ours
    CANCELLED = "CANCELLED"                  #: cancelled by the caller (e.g. a newer plan)
    CONNECTION_ERROR = "CONNECTION_ERROR"    #: the link could not be opened or written
    INVALID_MISSION = "INVALID_MISSION"      #: our items are not a valid mission (seq, count)


class Phase(str, enum.Enum):
    """Where a transfer is (and, in a result, where it ended)."""

    HEARTBEAT = "HEARTBEAT"
    CLEAR = "CLEAR"
    COUNT = "COUNT"
    ITEMS = "ITEMS"
    ACK = "ACK"
    READBACK_COUNT = "READBACK_COUNT"
    READBACK_ITEMS = "READBACK_ITEMS"
    DONE = "DONE"


@dataclass(frozen=True)
class UploadResult:
    """Outcome of one upload.

    :param status: the named outcome.
    :param message: one human-readable line saying why.
    :param phase: the phase the transfer ended in.
    :param mav_result: MAV_MISSION_RESULT name for ``ERROR_ACK`` (e.g. ``MAV_MISSION_NO_SPACE``).
    :param upload_s: wall time from the first MISSION_COUNT to the ACCEPTED ack, s (NaN if never).
    :param readback_s: wall time of the read-back, s (NaN if never).
    :param total_s: wall time of the whole transfer including the heartbeat wait, s.
    :param retries: messages we re-sent after a timeout, all phases.
    :param item_count: items in the mission.
    :param target: (sysid, compid) of the autopilot, (0, 0) if none was found.
    :param readback: the items read back from the vehicle (empty if not read).
    """

    status: UploadStatus
    message: str
    phase: Phase
    mav_result: str | None = None
    upload_s: float = math.nan
    readback_s: float = math.nan
    total_s: float = math.nan
    retries: int = 0
    item_count: int = 0
    target: tuple[int, int] = (0, 0)
    readback: tuple[MissionItem, ...] = field(default=(), repr=False)

    @property
    def ok(self) -> bool:
        """True only for a verified upload."""
        return self.status is UploadStatus.SUCCESS

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly summary (no items); times never reached are None."""
        def sec(v: float) -> float | None:
            return None if math.isnan(v) else v

        return {"status": self.status.value, "message": self.message, "phase": self.phase.value,
                "mav_result": self.mav_result, "upload_s": sec(self.upload_s), "readback_s": sec(self.readback_s),
                "total_s": sec(self.total_s), "retries": self.retries, "item_count": self.item_count,
                "target": list(self.target)}


def check_url(url: str) -> str:
    """``url`` if it is a pymavlink connection string we support, else ValueError naming it."""
    if not isinstance(url, str) or not url.startswith(URL_PREFIXES) or url.count(":") != 2:
        raise ValueError(f"MAVLink URL must look like udpout:HOST:PORT, udpin:HOST:PORT, tcp:HOST:PORT "
                         f"or tcpin:HOST:PORT, got {url!r}")
    host, port = url.split(":")[1:]
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"MAVLink URL needs a host and a port in 1..65535, got {url!r}")
    return url


def open_link(url: str, source_system: int = GCS_SYSTEM_ID, source_component: int = GCS_COMPONENT_ID) -> Any:
    """A pymavlink connection speaking MAVLink 2 (common dialect) on ``url``.

    :raises OSError: the link cannot be opened (e.g. TCP connection refused).
    """
    from pymavlink import mavutil

    check_url(url)
    # pymavlink picks the wire protocol from the environment when the dialect is loaded.
    os.environ.setdefault("MAVLINK20", "1")
    return mavutil.mavlink_connection(url, source_system=source_system, source_component=source_component,
                                      dialect="common", autoreconnect=False, retries=0, reconnect_delay=0.1)


def _close(value: float, expected: float, abs_tol: float) -> bool:
    if math.isnan(expected):
        return True  # NaN = "autopilot default": any reported value is that default
    return math.isclose(value, expected, rel_tol=1e-6, abs_tol=abs_tol)


def compare_items(sent: Sequence[MissionItem], read: Sequence[MissionItem], home_item: bool = True) -> str | None:
    """None if ``read`` (reported by the vehicle) is the mission ``sent``, else the first difference.

    Rules: same count; per item same seq, command and autocontinue; frame equal up to the
    float/_INT naming (not compared for items without a position, frame MAV_FRAME_MISSION);
    x, y equal; params and z equal to float32 precision (abs 1e-4, z 1e-3 m), a NaN param of ours
    matching anything; ``current`` is the vehicle's own state and not compared. With
    ``home_item`` only the command of item 0 is compared: the autopilot owns home.
    """
    if len(read) != len(sent):
        return f"vehicle holds {len(read)} items, we sent {len(sent)}"
    for ours, theirs in zip(sent, read):
        where = f"item {ours.seq}"
        if theirs.seq != ours.seq or theirs.command != ours.command:
            return f"{where}: vehicle has seq {theirs.seq} command {theirs.command}, we sent command {ours.command}"
        if home_item and ours.seq == 0:
            continue
        if ours.frame != MAV_FRAME_MISSION and _FRAME_CLASS.get(theirs.frame, theirs.frame) != _FRAME_CLASS.get(
                ours.frame, ours.frame):
            return f"{where}: frame {theirs.frame} on the vehicle, we sent {ours.frame}"
        if theirs.autocontinue != ours.autocontinue:
            return f"{where}: autocontinue {theirs.autocontinue} on the vehicle, we sent {ours.autocontinue}"
        if (theirs.x, theirs.y) != (ours.x, ours.y):
            return f"{where}: x, y = {theirs.x}, {theirs.y} on the vehicle, we sent {ours.x}, {ours.y}"
        for name in ("param1", "param2", "param3", "param4"):
            if not _close(getattr(theirs, name), getattr(ours, name), 1e-4):
                return f"{where}: {name} = {getattr(theirs, name)!r} on the vehicle, we sent {getattr(ours, name)!r}"
        if not _close(theirs.z, ours.z, 1e-3):
            return f"{where}: z = {theirs.z!r} on the vehicle, we sent {ours.z!r}"
    return None


def _item_from_msg(msg: Any) -> MissionItem:
    return MissionItem(seq=msg.seq, frame=msg.frame, command=msg.command, current=msg.current,
                       autocontinue=msg.autocontinue, param1=msg.param1, param2=msg.param2, param3=msg.param3,
                       param4=msg.param4, x=msg.x, y=msg.y, z=msg.z,
                       mission_type=getattr(msg, "mission_type", 0))


class _Finished(Exception):
    def __init__(self, result: UploadResult) -> None:
        super().__init__(result.message)
        self.result = result


class MissionTransfer:
    """One mission upload + read-back over an open pymavlink link (see the module docstring).

    :param link: pymavlink connection (``open_link``); not closed here.
    :param items: the mission, seq 0..n-1.
    :param timeout_s: per-operation timeout (CLEAR_ALL, COUNT, REQUEST_LIST, silence between requests), s.
    :param item_timeout_s: read-back per-item re-request timeout, s.
    :param retries: re-sends per awaited answer before giving up (reset on progress).
    :param heartbeat_timeout_s: how long to wait for an autopilot heartbeat, s.
    :param clear_first: send MISSION_CLEAR_ALL before uploading.
    :param home_item: item 0 is home (read-back compares only its command).
    :param target_system: autopilot sysid to talk to; 0 = the first autopilot heard.
    :param target_component: autopilot compid; 0 = the one of its heartbeat.
    :param cancel: set it to cancel the transfer (it then ends CANCELLED, telling the vehicle).
    :param clock: monotonic clock, s (for tests).
    :param on_message: observer of every mission-protocol message sent (heartbeats excluded) and
        every one received from the target, called on the transfer's thread; its errors are
        logged in :attr:`log` and never end the transfer.
    :param target_heard: the caller heard the target (both ids given) within ``heartbeat_timeout_s``
        on this link: skip the wait for a heartbeat (:class:`MissionUploader` with ``keep_link``).
    :param partial_from: send only the items from this seq on (MISSION_WRITE_PARTIAL_LIST, no
        clear): the vehicle keeps the ones before, e.g. the ones it is flying; it must already hold a
        mission of ``len(items)`` items. The read-back still compares every item.
    :param verify_only: upload nothing: read the vehicle's mission back and compare it with
        ``items`` (``SUCCESS`` = the vehicle holds exactly them), e.g. before starting a flight.
    """

    def __init__(self, link: Any, items: Sequence[MissionItem], *, timeout_s: float = DEFAULT_TIMEOUT_S,
                 item_timeout_s: float = DEFAULT_ITEM_TIMEOUT_S, retries: int = DEFAULT_RETRIES,
                 heartbeat_timeout_s: float = DEFAULT_HEARTBEAT_TIMEOUT_S,
                 clear_first: bool = True, home_item: bool = True,
                 target_system: int = 0, target_component: int = 0, cancel: threading.Event | None = None,
                 clock: Callable[[], float] = time.monotonic, on_message: MessageObserver | None = None,
                 target_heard: bool = False, verify_only: bool = False, partial_from: int | None = None) -> None:
        for name, value in (("timeout_s", timeout_s), ("item_timeout_s", item_timeout_s),
                            ("heartbeat_timeout_s", heartbeat_timeout_s)):
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be a finite time > 0 s, got {value!r}")
        if not (isinstance(retries, int) and retries >= 0):
            raise ValueError(f"retries must be an int >= 0, got {retries!r}")
        if target_heard and not (target_system and target_component):
            raise ValueError("target_heard needs target_system and target_component")
        self.target_heard = target_heard
        self.verify_only = verify_only
        if partial_from is not None and not (0 < partial_from < len(items)):
            raise ValueError(f"partial_from must be a seq in 1..{len(items) - 1}, got {partial_from!r}")
        self.partial_from = partial_from
        #: The items the vehicle must ask for.
        self._needed = set(range(partial_from or 0, len(items)))
        self.link = link
        self.items = tuple(items)
        self.timeout_s, self.item_timeout_s, self.retries = timeout_s, item_timeout_s, retries
        self.heartbeat_timeout_s = heartbeat_timeout_s
        self.clear_first, self.home_item = clear_first, home_item
        self.target = (target_system, target_component)
        self.cancel = cancel or threading.Event()
        self.clock = clock
        self.on_message = on_message
        self.phase = Phase.HEARTBEAT
        self._deadline = 0.0
        self._attempts = 0          # re-sends of the message awaited now
        self._total_retries = 0
        self._restarts = 0          # uploads restarted because the vehicle went silent
        # Items sent at least once, over all restarts: the items are the same in every attempt, so a
        # vehicle finishing an earlier attempt holds our mission too (the read-back checks it).
        self._sent: set[int] = set()
        self._read: list[MissionItem] = []
        self._read_count = -1
        self._t0 = self._t_upload = self._t_accepted = self._t_readback = math.nan
        self._next_heartbeat = 0.0
        self.log: list[str] = []    # protocol events worth knowing (ignored messages, restarts)

    # ----- driving -------------------------------------------------------------------------
    def run(self) -> UploadResult:
        """Run the transfer to its end (blocking; polls the link every <= 50 ms)."""
        self._t0 = self.clock()
        try:
            problem = self._check_items()
            if problem:
                self._finish(UploadStatus.INVALID_MISSION, problem)
            self._set_deadline(self.heartbeat_timeout_s)
            if self.target_heard:
                self._send_heartbeat(self.clock())
                self._on_target_found()
            while True:
                if self.cancel.is_set():
                    self._cancel()
                now = self.clock()
                if now >= self._next_heartbeat:
                    self._send_heartbeat(now)
                wait = max(0.0, min(self._deadline, self._next_heartbeat, now + 0.05) - now)
                msg = self._recv(wait)
                if msg is not None:
                    self._on_message(msg)
                if self.clock() >= self._deadline:
                    self._on_timeout()
        except _Finished as done:
            self.phase = Phase.DONE
            return done.result

    def _check_items(self) -> str | None:
        if len(self.items) > 65535:
            return f"{len(self.items)} items do not fit MISSION_COUNT (max 65535)"
        for i, item in enumerate(self.items):
            if item.seq != i:
                return f"item {i} has seq {item.seq}; items must be numbered 0..n-1"
        return None

    def _recv(self, timeout: float) -> Any:
        try:
            msg = self.link.recv_match(blocking=True, timeout=timeout)
        except OSError as err:
            if self.phase is Phase.HEARTBEAT:  # e.g. ICMP port unreachable before anyone listens
                time.sleep(timeout)
                return None
            self._finish(UploadStatus.CONNECTION_ERROR, f"link read failed: {err}")
        if msg is None or msg.get_type() == "BAD_DATA":
            return None
        return msg

    def _send(self, name: str, *args: Any) -> None:
        try:
            msg = getattr(self.link.mav, name + "_encode")(*args)
            self.link.mav.send(msg)
        except OSError as err:
            if self.phase is not Phase.HEARTBEAT:
                self._finish(UploadStatus.CONNECTION_ERROR, f"link write failed ({name}): {err}")
            return
        if name != "heartbeat":
            self._observe("sent", msg)

    def _observe(self, direction: str, msg: Any) -> None:
        if self.on_message is None:
            return
        try:
            self.on_message(direction, msg.to_dict())
        except Exception as err:  # an observer's bug must not end the transfer
            self.log.append(f"on_message observer failed: {err!r}")

    def _send_heartbeat(self, now: float) -> None:
        self._send("heartbeat", mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE)
        self._next_heartbeat = now + 1.0

    def _set_deadline(self, seconds: float) -> None:
        self._deadline = self.clock() + seconds

    def _finish(self, status: UploadStatus, message: str, mav_result: str | None = None) -> None:
        now = self.clock()
        raise _Finished(UploadResult(
            status=status, message=message, phase=self.phase, mav_result=mav_result,
            upload_s=self._t_accepted - self._t_upload, readback_s=now - self._t_readback, total_s=now - self._t0,
            retries=self._total_retries, item_count=len(self.items), target=self.target,
            readback=tuple(self._read)))

    # ----- phases --------------------------------------------------------------------------
    def _enter(self, phase: Phase, timeout: float) -> None:
        self.log.append(f"{self.clock() - self._t0:.3f} s: {phase.value}")
        self.phase = phase
        self._attempts = 0
        self._set_deadline(timeout)

    def _start_upload(self) -> None:
        if math.isnan(self._t_upload):
            self._t_upload = self.clock()
        if not self.items:  # an empty mission is the clear already done (COUNT 0 deadlocks MAVSDK)
            self._t_accepted = self.clock()
            self._start_readback()
            return
        self._enter(Phase.COUNT, self.timeout_s)
        self._send_count()

    def _send_count(self) -> None:
        if self.partial_from is not None:
            self._send("mission_write_partial_list", *self.target, self.partial_from, len(self.items) - 1,
                       mavlink.MAV_MISSION_TYPE_MISSION)
        else:
            self._send("mission_count", *self.target, len(self.items), mavlink.MAV_MISSION_TYPE_MISSION)

    def _start_readback(self) -> None:
        self._t_readback = self.clock()
        self._read.clear()
        self._read_count = -1
        self._enter(Phase.READBACK_COUNT, self.timeout_s)
        self._send("mission_request_list", *self.target, mavlink.MAV_MISSION_TYPE_MISSION)

    def _request_read_item(self) -> None:
        self._send("mission_request_int", *self.target, len(self._read), mavlink.MAV_MISSION_TYPE_MISSION)

    def _cancel(self) -> None:
        if self.phase in (Phase.COUNT, Phase.ITEMS, Phase.ACK, Phase.READBACK_ITEMS):
            self._send("mission_ack", *self.target, mavlink.MAV_MISSION_OPERATION_CANCELLED,
                       mavlink.MAV_MISSION_TYPE_MISSION)
        self._finish(UploadStatus.CANCELLED, f"cancelled by the caller in phase {self.phase.value}")

    # ----- events --------------------------------------------------------------------------
    def _on_timeout(self) -> None:
        phase = self.phase
        if phase is Phase.HEARTBEAT:
            self._finish(UploadStatus.NO_HEARTBEAT,
                         f"no autopilot heartbeat within {self.heartbeat_timeout_s:g} s")
        if self._attempts >= self.retries and phase not in (Phase.ITEMS, Phase.ACK):
            what = {Phase.CLEAR: "MISSION_ACK to MISSION_CLEAR_ALL", Phase.COUNT: "a request after MISSION_COUNT",
                    Phase.READBACK_COUNT: "MISSION_COUNT to MISSION_REQUEST_LIST",
                    Phase.READBACK_ITEMS: f"MISSION_ITEM_INT {len(self._read)} on read-back"}[phase]
            self._finish(UploadStatus.TIMEOUT, f"no {what} after {self.retries + 1} tries")
        self._attempts += 1
        self._total_retries += 1
        if phase is Phase.CLEAR:
            self._set_deadline(self.timeout_s)
            self._send("mission_clear_all", *self.target, mavlink.MAV_MISSION_TYPE_MISSION)
        elif phase is Phase.COUNT:
            self._set_deadline(self.timeout_s)
            self._send_count()
        elif phase in (Phase.ITEMS, Phase.ACK):
            # The vehicle drives the item transfer and re-requests on its own timeout; silence for
            # timeout_s means it gave up (MAVSDK does after 5 tries on one item) or the final ACK was
            # lost. Restart the upload: a new MISSION_COUNT is always safe (a busy vehicle ignores it).
            if self._restarts >= self.retries:
                what = "the final MISSION_ACK" if phase is Phase.ACK else "the next MISSION_REQUEST"
                self._finish(UploadStatus.TIMEOUT, f"no {what} after {self._restarts + 1} uploads")
            self._restarts += 1
            self.log.append(f"vehicle silent in phase {phase.value}: restarting the upload from MISSION_COUNT")
            self._enter(Phase.COUNT, self.timeout_s)
            self._send_count()
        elif phase is Phase.READBACK_COUNT:
            self._set_deadline(self.timeout_s)
            self._send("mission_request_list", *self.target, mavlink.MAV_MISSION_TYPE_MISSION)
        elif phase is Phase.READBACK_ITEMS:
            self._set_deadline(self.item_timeout_s)
            self._request_read_item()

    def _from_target(self, msg: Any) -> bool:
        if msg.get_srcSystem() != self.target[0] or msg.get_srcComponent() != self.target[1]:
            return False
        to = getattr(msg, "target_system", 0)
        if to not in (0, GCS_SYSTEM_ID):
            return False
        return getattr(msg, "mission_type", 0) == mavlink.MAV_MISSION_TYPE_MISSION

    def _on_message(self, msg: Any) -> None:
        kind = msg.get_type()
        if self.phase is Phase.HEARTBEAT:
            is_autopilot = kind == "HEARTBEAT" and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID \
                and msg.type != mavlink.MAV_TYPE_GCS
            if is_autopilot:
                sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
                if self.target[0] in (0, sysid) and self.target[1] in (0, compid):
                    self.target = (sysid, compid)
                    self._on_target_found()
            return
        if not self._from_target(msg):
            return
        if kind in _PROTOCOL_KINDS:
            self._observe("received", msg)
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            self._on_request(msg)
        elif kind == "MISSION_ACK":
            self._on_ack(msg)
        elif kind == "MISSION_COUNT":
            self._on_count(msg)
        elif kind == "MISSION_ITEM_INT":
            self._on_item(msg)

    def _on_target_found(self) -> None:
        if self.verify_only:
            self._t_upload = self._t_accepted = self.clock()
            self._start_readback()
        elif self.clear_first and self.partial_from is None or not self.items:
            self._enter(Phase.CLEAR, self.timeout_s)
            self._send("mission_clear_all", *self.target, mavlink.MAV_MISSION_TYPE_MISSION)
        else:
            self._start_upload()

    def _on_request(self, msg: Any) -> None:
        if self.phase not in (Phase.COUNT, Phase.ITEMS, Phase.ACK):
            self.log.append(f"ignored {msg.get_type()} {msg.seq} in phase {self.phase.value}")
            return
        seq = msg.seq
        if seq >= len(self.items):
            self._finish(UploadStatus.PROTOCOL_ERROR,
                         f"vehicle requested item {seq} of a {len(self.items)}-item mission")
        if self.phase is Phase.COUNT:
            self._enter(Phase.ITEMS, self.timeout_s)
        self.phase = Phase.ITEMS
        self._attempts = 0  # the vehicle is alive and asking
        self._set_deadline(self.timeout_s)
        it = self.items[seq]
        self._send("mission_item_int", *self.target, seq, it.frame, it.command, it.current, it.autocontinue,
                   it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z, mavlink.MAV_MISSION_TYPE_MISSION)
        self._sent.add(seq)
        if self._needed <= self._sent:
            self.phase = Phase.ACK

    def _on_ack(self, msg: Any) -> None:
        result = msg.type
        name = _MISSION_RESULT_NAMES.get(result, f"MAV_MISSION_RESULT {result}")
        if self.phase is Phase.CLEAR:
            if result != mavlink.MAV_MISSION_ACCEPTED:
                self._finish(UploadStatus.ERROR_ACK, f"vehicle refused MISSION_CLEAR_ALL: {name}", name)
            self._start_upload()
        elif self.phase in (Phase.COUNT, Phase.ITEMS, Phase.ACK):
            if result == mavlink.MAV_MISSION_ACCEPTED:
                if self.phase is Phase.COUNT and not self._sent:  # nothing sent yet: cannot be ours
                    self.log.append("ignored a stale MISSION_ACK(ACCEPTED) before any request")
                    return
                if not self._needed <= self._sent:
                    missing = sorted(self._needed - self._sent)
                    self._finish(UploadStatus.PROTOCOL_ERROR, f"vehicle accepted the mission without requesting "
                                 f"{len(missing)} item(s), first {missing[0]}")
                self._t_accepted = self.clock()
                self._start_readback()
            elif result == mavlink.MAV_MISSION_INVALID_SEQUENCE and self.phase is not Phase.COUNT:
                # Out-of-sequence is recoverable (mission protocol); ArduPilot sends these on noisy links.
                self.log.append("ignored MAV_MISSION_INVALID_SEQUENCE during item transfer")
            else:
                self._finish(UploadStatus.ERROR_ACK, f"vehicle rejected the mission: {name}", name)
        elif self.phase in (Phase.READBACK_COUNT, Phase.READBACK_ITEMS):
            if result != mavlink.MAV_MISSION_ACCEPTED:
                self._finish(UploadStatus.ERROR_ACK, f"vehicle refused the read-back: {name}", name)

    def _on_count(self, msg: Any) -> None:
        if self.phase is Phase.READBACK_COUNT:
            self._read_count = msg.count
            if msg.count == 0:
                self._complete_readback()
            self._enter(Phase.READBACK_ITEMS, self.item_timeout_s)
            self._request_read_item()
        elif self.phase is Phase.READBACK_ITEMS and msg.count != self._read_count:
            self._finish(UploadStatus.READBACK_MISMATCH,
                         f"vehicle reported {msg.count} items, then {self._read_count}")

    def _on_item(self, msg: Any) -> None:
        if self.phase is not Phase.READBACK_ITEMS or msg.seq != len(self._read):
            return  # a late duplicate; the timeout re-requests what we still need
        self._read.append(_item_from_msg(msg))
        if len(self._read) == self._read_count:
            self._send("mission_ack", *self.target, mavlink.MAV_MISSION_ACCEPTED, mavlink.MAV_MISSION_TYPE_MISSION)
            self._complete_readback()
        self._attempts = 0
        self._set_deadline(self.item_timeout_s)
        self._request_read_item()

    def _complete_readback(self) -> None:
        problem = compare_items(self.items, self._read, self.home_item)
        if problem:
            self._finish(UploadStatus.READBACK_MISMATCH, f"read-back differs: {problem}")
        done = "on the vehicle, verified" if self.verify_only else "uploaded and verified"
        self._finish(UploadStatus.SUCCESS, f"{len(self.items)} items {done}")
