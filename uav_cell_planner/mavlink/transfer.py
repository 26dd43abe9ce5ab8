"""The MAVLink mission upload protocol, as an explicit state machine with named results.

The transfer runs over any open link object with pymavlink's ``recv_match`` / ``mav`` interface
(a pymavlink connection, or a :class:`~.link.VehicleLink` channel); opening links and running
transfers off the caller's thread is :mod:`.upload`. What a transfer reports is :mod:`.results`;
the read-back's comparison :mod:`.compare`.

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
                   vehicle drives re-requests. Once the link has lost something, each item goes
                   out twice; when the vehicle's next request is overdue, the next items go out
                   unasked ("nudges", in sequence; vehicles that serve in sequence ignore the
                   ones they have; not for PX4, which aborts on an item it did not expect).
``ACK``            all items sent, waiting for MISSION_ACK. Only MAV_MISSION_ACCEPTED after every
                   item of this attempt went out counts. Silence for ``timeout_s`` in ITEMS or
                   ACK (the vehicle gave up, or the final ACK was lost) restarts the upload, at
                   most ``retries`` times; once every item went out, a restart first reads the
                   vehicle's mission back and ends verified if it is ours.
``READBACK_COUNT`` MISSION_REQUEST_LIST until MISSION_COUNT.
``READBACK_ITEMS`` MISSION_REQUEST_INT per item (re-requested with an adaptive timeout, at most
                   ``item_timeout_s``), then MISSION_ACK(ACCEPTED); float MISSION_ITEM answers
                   are accepted (compared to float32 precision); a read-back that stalls is
                   restarted with MISSION_REQUEST_LIST (a server that rewinds on a late
                   duplicate request, as MAVSDK's does, is followed back).
``CLEANUP``        after a failure that may have left part of a mission on the vehicle:
                   MISSION_CLEAR_ALL, then MISSION_REQUEST_LIST until the vehicle reports no
                   mission; the result says what the vehicle holds (:class:`VehicleMission`).

Every way out is an :class:`UploadStatus`; ``SUCCESS`` only after an ACCEPTED upload whose
read-back matches (or a read-back that matches after a lost final ACK). The design follows
MAVSDK's ``mavlink_mission_transfer_client.cpp`` and QGroundControl's ``PlanManager`` (see
``doc/mavlink.md`` for where it differs).
"""
from __future__ import annotations

import collections
import enum
import math
import statistics
import threading
import time
from dataclasses import replace
from typing import Any, Callable, Sequence

from pymavlink.dialects.v20 import common as mavlink

from .compare import compare_items, item_from_msg
from .connection import GCS_SYSTEM_ID
from .mission import MissionItem
from .results import MessageObserver, Phase, UploadResult, UploadStatus, VehicleMission
from .signing import signing_problem

#: Messages of the mission protocol a vehicle sends us (others, e.g. MISSION_CURRENT, are telemetry).
_PROTOCOL_KINDS = frozenset({"MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK", "MISSION_COUNT",
                             "MISSION_ITEM_INT", "MISSION_ITEM"})
_MISSION_RESULT_NAMES = {v: e.name for v, e in mavlink.enums["MAV_MISSION_RESULT"].items()}
#: MISSION_ACK results about the mission itself: sending the same mission again gets the same answer.
_FINAL_RESULTS = frozenset({
    mavlink.MAV_MISSION_UNSUPPORTED_FRAME, mavlink.MAV_MISSION_UNSUPPORTED, mavlink.MAV_MISSION_NO_SPACE,
    mavlink.MAV_MISSION_INVALID, mavlink.MAV_MISSION_INVALID_PARAM1, mavlink.MAV_MISSION_INVALID_PARAM2,
    mavlink.MAV_MISSION_INVALID_PARAM3, mavlink.MAV_MISSION_INVALID_PARAM4, mavlink.MAV_MISSION_INVALID_PARAM5_X,
    mavlink.MAV_MISSION_INVALID_PARAM6_Y, mavlink.MAV_MISSION_INVALID_PARAM7, mavlink.MAV_MISSION_DENIED})
#: Protocol defaults (MAVLink mission protocol): per-operation timeout, s; read-back per-item
#: timeout, s; re-sends per awaited answer; how long to wait for an autopilot heartbeat, s.
DEFAULT_TIMEOUT_S = 1.5
DEFAULT_ITEM_TIMEOUT_S = 0.25
DEFAULT_RETRIES = 5
DEFAULT_HEARTBEAT_TIMEOUT_S = 3.0
#: Shortest adaptive re-request / nudge timeout, s (4 x the measured round trip, at most item_timeout_s).
MIN_RTO_S = 0.03
#: Round trips kept for the estimate (their median).
RTT_SAMPLES = 15
#: Shortest re-send interval of MISSION_CLEAR_ALL / MISSION_COUNT / MISSION_REQUEST_LIST, s.
OP_RESEND_MIN_S = 0.25
#: Our heartbeat period while waiting for the autopilot's, s (it may only talk once it heard us).
HEARTBEAT_WAIT_PERIOD_S = 0.25
#: Nudges per vehicle request: the k-th sends the last answered item and the k next ones.
NUDGE_MAX = 3
#: Autopilots that take an item with the next expected seq whether asked for it or not, and ignore
#: (or NACK with MAV_MISSION_INVALID_SEQUENCE) the others: nudging is safe with them. PX4 is not
#: one (an unexpected seq aborts its transfer); 0 is MAV_AUTOPILOT_GENERIC (MAVSDK's server).
NUDGE_AUTOPILOTS = frozenset({mavlink.MAV_AUTOPILOT_GENERIC, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA})
#: Rounds of the cleanup after a failed upload (MISSION_CLEAR_ALL, then MISSION_REQUEST_LIST until
#: the vehicle reports no mission; MAVSDK keeps the prefix of a receive that ends after our clear).
CLEANUP_ROUNDS = 3
#: The cleanup takes at most this many timeout_s after the drain (each message re-sent every _op_resend_s()).
CLEANUP_TIMEOUTS = 4
#: Before clearing, wait until this long (s; or 2 x timeout_s) passed since our last item, unless the
#: vehicle ended its receive with an ACK: MAVSDK's receive ends 2.5 s after the last item it got
#: (5 requests 0.5 s apart) and then installs its items, even after a clear.
DRAIN_MIN_S = 3.0
#: After this many timeout_s without an answer to CLEAR / COUNT / REQUEST_LIST, a vehicle that signs
#: its messages while we do not is named (``SIGNING_REQUIRED``) instead of waiting for every retry.
SIGNING_HINT_TIMEOUTS = 2


