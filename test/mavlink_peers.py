"""MAVLink peers for the tests, all on 127.0.0.1.

- :class:`MavsdkAutopilot`: MAVSDK's MissionRawServer (C++, via mavsdk 4.x) in a subprocess
  (``test/mavsdk_autopilot.py``) - the real, independent implementation of the vehicle side.
- :class:`ArduPilotStyleResponder`: a small pymavlink vehicle that behaves like ArduPilot where
  it differs from MAVSDK: asks with the legacy MISSION_REQUEST, keeps its own home as item 0,
  reports GLOBAL_RELATIVE_ALT for _INT frames, truncates hold times to whole seconds, drops the
  params it does not store; scripted faults: NACK, duplicate / out-of-order requests, a corrupted
  read-back.
  On request it is also ready to fly as far as a ground station sees before take-off: it reports
  parameters (the waypoint limits), a position, a 3D fix and passing pre-arm checks, and answers
  COMMAND_LONGs with scripted results.
- :class:`LossyUdpRelay`: forwards UDP both ways, dropping, delaying (reordering) and duplicating a
  seeded fraction of the datagrams.
"""
from __future__ import annotations

import collections
import heapq
import json
import math
import os
import random
import select
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from uav_cell_planner.mavlink.mission import MissionItem  # noqa: E402