class _Readback(str, enum.Enum):
    VERIFY = "verify"   # after an ACCEPTED upload (or verify_only): a mismatch is READBACK_MISMATCH
    PROBE = "probe"     # after the vehicle went silent with every item sent: a match is SUCCESS, else restart


class _Finished(Exception):
    def __init__(self, result: UploadResult) -> None:
        super().__init__(result.message)
        self.result = result


class _Failed(Exception):
    """A failure: the run loop decides whether a cleanup comes before it is returned."""

    def __init__(self, result: UploadResult) -> None:
        super().__init__(result.message)
        self.result = result


class MissionTransfer:
    """One mission upload + read-back over an open pymavlink link (see the module docstring).

    :param link: pymavlink connection (``open_link``); not closed here.
    :param items: the mission, seq 0..n-1.
    :param timeout_s: per-operation timeout (CLEAR_ALL, COUNT, REQUEST_LIST, silence between requests), s.
    :param item_timeout_s: longest read-back per-item re-request timeout, s (the timeout adapts to
        the measured round trip: 4 x, at least :data:`MIN_RTO_S`, doubling per unanswered try
        after the second).
    :param retries: re-sends per awaited answer before giving up (reset on progress); also the
        most upload restarts and read-back restarts.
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
    :param verify_only: upload nothing: read the vehicle's mission back and compare it with
        ``items`` (``SUCCESS`` = the vehicle holds exactly them), e.g. before starting a flight.
    :param partial_from: send only the items from this seq on (MISSION_WRITE_PARTIAL_LIST, no
        clear): the vehicle keeps the ones before, e.g. the ones it is flying; it must already hold a
        mission of ``len(items)`` items. The read-back still compares every item. No cleanup
        after a failure (nor with ``clear_first=False``): the vehicle flies that mission.
    :param partial_to: with ``partial_from``, the last seq sent (default: the last item): the vehicle
        already holds the ones after it (ArduCopter restarts the leg it flies once per item written
        in AUTO, so a rest rewritten in flight sends only what changed).
    :param budget_s: longest wall time until a verified upload, s (then ``TIMEOUT``, and the
        cleanup, which has its own bound); None: only the retries bound it.
    :param nudge: send the next items unasked when the vehicle's request is overdue; None: only
        to autopilots in :data:`NUDGE_AUTOPILOTS` (known from their heartbeat).
    :param cleanup: after a failure that may have left part of our mission on the vehicle, clear it
        and read back that it is empty (``vehicle_holds``), if this transfer cleared first; False:
        leave the vehicle as it is.
    """

    def __init__(self, link: Any, items: Sequence[MissionItem], *, timeout_s: float = DEFAULT_TIMEOUT_S,
                 item_timeout_s: float = DEFAULT_ITEM_TIMEOUT_S, retries: int = DEFAULT_RETRIES,
                 heartbeat_timeout_s: float = DEFAULT_HEARTBEAT_TIMEOUT_S,
                 clear_first: bool = True, home_item: bool = True,
                 target_system: int = 0, target_component: int = 0, cancel: threading.Event | None = None,
                 clock: Callable[[], float] = time.monotonic, on_message: MessageObserver | None = None,
                 target_heard: bool = False, verify_only: bool = False, partial_from: int | None = None,
                 partial_to: int | None = None,
                 budget_s: float | None = None, nudge: bool | None = None, cleanup: bool = True) -> None:
        for name, value in (("timeout_s", timeout_s), ("item_timeout_s", item_timeout_s),
                            ("heartbeat_timeout_s", heartbeat_timeout_s)):
            if not (isinstance(value, (int, float)) and value > 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be a finite time > 0 s, got {value!r}")
        if budget_s is not None and not (isinstance(budget_s, (int, float)) and budget_s > 0
                                         and math.isfinite(budget_s)):
            raise ValueError(f"budget_s must be None or a finite time > 0 s, got {budget_s!r}")
        if not (isinstance(retries, int) and not isinstance(retries, bool) and retries >= 0):
            raise ValueError(f"retries must be an int >= 0, got {retries!r}")
        if target_heard and not (target_system and target_component):
            raise ValueError("target_heard needs target_system and target_component")
        if partial_from is not None and not (isinstance(partial_from, int) and 0 < partial_from < len(items)):
            raise ValueError(f"partial_from must be a seq in 1..{len(items) - 1}, got {partial_from!r}")
        if partial_to is not None and not (partial_from is not None and isinstance(partial_to, int)
                                           and partial_from <= partial_to < len(items)):
            raise ValueError(f"partial_to must be a seq in partial_from..{len(items) - 1}, got {partial_to!r}")
        self.partial_from = partial_from
        #: The last seq sent.
        self._last_seq = len(items) - 1 if partial_to is None else partial_to
        #: The items the vehicle must ask for in an attempt.
        self._needed = set(range(partial_from or 0, self._last_seq + 1))
        self.target_heard = target_heard
        self.verify_only = verify_only
        self.link = link
        self.items = tuple(items)
        self.timeout_s, self.item_timeout_s, self.retries = timeout_s, item_timeout_s, retries
        self.heartbeat_timeout_s = heartbeat_timeout_s
        self.budget_s = budget_s
        self.nudge = nudge
        self.cleanup = cleanup
        self.clear_first, self.home_item = clear_first, home_item
        self.target = (target_system, target_component)
        self.cancel = cancel or threading.Event()
        self.clock = clock
        self.on_message = on_message
        self.phase = Phase.HEARTBEAT
        self.log: list[str] = []    # protocol events worth knowing (ignored messages, restarts)
        self._autopilot = -1        # MAV_AUTOPILOT of the target's heartbeat, -1 until heard
        self._deadline = 0.0
        self._budget_end = math.inf
        self._attempts = 0          # re-sends of the message awaited now
        self._total_retries = 0
        self._restarts = 0          # uploads restarted (vehicle silent, gave up, or a transient NACK)
        self._modified = False      # we sent MISSION_CLEAR_ALL or MISSION_COUNT: the vehicle's mission may have changed
        self._heard = False         # the target answered a mission message
        self._cleared_first = False  # this transfer began with MISSION_CLEAR_ALL
        # Upload bookkeeping: every item sent at least once over all attempts (a vehicle finishing
        # an earlier attempt holds our mission too), and in this attempt (an ACCEPTED counts only
        # once every item of this attempt went out).
        self._sent: set[int] = set()
        self._attempt_sent: set[int] = set()
        self._answered: set[int] = set()  # requests answered in this attempt (a repeat = loss)
        self._copies = 1                  # copies per item sent: 2 once the link lost something
        self._beyond: int | None = None   # last ignored request for an item >= count
        self._last_nack: str | None = None
        self._nudge_at = math.inf
        self._nudge_base = 0
        self._nudges = 0
        # Round trips, s: answers to messages we sent once (Karn). The median of the recent ones, as
        # some are not round trips (a vehicle's own re-request after a loss comes 0.5 s later).
        self._rtts: collections.deque[float] = collections.deque(maxlen=RTT_SAMPLES)
        self._rtt_key: tuple[str, int] | None = None  # what answer would time the last first send
        # The latest a duplicate read-back answer came after its first request, s: a link that
        # delays (reorders) messages this much gets no re-request sooner (each would rewind MAVSDK).
        self._late_s = 0.0
        self._rb_asked: dict[int, float] = {}  # read-back seq -> when first requested
        self._rtt_t = 0.0
        # Read-back.
        self._rb_purpose = _Readback.VERIFY
        self._rb_restarts = 0
        self._rb_legacy = False     # request with legacy MISSION_REQUEST (the vehicle NACKed _INT)
        self._rb_float = False      # the vehicle answered with float MISSION_ITEMs
        self._rb_any_item = False
        self._rb_rewind: int | None = None   # a duplicate answer showed the server back at this seq
        self._rb_cursor: int | None = None   # walking a rewound server forward, next seq to request
        self._rb_nack: str | None = None     # the last error ACK during this read-back
        self._read: list[MissionItem] = []
        self._read_count = -1
        # Cleanup.
        self._op_start = 0.0               # when the current CLEAR / COUNT / READBACK_COUNT began
        self._last_item_t = -math.inf      # when we last sent an item
        self._last_ack_t = -math.inf       # when the vehicle last sent a MISSION_ACK while we uploaded
        self._pending: UploadResult | None = None
        self._cleanup_step = ""
        self._cleanup_rounds = 0
        self._cleanup_budget_s = 0.0
        self._t0 = self._t_upload = self._t_accepted = self._t_readback = math.nan
        self._next_heartbeat = 0.0

    # ----- driving -------------------------------------------------------------------------
    def run(self) -> UploadResult:
        """Run the transfer to its end (blocking; polls the link every <= 50 ms)."""
        self._t0 = self.clock()
        if self.budget_s is not None:
            self._budget_end = self._t0 + self.budget_s
        try:
            try:
                problem = self._check_items()
                if problem:
                    self._fail(UploadStatus.INVALID_MISSION, problem)
                self._set_deadline(self.heartbeat_timeout_s)
                if self.target_heard:
                    self._send_heartbeat(self.clock())
                    self._on_target_found()
            except _Failed as failed:
                self._after_failure(failed.result)
            while True:
                try:
                    self._step()
                except _Failed as failed:
                    self._after_failure(failed.result)
        except _Finished as done:
            self.phase = Phase.DONE
            return done.result

    def _step(self) -> None:
        if self.cancel.is_set() and self.phase is not Phase.CLEANUP:
            self._cancel()
        now = self.clock()
        if now >= self._next_heartbeat:
            self._send_heartbeat(now)
        if now >= self._budget_end:
            self._budget_end = math.inf
            if self.phase is Phase.CLEANUP:
                what = "MISSION_ACK to MISSION_CLEAR_ALL" if self._cleanup_step == "clear" else \
                    "MISSION_COUNT to MISSION_REQUEST_LIST"
                self._finish_cleanup(VehicleMission.UNKNOWN, -1, f"what the vehicle holds is unknown: no {what} "
                                     f"in the cleanup within {self._cleanup_budget_s:.1f} s")
            self._fail(UploadStatus.TIMEOUT, f"no verified upload within the {self.budget_s:g} s budget "
                       f"(phase {self.phase.value}, {len(self._sent)} of {len(self.items)} items sent)")
        until = min(self._deadline, self._next_heartbeat, self._nudge_at, self._budget_end, now + 0.05)
        msg = self._recv(max(0.0, until - now))
        if msg is not None:
            self._on_message(msg)
        now = self.clock()
        if now >= self._nudge_at:
            self._on_nudge()
        if now >= self._deadline:
            self._on_timeout()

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
            self._link_failed(f"link read failed: {err}")
        if msg is None or msg.get_type() == "BAD_DATA":
            return None
        return msg

    def _link_failed(self, why: str) -> None:
        if self.phase is Phase.CLEANUP and self._pending is not None:
            self._finish_cleanup(VehicleMission.UNKNOWN, -1, f"the cleanup failed: {why}")
        self._fail(UploadStatus.CONNECTION_ERROR, why)

    def _send(self, name: str, *args: Any) -> None:
        try:
            msg = getattr(self.link.mav, name + "_encode")(*args)
            self.link.mav.send(msg)
        except OSError as err:
            if self.phase is not Phase.HEARTBEAT:
                self._link_failed(f"link write failed ({name}): {err}")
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
        self._next_heartbeat = now + (HEARTBEAT_WAIT_PERIOD_S if self.phase is Phase.HEARTBEAT else 1.0)

    def _set_deadline(self, seconds: float) -> None:
        self._deadline = self.clock() + seconds

    def _result(self, status: UploadStatus, message: str, mav_result: str | None = None,
                holds: VehicleMission = VehicleMission.UNKNOWN, vehicle_items: int = -1) -> UploadResult:
        now = self.clock()
        return UploadResult(
            status=status, message=message, phase=self.phase, mav_result=mav_result,
            upload_s=self._t_accepted - self._t_upload, readback_s=now - self._t_readback, total_s=now - self._t0,
            retries=self._total_retries, item_count=len(self.items), target=self.target,
            readback=tuple(self._read), vehicle_holds=holds, vehicle_items=vehicle_items)

    def _fail(self, status: UploadStatus, message: str, mav_result: str | None = None,
              holds: VehicleMission = VehicleMission.UNKNOWN, vehicle_items: int = -1) -> None:
        if status in (UploadStatus.TIMEOUT, UploadStatus.NO_HEARTBEAT):
            problem = signing_problem(self.link)
            if problem:
                status, message = UploadStatus.SIGNING_REQUIRED, f"{message}: {problem}"
        raise _Failed(self._result(status, message, mav_result, holds, vehicle_items))

    def _after_failure(self, result: UploadResult) -> None:
        """Return ``result`` (raise _Finished), or first clean the vehicle's mission up."""
        # Only items we sent can be left on the vehicle; a vehicle that never answered gets no cleanup.
        # A transfer that did not clear first (a mission replaced in flight: ArduPilot refuses to clear
        # the mission it flies in AUTO) does not clear after a failure either.
        if (self.cleanup and self._cleared_first and self._modified and (self._sent or self._heard)
                and not self.verify_only
                and self._pending is None
                and result.status not in (UploadStatus.CONNECTION_ERROR, UploadStatus.SIGNING_REQUIRED,
                                          UploadStatus.CANCELLED, UploadStatus.SUCCESS)):
            self._start_cleanup(result)
            return
        raise _Finished(result)

    def _succeed(self, note: str = "") -> None:
        done = "on the vehicle, verified" if self.verify_only else "uploaded and verified"
        raise _Finished(self._result(UploadStatus.SUCCESS, f"{len(self.items)} items {done}{note}",
                                     holds=VehicleMission.OURS, vehicle_items=len(self.items)))

    # ----- timing --------------------------------------------------------------------------
    def _rtt_start(self, answer_kind: str, key: int) -> None:
        self._rtt_key, self._rtt_t = (answer_kind, key), self.clock()

    def _rtt_answer(self, answer_kind: str, key: int) -> None:
        if self._rtt_key != (answer_kind, key):
            return
        self._rtts.append(self.clock() - self._rtt_t)
        self._rtt_key = None

    @property
    def rtt_s(self) -> float:
        """The round trip to the vehicle as measured in this transfer (median of the recent ones), s; NaN if none."""
        return statistics.median(self._rtts) if self._rtts else math.nan

    def _rto(self, tries: int = 0) -> float:
        """Re-request / nudge timeout, s: 4 round trips, at least MIN_RTO_S and the lateness of late
        answers seen (a link that reorders gets no re-request that would only come back as a late
        duplicate, and rewind MAVSDK's download server), at most item_timeout_s (which it is until
        measured); doubled per try after the second unanswered one (a slower vehicle is found out)."""
        base = self.item_timeout_s if not self._rtts else max(MIN_RTO_S, 4 * self.rtt_s, self._late_s)
        return min(self.item_timeout_s, base * 2 ** min(max(0, tries - 2), 8))

    def _op_resend_s(self) -> float:
        """Re-send interval of MISSION_CLEAR_ALL / MISSION_COUNT / MISSION_REQUEST_LIST, s: 2 re-request
        timeouts, at least OP_RESEND_MIN_S, at most timeout_s (the give-up time stays (retries + 1) timeout_s)."""
        return min(self.timeout_s, max(OP_RESEND_MIN_S, 2 * self._rto()))

    def _nudging(self) -> bool:
        if self.nudge is not None:
            return self.nudge
        return self._autopilot in NUDGE_AUTOPILOTS

    # ----- phases --------------------------------------------------------------------------
    def _enter(self, phase: Phase, timeout: float) -> None:
        self.log.append(f"{self.clock() - self._t0:.3f} s: {phase.value}")
        self.phase = phase
        self._attempts = 0
        self._set_deadline(timeout)

    def _enter_op(self, phase: Phase) -> None:
        """CLEAR, COUNT or READBACK_COUNT: re-sent every :meth:`_op_resend_s`, given up after
        ``(retries + 1) * timeout_s``."""
        self._enter(phase, self._op_resend_s())
        self._op_start = self.clock()

    def _start_clear(self) -> None:
        self._modified = self._cleared_first = True
        self._enter_op(Phase.CLEAR)
        self._rtt_start("MISSION_ACK", -1)
        self._send("mission_clear_all", *self.target, mavlink.MAV_MISSION_TYPE_MISSION)

    def _start_upload(self) -> None:
        if math.isnan(self._t_upload):
            self._t_upload = self.clock()
        if not self.items:  # an empty mission is the clear already done (COUNT 0 deadlocks MAVSDK)
            self._t_accepted = self.clock()
            self._start_readback(_Readback.VERIFY)
            return
        self._start_count()

    def _start_count(self) -> None:
        self._modified = True
        self._attempt_sent.clear()
        self._answered.clear()
        self._nudge_at = math.inf
        self._enter_op(Phase.COUNT)
        self._rtt_start("MISSION_REQUEST", self.partial_from or 0)
        self._send_count()

    def _send_count(self) -> None:
        if self.partial_from is not None:
            self._send("mission_write_partial_list", *self.target, self.partial_from, self._last_seq,
                       mavlink.MAV_MISSION_TYPE_MISSION)
        else:
            self._send("mission_count", *self.target, len(self.items), mavlink.MAV_MISSION_TYPE_MISSION)

    def _start_readback(self, purpose: _Readback) -> None:
        self._rb_purpose = purpose
        self._rb_restarts = 0
        self._nudge_at = math.inf
        self._t_readback = self.clock()
        self._begin_readback()

    def _begin_readback(self) -> None:
        self._read.clear()
        self._rb_asked.clear()
        self._read_count = -1
        self._rb_rewind = self._rb_cursor = None
        self._rb_nack = None
        self._enter_op(Phase.READBACK_COUNT)
        self._rtt_start("MISSION_COUNT", -1)
        self._send("mission_request_list", *self.target, mavlink.MAV_MISSION_TYPE_MISSION)

    def _restart_readback(self, why: str) -> None:
        """Read the mission again from MISSION_REQUEST_LIST (a stalled or confused download)."""
        if self._rb_restarts >= self.retries:
            self._readback_failed(why)
            return
        self._rb_restarts += 1
        self._total_retries += 1
        self.log.append(f"read-back restarted ({why})")
        # End the vehicle's download first: MAVSDK queues one download per REQUEST_LIST.
        self._send("mission_ack", *self.target, mavlink.MAV_MISSION_OPERATION_CANCELLED,
                   mavlink.MAV_MISSION_TYPE_MISSION)
        self._begin_readback()

    def _readback_failed(self, why: str) -> None:
        if self._rb_purpose is _Readback.PROBE:
            self.log.append(f"probe read-back failed ({why}): uploading again")
            self._start_count()
            return
        if self._rb_nack is not None:
            self._fail(UploadStatus.ERROR_ACK, f"vehicle refused the read-back: {self._rb_nack} ({why})",
                       self._rb_nack)
        self._fail(UploadStatus.TIMEOUT, why)

    def _request_read_item(self, first_try: bool = True) -> None:
        """Request the next item; while following a rewound server, its cursor too (the item we
        want first: a server that did not rewind answers it, which ends the walk)."""
        want = len(self._read)
        self._rb_asked.setdefault(want, self.clock())
        if first_try and self._rb_cursor is None:
            self._rtt_start("MISSION_ITEM", want)
        else:
            self._rtt_key = None
        name = "mission_request" if self._rb_legacy else "mission_request_int"
        self._send(name, *self.target, want, mavlink.MAV_MISSION_TYPE_MISSION)
        if self._rb_cursor is not None:
            self._send(name, *self.target, self._rb_cursor, mavlink.MAV_MISSION_TYPE_MISSION)

    def _cancel(self) -> None:
        note = ""
        probing = self.phase in (Phase.READBACK_COUNT, Phase.READBACK_ITEMS) and self._rb_purpose is _Readback.PROBE
        if self.phase in (Phase.COUNT, Phase.ITEMS, Phase.ACK, Phase.READBACK_COUNT, Phase.READBACK_ITEMS):
            self._send("mission_ack", *self.target, mavlink.MAV_MISSION_OPERATION_CANCELLED,
                       mavlink.MAV_MISSION_TYPE_MISSION)
        if self.cleanup and self._cleared_first and (self.phase in (Phase.COUNT, Phase.ITEMS, Phase.ACK) or probing):
            self._send("mission_clear_all", *self.target, mavlink.MAV_MISSION_TYPE_MISSION)
            note = "; MISSION_CLEAR_ALL sent, what the vehicle holds is not confirmed"
        raise _Finished(self._result(UploadStatus.CANCELLED,
                                     f"cancelled by the caller in phase {self.phase.value}{note}"))

    # ----- cleanup after a failure ----------------------------------------------------------
    def _start_cleanup(self, result: UploadResult) -> None:
        self._pending = result
        self.log.append(f"{self.clock() - self._t0:.3f} s: CLEANUP after {result.status.value}")
        self.phase = Phase.CLEANUP
        self._nudge_at = math.inf
        self._cleanup_rounds = 0
        draining = self._last_ack_t < self._last_item_t and self.clock() - self._last_item_t < self._drain_s()
        self._cleanup_budget_s = (self._drain_s() if draining else 0.0) + CLEANUP_TIMEOUTS * self.timeout_s
        self._budget_end = self.clock() + self._cleanup_budget_s
        if draining:
            self._cleanup_drain()
        else:
            self._cleanup_send("clear")

    def _drain_s(self) -> float:
        """How long after our last item a vehicle may still be receiving, s (:data:`DRAIN_MIN_S`, or
        2 x timeout_s if longer)."""
        return max(DRAIN_MIN_S, 2 * self.timeout_s)

    def _cleanup_drain(self) -> None:
        """The vehicle may still be receiving (no ACK since our last item, sent less than
        :meth:`_drain_s` ago): a clear now would not stick (MAVSDK installs what its receive got
        when the receive ends, 2.5 s after the last item it got, even after a clear). Answer its
        requests until it ends the receive (a MISSION_ACK) or that long passed since our last item, then clear."""
        if self._cleanup_step != "drain":
            self.log.append("cleanup: the vehicle may still be receiving; letting it end before clearing")
        self._cleanup_step = "drain"
        self._deadline = self._last_item_t + self._drain_s()

    def _cleanup_send(self, step: str) -> None:
        self._cleanup_step = step
        self._set_deadline(self._op_resend_s())
        if step == "clear":
            self._send("mission_clear_all", *self.target, mavlink.MAV_MISSION_TYPE_MISSION)
        else:
            self._send("mission_request_list", *self.target, mavlink.MAV_MISSION_TYPE_MISSION)

    def _cleanup_count(self, count: int) -> None:
        # End the download the REQUEST_LIST started (MAVSDK would otherwise hold its queue for seconds).
        self._send("mission_ack", *self.target, mavlink.MAV_MISSION_ACCEPTED, mavlink.MAV_MISSION_TYPE_MISSION)
        if count <= (1 if self.home_item else 0):
            self._finish_cleanup(VehicleMission.EMPTY, count, "the vehicle's mission was cleared "
                                 f"(read back: {'home only' if count else 'no items'})")
        if self._cleanup_rounds + 1 < CLEANUP_ROUNDS:  # e.g. MAVSDK ending a late receive keeps its prefix
            self._cleanup_rounds += 1
            self.log.append(f"cleanup: the vehicle still holds {count} items; clearing again")
            self._cleanup_send("clear")
            return
        self._finish_cleanup(VehicleMission.OTHER, count,
                             f"the cleanup failed: the vehicle still holds {count} items that are not this mission")

    def _finish_cleanup(self, holds: VehicleMission, count: int, note: str) -> None:
        pending = self._pending
        assert pending is not None
        now = self.clock()
        raise _Finished(replace(pending, message=f"{pending.message}; {note}", total_s=now - self._t0,
                                retries=self._total_retries, vehicle_holds=holds, vehicle_items=count))

    # ----- events --------------------------------------------------------------------------
    def _on_timeout(self) -> None:
        phase = self.phase
        if phase is Phase.HEARTBEAT:
            problem = signing_problem(self.link)
            self._fail(UploadStatus.SIGNING_REQUIRED if problem else UploadStatus.NO_HEARTBEAT,
                       f"no autopilot heartbeat within {self.heartbeat_timeout_s:g} s"
                       + (f": {problem}" if problem else ""))
        if phase is Phase.CLEANUP:  # bounded by the cleanup's budget (_step)
            if self._cleanup_step == "drain":
                self._cleanup_send("clear")  # the vehicle is quiet: its receive has ended
                return
            self._total_retries += 1
            self._cleanup_send(self._cleanup_step)
            return
        if phase in (Phase.ITEMS, Phase.ACK):
            # The vehicle drives the item transfer and re-requests on its own timeout; silence for
            # timeout_s means it gave up (MAVSDK does after 5 tries on one item) or the final ACK was lost.
            if phase is Phase.ACK:
                self._restart(f"no MISSION_ACK after the last of the {len(self.items)} items")
            else:
                self._restart(f"the vehicle stopped requesting items ({len(self._attempt_sent & self._needed)} of "
                              f"{len(self._needed)} sent in this attempt)")
            return
        if phase is Phase.READBACK_ITEMS:
            self._on_readback_timeout()
            return
        waited = self.clock() - self._op_start
        what = {Phase.CLEAR: "MISSION_ACK to MISSION_CLEAR_ALL", Phase.COUNT: "request after MISSION_COUNT",
                Phase.READBACK_COUNT: "MISSION_COUNT to MISSION_REQUEST_LIST"}[phase]
        if waited >= SIGNING_HINT_TIMEOUTS * self.timeout_s and signing_problem(self.link):
            self._fail(UploadStatus.TIMEOUT, f"no {what} within {waited:.1f} s")
        if waited >= (self.retries + 1) * self.timeout_s - 1e-9:
            why = f"no {what} after {self._attempts + 1} tries in {waited:.1f} s"
            if phase is Phase.READBACK_COUNT:
                self._readback_failed(why)
                return
            self._fail(UploadStatus.TIMEOUT, why)
        self._attempts += 1
        self._total_retries += 1
        self._copies = 2  # the link lost something
        self._set_deadline(self._op_resend_s())
        self._rtt_key = None
        if phase is Phase.CLEAR:
            self._send("mission_clear_all", *self.target, mavlink.MAV_MISSION_TYPE_MISSION)
        elif phase is Phase.COUNT:
            self._send_count()
        elif phase is Phase.READBACK_COUNT:
            self._send("mission_request_list", *self.target, mavlink.MAV_MISSION_TYPE_MISSION)

    def _on_readback_timeout(self) -> None:
        want = len(self._read)
        at = self._rb_cursor if self._rb_cursor is not None else want
        if self._rb_rewind is not None and self._rb_rewind < at:
            # A duplicate answer showed the server back at an earlier item (or was a late answer),
            # and a server that serves only in sequence (MAVSDK) ignores requests past its
            # cursor: walk it forward, asking for the item we want as well.
            self._rb_cursor, self._rb_rewind = self._rb_rewind, None
            self._attempts = 0
            self.log.append(f"read-back: the vehicle rewound to item {self._rb_cursor}; following it to {want}")
        if self._attempts >= self.retries:
            seq = self._rb_cursor if self._rb_cursor is not None else want
            self._restart_readback(f"no MISSION_ITEM_INT {seq} on read-back after {self.retries + 1} tries")
            return
        self._attempts += 1
        self._total_retries += 1
        if not self._rb_any_item and self._attempts % 2 == 0:
            self._rb_legacy = not self._rb_legacy  # no answer at all yet: try the other request
            self.log.append(f"read-back: no item yet; requesting with "
                            f"{'MISSION_REQUEST' if self._rb_legacy else 'MISSION_REQUEST_INT'}")
        self._set_deadline(self._rto(self._attempts))
        self._request_read_item(first_try=False)

    def _restart(self, why: str, nack: str | None = None) -> None:
        """The upload attempt failed (silence or a transient NACK): read back if every item of this
        attempt went out (the vehicle may hold our mission already), else send MISSION_COUNT again."""
        if nack is not None:
            self._last_nack = nack
        if self._restarts >= self.retries:
            tries = f"{self._restarts + 1} upload attempts"
            if self._beyond is not None:
                self._fail(UploadStatus.PROTOCOL_ERROR, f"vehicle kept requesting item {self._beyond} of a "
                           f"{len(self.items)}-item mission ({tries})")
            if self._last_nack is not None and nack is not None:
                self._fail(UploadStatus.ERROR_ACK, f"vehicle rejected the mission: {nack} ({tries})", nack)
            self._fail(UploadStatus.TIMEOUT, f"no verified upload after {tries}: {why}")
        self._restarts += 1
        self._total_retries += 1
        self._copies = 2  # the link loses messages: send each item twice from now on
        if self._needed <= self._attempt_sent:
            self.log.append(f"{why}: reading the vehicle's mission back before uploading again")
            self._start_readback(_Readback.PROBE)
        else:
            self.log.append(f"{why}: uploading again from MISSION_COUNT")
            self._start_count()

    def _from_target(self, msg: Any) -> bool:
        if msg.get_srcSystem() != self.target[0] or msg.get_srcComponent() != self.target[1]:
            return False
        to = getattr(msg, "target_system", 0)
        if to not in (0, GCS_SYSTEM_ID):
            return False
        return getattr(msg, "mission_type", 0) == mavlink.MAV_MISSION_TYPE_MISSION

    def _on_message(self, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            is_autopilot = msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID and msg.type != mavlink.MAV_TYPE_GCS
            if not is_autopilot:
                return
            sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
            if self.phase is Phase.HEARTBEAT:
                if self.target[0] in (0, sysid) and self.target[1] in (0, compid):
                    self.target = (sysid, compid)
                    self._autopilot = msg.autopilot
                    self._on_target_found()
            elif (sysid, compid) == self.target:
                self._autopilot = msg.autopilot
            return
        if self.phase is Phase.HEARTBEAT or not self._from_target(msg):
            return
        if kind in _PROTOCOL_KINDS:
            self._heard = True
            self._observe("received", msg)
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            self._on_request(msg)
        elif kind == "MISSION_ACK":
            self._on_ack(msg)
        elif kind == "MISSION_COUNT":
            self._on_count(msg)
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            self._on_item(msg)

    def _on_target_found(self) -> None:
        if self.verify_only:
            self._t_upload = self._t_accepted = self.clock()
            self._start_readback(_Readback.VERIFY)
        elif self.clear_first and self.partial_from is None or not self.items:
            self._start_clear()
        else:
            self._start_upload()

    def _on_request(self, msg: Any) -> None:
        seq = msg.seq
        if self.phase is Phase.CLEANUP:
            if seq < len(self.items):
                for _ in range(self._copies):
                    self._send_item(seq)
            self._cleanup_drain()
            return
        if self.phase in (Phase.READBACK_COUNT, Phase.READBACK_ITEMS) and self._rb_purpose is _Readback.PROBE \
                and seq < len(self.items):
            self.log.append(f"the vehicle is still receiving (requested item {seq}): probe read-back abandoned")
            self._send("mission_ack", *self.target, mavlink.MAV_MISSION_OPERATION_CANCELLED,
                       mavlink.MAV_MISSION_TYPE_MISSION)
            self.phase = Phase.ITEMS
        elif self.phase not in (Phase.COUNT, Phase.ITEMS, Phase.ACK):
            self.log.append(f"ignored {msg.get_type()} {seq} in phase {self.phase.value}")
            return
        if seq >= len(self.items):
            self._beyond = seq  # e.g. a late request of an earlier, longer upload; the silence timeout acts
            self.log.append(f"ignored a request for item {seq} of our {len(self.items)}-item mission")
            return
        self._beyond = None
        if self.phase is Phase.COUNT:
            self._enter(Phase.ITEMS, self.timeout_s)
        self._rtt_answer("MISSION_REQUEST", seq)
        if seq in self._answered:
            self._copies = 2  # the vehicle asked again: something was lost
        self._answered.add(seq)
        first_time = seq not in self._attempt_sent
        self._attempts = 0  # the vehicle is alive and asking
        self._set_deadline(self.timeout_s)
        for _ in range(self._copies):
            self._send_item(seq)
        if first_time and seq + 1 < len(self.items):
            self._rtt_start("MISSION_REQUEST", seq + 1)
        self._nudge_base, self._nudges = seq, 0
        self._nudge_at = self.clock() + self._rto() if self._nudging() else math.inf
        self.phase = Phase.ACK if self._needed <= self._attempt_sent else Phase.ITEMS

    def _send_item(self, seq: int) -> None:
        it = self.items[seq]
        self._send("mission_item_int", *self.target, seq, it.frame, it.command, it.current, it.autocontinue,
                   it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z, mavlink.MAV_MISSION_TYPE_MISSION)
        self._sent.add(seq)
        self._attempt_sent.add(seq)
        self._last_item_t = self.clock()

    def _on_nudge(self) -> None:
        """The vehicle's next request is overdue (lost, most likely): send the last answered item and
        the next ones unasked, in sequence; a vehicle takes the one it expects and ignores the others."""
        if self.phase not in (Phase.ITEMS, Phase.ACK) or self._nudges >= NUDGE_MAX:
            self._nudge_at = math.inf
            return
        self._nudges += 1
        last = min(self._nudge_base + self._nudges, self._last_seq)
        for seq in range(self._nudge_base, last + 1):
            self._send_item(seq)
        self._rtt_key = None
        self._nudge_at = self.clock() + self._rto(self._nudges) if self._nudges < NUDGE_MAX else math.inf
        if self._needed <= self._attempt_sent:
            self.phase = Phase.ACK

    def _on_ack(self, msg: Any) -> None:
        result = msg.type
        if self.phase in (Phase.COUNT, Phase.ITEMS, Phase.ACK, Phase.CLEANUP):
            self._last_ack_t = self.clock()  # the vehicle's receive, if any, has ended (or never began)
        name = _MISSION_RESULT_NAMES.get(result, f"MAV_MISSION_RESULT {result}")
        if self.phase is Phase.CLEAR:
            self._rtt_answer("MISSION_ACK", -1)
            if result == mavlink.MAV_MISSION_ACCEPTED:
                self._start_upload()
            elif result in _FINAL_RESULTS:
                self._fail(UploadStatus.ERROR_ACK, f"vehicle refused MISSION_CLEAR_ALL: {name}", name)
            else:  # e.g. ArduPilot's MAV_MISSION_ERROR to a late item of an earlier upload
                self.log.append(f"ignored MISSION_ACK {name} while clearing")
        elif self.phase in (Phase.COUNT, Phase.ITEMS, Phase.ACK):
            if result == mavlink.MAV_MISSION_ACCEPTED:
                if self.phase is not Phase.ACK:
                    # Not every item of this attempt went out: a late ACK (of the clear, or of an
                    # earlier attempt). If the vehicle is really done it goes silent, and the probe
                    # read-back then finds our mission.
                    self.log.append(f"ignored a MISSION_ACK(ACCEPTED) with {len(self._attempt_sent & self._needed)} "
                                    f"of {len(self._needed)} items sent in this attempt")
                    return
                self._t_accepted = self.clock()
                self._start_readback(_Readback.VERIFY)
            elif result == mavlink.MAV_MISSION_INVALID_SEQUENCE:
                # Out-of-sequence is recoverable (mission protocol); ArduPilot answers a duplicate or
                # nudged item with it.
                self.log.append("ignored MAV_MISSION_INVALID_SEQUENCE during the upload")
            elif result in _FINAL_RESULTS:
                self._fail(UploadStatus.ERROR_ACK, f"vehicle rejected the mission: {name}", name)
            else:  # MAV_MISSION_ERROR, OPERATION_CANCELLED (the vehicle gave up), ...: try again
                self._restart(f"vehicle answered {name}", nack=name)
        elif self.phase in (Phase.READBACK_COUNT, Phase.READBACK_ITEMS):
            if result == mavlink.MAV_MISSION_ACCEPTED:
                return
            if result == mavlink.MAV_MISSION_UNSUPPORTED and not self._rb_legacy:
                self.log.append("read-back: MISSION_REQUEST_INT unsupported; requesting with MISSION_REQUEST")
                self._rb_legacy = True
                if self.phase is Phase.READBACK_ITEMS:
                    self._request_read_item(first_try=False)
                return
            # Maybe a late answer to the upload (ArduPilot NACKs an item that arrives after it
            # finished); it ends the read-back only if the read-back then fails.
            self._rb_nack = name
            self.log.append(f"read-back: vehicle answered {name}")
        elif self.phase is Phase.CLEANUP and self._cleanup_step in ("drain", "clear"):
            # drain: the vehicle ended its receive (ACCEPTED or not); clear: the clear's answer
            self._cleanup_send("clear" if self._cleanup_step == "drain" else "count")

    def _on_count(self, msg: Any) -> None:
        count = msg.count
        if self.phase is Phase.CLEANUP:
            if self._cleanup_step == "count":
                self._cleanup_count(count)
            return
        if self.phase is Phase.READBACK_COUNT:
            self._rtt_answer("MISSION_COUNT", -1)
            self._read_count = count
            expected = {0, 1} if not self.items and self.home_item else {len(self.items)}
            if count not in expected:
                # Not our mission: say so without reading it (and end the vehicle's download).
                self._send("mission_ack", *self.target, mavlink.MAV_MISSION_ACCEPTED, mavlink.MAV_MISSION_TYPE_MISSION)
                if self._rb_purpose is _Readback.PROBE:
                    self.log.append(f"probe read-back: the vehicle holds {count} items, not ours: uploading again")
                    self._start_count()
                    return
                self._fail(UploadStatus.READBACK_MISMATCH, f"read-back differs: vehicle holds {count} items, "
                           f"we sent {len(self.items)}", holds=VehicleMission.OTHER, vehicle_items=count)
            if count == 0 or not self.items:
                self._send("mission_ack", *self.target, mavlink.MAV_MISSION_ACCEPTED, mavlink.MAV_MISSION_TYPE_MISSION)
                self._complete_readback()
                return
            self._enter(Phase.READBACK_ITEMS, self._rto())
            self._request_read_item()
        elif self.phase is Phase.READBACK_ITEMS and count != self._read_count:
            self._restart_readback(f"the vehicle reported {count} items after {self._read_count}")

    def _on_item(self, msg: Any) -> None:
        if self.phase is not Phase.READBACK_ITEMS:
            return
        seq, want = msg.seq, len(self._read)
        if self._rb_cursor is not None and seq == self._rb_cursor:
            self._rb_cursor = seq + 1 if seq + 1 < want else None
            self._attempts = 0
            self._set_deadline(self._rto())
            self._request_read_item(first_try=False)
            return
        if seq != want:
            if seq < want and seq in self._rb_asked:
                self._late_s = max(self._late_s, self.clock() - self._rb_asked[seq])
            at = self._rb_cursor if self._rb_cursor is not None else want
            if seq < at - 1:
                self._rb_rewind = seq + 1  # a server that rewinds to a late duplicate request is now here
            return  # a late duplicate; the timeout re-requests what we still need
        self._rtt_answer("MISSION_ITEM", seq)
        self._rb_any_item = True
        self._rb_rewind = self._rb_cursor = None
        if msg.get_type() == "MISSION_ITEM":
            self._rb_float = True
        self._read.append(item_from_msg(msg))
        if len(self._read) == self._read_count:
            self._send("mission_ack", *self.target, mavlink.MAV_MISSION_ACCEPTED, mavlink.MAV_MISSION_TYPE_MISSION)
            self._complete_readback()
            return
        self._attempts = 0
        self._set_deadline(self._rto())
        self._request_read_item()

    def _complete_readback(self) -> None:
        problem = compare_items(self.items, self._read, self.home_item, float_xy=self._rb_float) \
            if self.items else None
        if self._rb_purpose is _Readback.PROBE:
            if problem:
                self.log.append(f"probe read-back: {problem}: uploading again")
                self._start_count()
                return
            self._succeed(" (read back after the vehicle went silent)")
        if problem:
            self._fail(UploadStatus.READBACK_MISMATCH, f"read-back differs: {problem}",
                       holds=VehicleMission.OTHER, vehicle_items=len(self._read))
        self._succeed()