HERE = Path(__file__).resolve().parent


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    """A port on 127.0.0.1 that is free right now (UDP by default)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def item_from_dict(d: dict) -> MissionItem:
    """A MissionItem from the JSON the MAVSDK peer prints."""
    return MissionItem(**{k: d[k] for k in ("seq", "frame", "command", "current", "autocontinue", "param1",
                                            "param2", "param3", "param4", "x", "y", "z", "mission_type")})


def same_items(a, b) -> bool:
    """Field-by-field equality of two item lists, NaN equal to NaN."""
    if len(a) != len(b):
        return False
    for p, q in zip(a, b):
        for k, v in p.to_dict().items():
            w = q.to_dict()[k]
            if not (v == w or (isinstance(v, float) and math.isnan(v) and math.isnan(w))):
                return False
    return True


class MavsdkAutopilot:
    """MAVSDK autopilot subprocess listening on ``proto`` (``udp`` or ``tcp``) at 127.0.0.1:port, or
    with ``proto="udpout"`` sending to 127.0.0.1:port (where we listen).

    :attr url: what our uploader connects to (``udpout:...`` / ``tcp:...``; for ``udpout`` the
        MAVSDK-style ``udp://127.0.0.1:port``, which listens).
    """

    def __init__(self, proto: str = "udp", port: int | None = None) -> None:
        self.port = port or free_port(socket.SOCK_STREAM if proto == "tcp" else socket.SOCK_DGRAM)
        if proto == "udpout":
            listen, self.url = f"udpout://127.0.0.1:{self.port}", f"udp://127.0.0.1:{self.port}"
        else:
            listen = f"{'udpin' if proto == 'udp' else 'tcpin'}://127.0.0.1:{self.port}"
            self.url = f"{'udpout' if proto == 'udp' else 'tcp'}:127.0.0.1:{self.port}"
        self.events: list[dict] = []
        self._cv = threading.Condition()
        self.proc = subprocess.Popen([sys.executable, str(HERE / "mavsdk_autopilot.py"), "--url", listen],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                     text=True, start_new_session=True)
        threading.Thread(target=self._read, daemon=True).start()
        if not self.wait_for(lambda e: e["event"] == "ready", 10.0):
            self.stop()
            raise RuntimeError(f"MAVSDK autopilot did not start: {self.events}")

    def _read(self) -> None:
        for line in self.proc.stdout:
            with self._cv:
                self.events.append(json.loads(line))
                self._cv.notify_all()

    def wait_for(self, pred, timeout_s: float, after: int = 0) -> dict | None:
        """The first event from index ``after`` on satisfying ``pred``, waiting up to ``timeout_s``."""
        end = time.monotonic() + timeout_s
        with self._cv:
            while True:
                for e in self.events[after:]:
                    if pred(e):
                        return e
                left = end - time.monotonic()
                if left <= 0:
                    return None
                self._cv.wait(left)

    def missions(self) -> list[dict]:
        with self._cv:
            return [e for e in self.events if e["event"] == "mission"]

    def mark(self) -> int:
        with self._cv:
            return len(self.events)

    def received_after(self, mark: int, timeout_s: float = 3.0) -> list[MissionItem] | None:
        """Items of the last successful upload MAVSDK reported after event index ``mark``."""
        self.wait_for(lambda e: e["event"] == "mission" and e["result"] == "SUCCESS", timeout_s, after=mark)
        with self._cv:
            ok = [e for e in self.events[mark:] if e["event"] == "mission" and e["result"] == "SUCCESS"]
        return [item_from_dict(d) for d in ok[-1]["items"]] if ok else None

    def holds(self) -> list[MissionItem]:
        """What MAVSDK's server holds now, from its events: MISSION_CLEAR_ALL empties it, and every
        finished upload sets it to the items received, *whatever its result* (a timed-out upload
        leaves its prefix: ``_current_mission = items`` in ``mission_raw_server_impl.cpp``)."""
        with self._cv:
            state: list[dict] = []
            for e in self.events:
                if e["event"] == "clear_all" and e["mission_type"] in (0, 255):
                    state = []
                elif e["event"] == "mission":
                    state = e["items"]
        return [item_from_dict(d) for d in state]

    def stop(self) -> None:
        if self.proc.poll() is None:
            try:
                self.proc.stdin.close()
                self.proc.wait(5)
            except (subprocess.TimeoutExpired, OSError):
                os.killpg(self.proc.pid, 9)
                self.proc.wait(5)


class LossyUdpRelay:
    """UDP relay 127.0.0.1:``port`` <-> 127.0.0.1:``target_port`` that drops, delays and duplicates datagrams.

    Each direction has its own seeded RNG; per datagram: dropped with probability ``drop``, else
    held back ``uniform(0, max_delay_s)`` s with probability ``delay`` (so later ones overtake it:
    reordering), and sent twice with probability ``duplicate``.

    :param target_port: the vehicle's UDP port on 127.0.0.1.
    :param drop: fraction of the datagrams dropped, each way, in [0, 1].
    :param seed: seed of the decisions.
    :param delay: fraction of the datagrams delayed, in [0, 1].
    :param max_delay_s: longest delay, s.
    :param duplicate: fraction of the datagrams sent twice, in [0, 1].
    :param hook: scripted faults: ``hook(direction, msgid, n)`` for each datagram (``"up"`` = to the
        vehicle, MAVLink message id, its 1-based number among that id's datagrams that way) returns
        None (go on with the random faults), ``math.inf`` (drop it) or a delay, s.
    """

    def __init__(self, target_port: int, drop: float = 0.2, seed: int = 0, delay: float = 0.0,
                 max_delay_s: float = 0.3, duplicate: float = 0.0, hook=None) -> None:
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind(("127.0.0.1", 0))
        self.port = self.front.getsockname()[1]
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back.bind(("127.0.0.1", 0))
        self.target = ("127.0.0.1", target_port)
        self.drop, self.delay, self.max_delay_s, self.duplicate = drop, delay, max_delay_s, duplicate
        self._rng_up, self._rng_down = random.Random(seed), random.Random(seed + 1_000_003)
        self.client: tuple[str, int] | None = None
        self.counts = {"up": 0, "up_dropped": 0, "down": 0, "down_dropped": 0, "delayed": 0, "duplicated": 0}
        self._held: list[tuple[float, int, socket.socket, bytes, tuple[str, int]]] = []  # heap by release time
        self.hook = hook
        self._seen: collections.Counter[tuple[str, int]] = collections.Counter()
        self._blackout_until = 0.0
        self._n = 0
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"udpout:127.0.0.1:{self.port}"

    def blackout(self, seconds: float) -> None:
        """Drop everything, both ways, for the next ``seconds`` s."""
        self._blackout_until = time.monotonic() + seconds

    def _forward(self, rng: random.Random, out: socket.socket, data: bytes, dest: tuple[str, int], key: str) -> None:
        self.counts[key] += 1
        if time.monotonic() < self._blackout_until:
            self.counts[key + "_dropped"] += 1
            return
        if self.hook is not None:
            msgid = msg_id(data)
            self._seen[(key, msgid)] += 1
            scripted = self.hook(key, msgid, self._seen[(key, msgid)])
            if scripted is not None:
                if scripted == math.inf:
                    self.counts[key + "_dropped"] += 1
                else:
                    self._n += 1
                    heapq.heappush(self._held, (time.monotonic() + scripted, self._n, out, data, dest))
                return
        if rng.random() < self.drop:
            self.counts[key + "_dropped"] += 1
            return
        copies = 2 if rng.random() < self.duplicate else 1
        self.counts["duplicated"] += copies - 1
        for _ in range(copies):
            if rng.random() < self.delay:
                self.counts["delayed"] += 1
                self._n += 1
                heapq.heappush(self._held, (time.monotonic() + rng.uniform(0, self.max_delay_s), self._n, out, data,
                                            dest))
            else:
                out.sendto(data, dest)

    def _run(self) -> None:
        while not self._stop:
            now = time.monotonic()
            while self._held and self._held[0][0] <= now:
                _, _, out, data, dest = heapq.heappop(self._held)
                out.sendto(data, dest)
            wait = min(0.05, max(0.0, self._held[0][0] - now)) if self._held else 0.05
            ready, _, _ = select.select([self.front, self.back], [], [], wait)
            for sock in ready:
                try:
                    data, addr = sock.recvfrom(65536)
                except OSError:  # e.g. ICMP port unreachable from the other side
                    continue
                if sock is self.front:
                    self.client = addr
                    self._forward(self._rng_up, self.back, data, self.target, "up")
                elif self.client is not None:
                    self._forward(self._rng_down, self.front, data, self.client, "down")

    def close(self) -> None:
        self._stop = True
        self._thread.join(2)
        self.front.close()
        self.back.close()


def msg_id(datagram: bytes) -> int:
    """MAVLink message id of the (first) message in a datagram, -1 if it is not MAVLink."""
    if len(datagram) >= 10 and datagram[0] == 0xFD:
        return datagram[7] | datagram[8] << 8 | datagram[9] << 16
    if len(datagram) >= 6 and datagram[0] == 0xFE:
        return datagram[5]
    return -1


def zigzag_mission(n_items: int = 101):
    """A mission of exactly ``n_items`` (odd, >= 5) items: home + W waypoints + speed changes, a zig-zag
    whose every leg but the last changes speed (``BuiltMission``)."""
    import numpy as np

    from uav_cell_planner.core import Trajectory
    from uav_cell_planner.mavlink.geodesy import DEFAULT_ORIGIN
    from uav_cell_planner.mavlink.mission import build_mission

    if n_items < 5 or n_items % 2 == 0:
        raise ValueError(f"zigzag_mission needs an odd n_items >= 5, got {n_items}")
    w = (n_items + 1) // 2  # 1 + W + (W - 2) = 2 W - 1
    k = np.arange(w)
    xy = np.column_stack([20.0 * k, 15.0 * (k % 2)])
    dt = np.where(k[1:] % 2, 2.0, 3.0)
    dt[-1] = dt[-2]  # the last leg keeps the speed of the one before (same length, same time)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    built = build_mission(Trajectory(t, xy, np.zeros_like(xy)), DEFAULT_ORIGIN, 60.0, tolerance_m=0.0)
    assert len(built.items) == n_items, len(built.items)
    return built


class ArduPilotStyleResponder:
    """A pymavlink vehicle (sysid 1, compid 1) on udpin 127.0.0.1:port that answers like ArduPilot.

    :param nack: MAV_MISSION_RESULT to answer MISSION_COUNT with instead of requesting items.
    :param nack_at_seq: answer that item with ``nack_result`` instead of continuing.
    :param duplicate: request every item twice.
    :param shuffle: request the items in a seeded random order (then ACK when all arrived).
    :param corrupt_seq: on read-back, report this item with its latitude off by 1e-7 degree.
    :param home: (lat_e7, lon_e7, alt_m) the vehicle reports as item 0.
    :param mute: send heartbeats but ignore every mission message.
    :param stall_at_seq: after receiving this item, stop requesting (a vehicle gone quiet mid-transfer).
    :param stall_uploads: the uploads (1 = the first MISSION_COUNT) that stall; None: all.
    :param store_in_place: write each item into the stored mission as it arrives, after truncating it
        to the count (what ArduPilot does), so a failed upload leaves a mix of old and new items.
    :param initial: the mission the vehicle holds at start (as stored).
    :param drop_final_acks: how many completed uploads get no MISSION_ACK (a lost final ACK).
    :param late_clear_ack_at_item: the first MISSION_CLEAR_ALL is acknowledged only once this item of
        the upload arrived (a delayed ACK; the re-sent clear is acknowledged at once).
    :param readback: ``int`` (MISSION_ITEM_INT), ``float`` (float MISSION_ITEM to any request) or
        ``legacy_only`` (MISSION_REQUEST_INT is NACKed MAV_MISSION_UNSUPPORTED, MISSION_REQUEST gets
        a float MISSION_ITEM).
    :param nack_phase: error ACK (MAV_MISSION_RESULT) instead of the answer, by phase: ``clear``,
        ``request_list``, ``readback_item`` (every time) or ``count_once`` (the first MISSION_COUNT only).
    :param signing_key: sign everything it sends with this 32-byte key and ignore unsigned messages.
    :param readback_stall_at: the first read-back stops answering at this item until the next
        MISSION_REQUEST_LIST (a download server that gave up, as MAVSDK's does after 5 sends of one item).
    :param heartbeat_hz: heartbeat rate (ArduPilot's is 1 Hz; faster makes tests wait less for it).
    :param params: parameters it reports (PARAM_REQUEST_READ -> PARAM_VALUE), e.g. ArduCopter's
        WPNAV_* limits; None: it answers no parameter request.
    :param position: (lat_e7, lon_e7, relative_alt_mm): with every heartbeat it also reports this
        position (GLOBAL_POSITION_INT, vehicle time from its start), a 3D fix (GPS_RAW_INT) and
        passing pre-arm checks (SYS_STATUS): a vehicle ready to fly; None: no telemetry.
    :param command_results: MAV_RESULT it answers COMMAND_LONG with, by command (COMMAND_ACK);
        commands not in it get no answer. Every COMMAND_LONG received is in :attr:`commands`.
    :param param_delay_s: each PARAM_VALUE answers its request this much later, s (a slow link or vehicle).
    :param acks_together: COMMAND_ACKs are held until this many COMMAND_LONGs wait for one, then sent
        back to back (two callers' ACKs arriving together).
    """

    def __init__(self, nack: int | None = None, nack_at_seq: int | None = None,
                 nack_result: int = mavlink.MAV_MISSION_ERROR, duplicate: bool = False, shuffle: bool = False,
                 corrupt_seq: int | None = None, home: tuple[int, int, float] = (-353630000, 1491650000, 600.0),
                 request_timeout_s: float = 0.25, mute: bool = False, stall_at_seq: int | None = None,
                 stall_uploads: set[int] | None = None, store_in_place: bool = False,
                 initial: list[MissionItem] | None = None, drop_final_acks: int = 0,
                 late_clear_ack_at_item: int | None = None, readback: str = "int",
                 nack_phase: dict[str, int] | None = None, signing_key: bytes | None = None,
                 readback_stall_at: int | None = None, heartbeat_hz: float = 1.0,
                 params: dict[str, float] | None = None, position: tuple[int, int, int] | None = None,
                 command_results: dict[int, int] | None = None, acks_together: int = 1,
                 param_delay_s: float = 0.0) -> None:
        self.port = free_port()
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{self.port}", source_system=1, source_component=1,
                                               dialect="common")
        if signing_key is not None:
            self.conn.setup_signing(signing_key, sign_outgoing=True, allow_unsigned_callback=None)
        self.url = f"udpout:127.0.0.1:{self.port}"
        self.nack, self.nack_at_seq, self.nack_result = nack, nack_at_seq, nack_result
        self.duplicate, self.shuffle, self.corrupt_seq, self.home = duplicate, shuffle, corrupt_seq, home
        self.request_timeout_s = request_timeout_s
        self.mute = mute
        self.stall_at_seq, self.stall_uploads = stall_at_seq, stall_uploads
        self.store_in_place = store_in_place
        self.drop_final_acks = drop_final_acks
        self.late_clear_ack_at_item = late_clear_ack_at_item
        if readback not in ("int", "float", "legacy_only"):
            raise ValueError(f"readback must be int, float or legacy_only, got {readback!r}")
        self.readback = readback
        self.nack_phase = dict(nack_phase or {})
        self.readback_stall_at = readback_stall_at
        self.heartbeat_period_s = 1.0 / heartbeat_hz
        self.params = dict(params or {}) if params is not None else None
        self.position = position
        self.command_results = dict(command_results or {})
        self.acks_together = acks_together
        self.param_delay_s = param_delay_s
        self._param_answers: list[tuple[float, str]] = []  # (due monotonic s, name) of delayed PARAM_VALUEs
        self._held_acks: list[int] = []  # commands whose ACK is held (acks_together)
        self.commands: list[tuple[int, tuple[float, ...]]] = []  # (command, params) of every COMMAND_LONG
        self.param_requests: list[str] = []                      # names of every PARAM_REQUEST_READ
        self._started = time.monotonic()
        self.heard: list[tuple[float, str]] = []  # (time.monotonic(), type) of every message received
        self.request_lists = 0                  # MISSION_REQUEST_LISTs received (read-backs started)
        self.acks_received: list[int] = []       # MISSION_ACK types the GCS sent us
        self.stored: list[MissionItem] = list(initial or [])  # what it holds, as ArduPilot would store it
        self.received: list[MissionItem] = []   # what arrived on the last complete upload, untouched
        self.requests_sent: list[int] = []
        self.counts_received = 0                # MISSION_COUNTs (uploads started)
        self.partial_lists = 0                  # MISSION_WRITE_PARTIAL_LISTs (partial uploads started)
        self._partial_start = 0
        self._expect: set[int] = set()
        self.uploads_completed = 0
        self._clears = 0
        self._late_clear_ack_pending = False
        self._rng = random.Random(7)
        self._incoming: dict[int, MissionItem] | None = None
        self._order: list[int] = []
        self._count = 0
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _send_request(self) -> None:
        pending = [s for s in self._order if s not in self._incoming]
        if not pending:
            return
        seq = pending[0]
        for _ in range(2 if self.duplicate else 1):
            self.conn.mav.mission_request_send(255, 190, seq, 0)
            self.requests_sent.append(seq)
        self._request_deadline = time.monotonic() + self.request_timeout_s

    def _ack(self, result: int) -> None:
        self.conn.mav.mission_ack_send(255, 190, result, 0, 0)

    def _run(self) -> None:
        next_hb = 0.0
        self._request_deadline = math.inf
        while not self._stop:
            now = time.monotonic()
            if now >= next_hb:
                self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0,
                                             mavlink.MAV_STATE_STANDBY)
                next_hb = now + self.heartbeat_period_s
                if self.position is not None:
                    self._send_telemetry(now)
            if self._incoming is not None and now >= self._request_deadline:
                self._send_request()
            while self._param_answers and self._param_answers[0][0] <= now:
                self._send_param(self._param_answers.pop(0)[1])
            msg = self.conn.recv_match(blocking=True, timeout=0.02)
            if msg is not None and msg.get_type() != "BAD_DATA":
                self.heard.append((time.monotonic(), msg.get_type()))
            if msg is None or self.mute or msg.get_type() == "BAD_DATA":
                continue
            self._handle(msg)

    def _send_telemetry(self, now: float) -> None:
        """A ready vehicle at rest: position, 3D fix, pre-arm checks passing."""
        lat, lon, rel_mm = self.position
        boot_ms = int((now - self._started) * 1000)
        self.conn.mav.global_position_int_send(boot_ms, lat, lon, rel_mm, rel_mm, 0, 0, 0, 0)
        self.conn.mav.gps_raw_int_send(boot_ms * 1000, 3, lat, lon, rel_mm, 100, 100, 0, 0, 10)
        prearm = mavlink.MAV_SYS_STATUS_PREARM_CHECK
        self.conn.mav.sys_status_send(prearm, prearm, prearm, 0, 12000, 0, 100, 0, 0, 0, 0, 0, 0)

    def _handle(self, msg) -> None:  # noqa: C901 - one branch per message kind
        kind = msg.get_type()
        if kind == "PARAM_REQUEST_READ":
            name = msg.param_id
            self.param_requests.append(name)
            if self.params is not None and name in self.params:
                if self.param_delay_s > 0:
                    self._param_answers.append((time.monotonic() + self.param_delay_s, name))
                else:
                    self._send_param(name)
            return
        if kind == "COMMAND_LONG":
            self.commands.append((msg.command, (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5,
                                                msg.param6, msg.param7)))
            if msg.command in self.command_results:
                self._held_acks.append(msg.command)
                if len(self._held_acks) >= self.acks_together:
                    held, self._held_acks = self._held_acks, []
                    for command in held:
                        self.conn.mav.command_ack_send(command, self.command_results[command])
            return
        if kind == "MISSION_ACK":
            self.acks_received.append(msg.type)
        elif kind == "MISSION_CLEAR_ALL":
            self._clears += 1
            if "clear" in self.nack_phase:
                self._ack(self.nack_phase["clear"])
                return
            self.stored = []
            if self._clears == 1 and self.late_clear_ack_at_item is not None:
                self._late_clear_ack_pending = True
                return
            self._ack(mavlink.MAV_MISSION_ACCEPTED)
        elif kind == "MISSION_COUNT":
            self.counts_received += 1
            if self.nack is not None:
                self._ack(self.nack)
                return
            if self.counts_received == 1 and "count_once" in self.nack_phase:
                self._ack(self.nack_phase["count_once"])
                return
            self._count = msg.count
            self._incoming = {}
            self._partial_start = 0
            self._order = list(range(msg.count))
            self._expect = set(self._order)
            if self.store_in_place:
                self.stored = self.stored[:msg.count]
            if self.shuffle:
                self._rng.shuffle(self._order)
            self._send_request()
        elif kind == "MISSION_WRITE_PARTIAL_LIST":  # ArduPilot: replace items start..end in place
            if not 0 <= msg.start_index <= msg.end_index < len(self.stored):
                self._ack(mavlink.MAV_MISSION_ERROR)
                return
            self.partial_lists += 1
            self._count = msg.end_index + 1
            self._incoming = {}
            self._partial_start = msg.start_index
            self._order = list(range(msg.start_index, msg.end_index + 1))
            self._expect = set(self._order)
            self._send_request()
        elif kind == "MISSION_ITEM_INT" and self._incoming is not None:
            if msg.seq in self._incoming or msg.seq >= self._count:
                return  # a duplicate answer to a duplicate request
            if msg.seq == self.nack_at_seq:
                self._incoming = None
                self._ack(self.nack_result)
                return
            item = MissionItem(seq=msg.seq, frame=msg.frame, command=msg.command, current=msg.current,
                               autocontinue=msg.autocontinue, param1=msg.param1, param2=msg.param2,
                               param3=msg.param3, param4=msg.param4, x=msg.x, y=msg.y, z=msg.z)
            self._incoming[msg.seq] = item
            if self.store_in_place:
                stored = self._as_stored(item)
                if msg.seq < len(self.stored):
                    self.stored[msg.seq] = stored
                elif msg.seq == len(self.stored):
                    self.stored.append(stored)
            if self._late_clear_ack_pending and msg.seq == self.late_clear_ack_at_item:
                self._late_clear_ack_pending = False
                self._ack(mavlink.MAV_MISSION_ACCEPTED)  # the first clear's ACK, late
            if msg.seq == self.stall_at_seq and (self.stall_uploads is None
                                                 or self.counts_received in self.stall_uploads):
                self._request_deadline = math.inf
                self._order = []
                return
            if self._expect <= self._incoming.keys():
                start = self._partial_start
                new = [self._incoming[s] for s in range(start, self._count)]
                self.received = (self.received[:start] + new + self.received[self._count:]) if start else new
                self.stored = (self.stored[:start] + [self._as_stored(it) for it in new] + self.stored[self._count:]
                               ) if start else [self._as_stored(it) for it in new]
                self._incoming = None
                self.uploads_completed += 1
                if self.uploads_completed <= self.drop_final_acks:
                    return  # the final ACK is lost
                self._ack(mavlink.MAV_MISSION_ACCEPTED)
            else:
                self._send_request()
        elif kind == "MISSION_REQUEST_LIST":
            if "request_list" in self.nack_phase:
                self._ack(self.nack_phase["request_list"])
                return
            self.request_lists += 1
            self.conn.mav.mission_count_send(255, 190, len(self.stored), 0, 0)
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST") and msg.seq < len(self.stored):
            if "readback_item" in self.nack_phase:
                self._ack(self.nack_phase["readback_item"])
                return
            if self.request_lists == 1 and self.readback_stall_at is not None and msg.seq >= self.readback_stall_at:
                return  # this download gave up
            if self.readback == "legacy_only" and kind == "MISSION_REQUEST_INT":
                self._ack(mavlink.MAV_MISSION_UNSUPPORTED)
                return
            it = self.stored[msg.seq]
            x = it.x + (1 if msg.seq == self.corrupt_seq else 0)
            if self.readback == "int":
                self.conn.mav.mission_item_int_send(255, 190, it.seq, it.frame, it.command, it.current,
                                                    it.autocontinue, it.param1, it.param2, it.param3, it.param4,
                                                    x, it.y, it.z, 0)
            else:  # float MISSION_ITEM: degrees in float32 for the global frames
                scale = 1e-7 if it.frame in (0, 3, 5, 6, 10, 11) else 1.0
                self.conn.mav.mission_item_send(255, 190, it.seq, it.frame, it.command, it.current,
                                                it.autocontinue, it.param1, it.param2, it.param3, it.param4,
                                                x * scale, it.y * scale, it.z, 0)

    def _send_param(self, name: str) -> None:
        self.conn.mav.param_value_send(name.encode(), float(self.params[name]), mavlink.MAV_PARAM_TYPE_REAL32,
                                       len(self.params), sorted(self.params).index(name))

    def _as_stored(self, it: MissionItem) -> MissionItem:
        """What ArduPilot reports back for an uploaded item."""
        if it.seq == 0:  # home: ArduPilot keeps its own
            return MissionItem(seq=0, frame=mavlink.MAV_FRAME_GLOBAL, command=mavlink.MAV_CMD_NAV_WAYPOINT,
                               current=0, autocontinue=1, param1=0, param2=0, param3=0, param4=0,
                               x=self.home[0], y=self.home[1], z=self.home[2])
        frame = {mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                 mavlink.MAV_FRAME_GLOBAL_INT: mavlink.MAV_FRAME_GLOBAL}.get(it.frame, it.frame)
        if it.command == mavlink.MAV_CMD_NAV_WAYPOINT:  # only the hold (uint16 s) is stored
            return MissionItem(seq=it.seq, frame=frame, command=it.command, current=0, autocontinue=it.autocontinue,
                               param1=float(int(it.param1)), param2=0, param3=0, param4=0, x=it.x, y=it.y, z=it.z)
        if it.command == mavlink.MAV_CMD_DO_CHANGE_SPEED:  # no location: reported in MAV_FRAME_GLOBAL
            return MissionItem(seq=it.seq, frame=mavlink.MAV_FRAME_GLOBAL, command=it.command, current=0,
                               autocontinue=it.autocontinue, param1=it.param1, param2=it.param2, param3=it.param3,
                               param4=0, x=0, y=0, z=0)
        return it

    def close(self) -> None:
        self._stop = True
        self._thread.join(2)
        self.conn.close()


#: ArduCopter's waypoint parameters as :func:`ready_copter` reports them (cm/s, cm/s^2, m/s^3, cdeg, cm).
COPTER_PARAMS = {"WPNAV_SPEED": 2000.0, "WPNAV_ACCEL": 250.0, "WPNAV_JERK": 1.0, "ANGLE_MAX": 3000.0,
                 "WPNAV_RADIUS": 200.0}
#: Where :func:`ready_copter` says it is: ArduPilot SITL's home (lat, lon 1e-7 deg), on the ground (mm).
COPTER_HOME = (-353630000, 1491650000, 0)


def ready_copter(**kwargs) -> ArduPilotStyleResponder:
    """An ArduCopter-style vehicle ready to fly (limits, position, 3D fix, pre-arm checks) that refuses
    every mode change: a flight gets as far as reading the mission back and commanding GUIDED."""
    options = dict(heartbeat_hz=10.0, params=COPTER_PARAMS, position=COPTER_HOME,
                   command_results={mavlink.MAV_CMD_DO_SET_MODE: mavlink.MAV_RESULT_DENIED}) | kwargs
    return ArduPilotStyleResponder(**options)
