"""MAVLink peers for the tests, all on 127.0.0.1.

- :class:`MavsdkAutopilot`: MAVSDK's MissionRawServer (C++, via mavsdk 4.x) in a subprocess
  (``test/mavsdk_autopilot.py``) - the real, independent implementation of the vehicle side.
- :class:`ArduPilotStyleResponder`: a small pymavlink vehicle that behaves like ArduPilot where
  it differs from MAVSDK: asks with the legacy MISSION_REQUEST, keeps its own home as item 0,
  reports GLOBAL_RELATIVE_ALT for _INT frames, truncates hold times to whole seconds, drops the
  params it does not store; scripted faults: NACK, duplicate / out-of-order requests, a corrupted
  read-back.
- :class:`LossyUdpRelay`: forwards UDP both ways and drops a seeded fraction of the datagrams.
"""
from __future__ import annotations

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
    """MAVSDK autopilot subprocess listening on ``proto`` (``udp`` or ``tcp``) at 127.0.0.1:port.

    :attr url: what our uploader connects to (``udpout:...`` / ``tcp:...``).
    """

    def __init__(self, proto: str = "udp", port: int | None = None) -> None:
        self.port = port or free_port(socket.SOCK_DGRAM if proto == "udp" else socket.SOCK_STREAM)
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

    def stop(self) -> None:
        if self.proc.poll() is None:
            try:
                self.proc.stdin.close()
                self.proc.wait(5)
            except (subprocess.TimeoutExpired, OSError):
                os.killpg(self.proc.pid, 9)
                self.proc.wait(5)


class LossyUdpRelay:
    """UDP relay 127.0.0.1:``port`` <-> 127.0.0.1:``target_port`` dropping ``drop`` of the datagrams each way.

    :param seed: seed of the drop decisions (one RNG per direction).
    """

    def __init__(self, target_port: int, drop: float = 0.2, seed: int = 0) -> None:
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind(("127.0.0.1", 0))
        self.port = self.front.getsockname()[1]
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back.bind(("127.0.0.1", 0))
        self.target = ("127.0.0.1", target_port)
        self.drop = drop
        self._rng_up, self._rng_down = random.Random(seed), random.Random(seed + 1_000_003)
        self.client: tuple[str, int] | None = None
        self.counts = {"up": 0, "up_dropped": 0, "down": 0, "down_dropped": 0}
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"udpout:127.0.0.1:{self.port}"

    def _run(self) -> None:
        while not self._stop:
            ready, _, _ = select.select([self.front, self.back], [], [], 0.05)
            for sock in ready:
                data, addr = sock.recvfrom(65536)
                if sock is self.front:
                    self.client = addr
                    self.counts["up"] += 1
                    if self._rng_up.random() < self.drop:
                        self.counts["up_dropped"] += 1
                    else:
                        self.back.sendto(data, self.target)
                elif self.client is not None:
                    self.counts["down"] += 1
                    if self._rng_down.random() < self.drop:
                        self.counts["down_dropped"] += 1
                    else:
                        self.front.sendto(data, self.client)

    def close(self) -> None:
        self._stop = True
        self._thread.join(2)
        self.front.close()
        self.back.close()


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
    """

    def __init__(self, nack: int | None = None, nack_at_seq: int | None = None,
                 nack_result: int = mavlink.MAV_MISSION_ERROR, duplicate: bool = False, shuffle: bool = False,
                 corrupt_seq: int | None = None, home: tuple[int, int, float] = (-353630000, 1491650000, 600.0),
                 request_timeout_s: float = 0.25, mute: bool = False, stall_at_seq: int | None = None) -> None:
        self.port = free_port()
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{self.port}", source_system=1, source_component=1,
                                               dialect="common")
        self.url = f"udpout:127.0.0.1:{self.port}"
        self.nack, self.nack_at_seq, self.nack_result = nack, nack_at_seq, nack_result
        self.duplicate, self.shuffle, self.corrupt_seq, self.home = duplicate, shuffle, corrupt_seq, home
        self.request_timeout_s = request_timeout_s
        self.mute = mute
        self.stall_at_seq = stall_at_seq
        self.acks_received: list[int] = []       # MISSION_ACK types the GCS sent us
        self.stored: list[MissionItem] = []     # what it holds, as ArduPilot would store it
        self.received: list[MissionItem] = []   # what arrived on the last complete upload, untouched
        self.requests_sent: list[int] = []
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

    def _run(self) -> None:
        next_hb = 0.0
        self._request_deadline = math.inf
        while not self._stop:
            now = time.monotonic()
            if now >= next_hb:
                self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0,
                                             mavlink.MAV_STATE_STANDBY)
                next_hb = now + 1.0
            if self._incoming is not None and now >= self._request_deadline:
                self._send_request()
            msg = self.conn.recv_match(blocking=True, timeout=0.02)
            if msg is None or self.mute:
                continue
            kind = msg.get_type()
            if kind == "MISSION_ACK":
                self.acks_received.append(msg.type)
            elif kind == "MISSION_CLEAR_ALL":
                self.stored = []
                self.conn.mav.mission_ack_send(255, 190, mavlink.MAV_MISSION_ACCEPTED, 0, 0)
            elif kind == "MISSION_COUNT":
                if self.nack is not None:
                    self.conn.mav.mission_ack_send(255, 190, self.nack, 0, 0)
                    continue
                self._count = msg.count
                self._incoming = {}
                self._order = list(range(msg.count))
                if self.shuffle:
                    self._rng.shuffle(self._order)
                self._send_request()
            elif kind == "MISSION_ITEM_INT" and self._incoming is not None:
                if msg.seq in self._incoming or msg.seq >= self._count:
                    continue  # a duplicate answer to a duplicate request
                if msg.seq == self.nack_at_seq:
                    self._incoming = None
                    self.conn.mav.mission_ack_send(255, 190, self.nack_result, 0, 0)
                    continue
                self._incoming[msg.seq] = MissionItem(
                    seq=msg.seq, frame=msg.frame, command=msg.command, current=msg.current,
                    autocontinue=msg.autocontinue, param1=msg.param1, param2=msg.param2, param3=msg.param3,
                    param4=msg.param4, x=msg.x, y=msg.y, z=msg.z)
                if msg.seq == self.stall_at_seq:
                    self._request_deadline = math.inf
                    self._order = []
                    continue
                if len(self._incoming) == self._count:
                    self.received = [self._incoming[s] for s in range(self._count)]
                    self.stored = [self._as_stored(it) for it in self.received]
                    self._incoming = None
                    self.conn.mav.mission_ack_send(255, 190, mavlink.MAV_MISSION_ACCEPTED, 0, 0)
                else:
                    self._send_request()
            elif kind == "MISSION_REQUEST_LIST":
                self.conn.mav.mission_count_send(255, 190, len(self.stored), 0, 0)
            elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST") and msg.seq < len(self.stored):
                it = self.stored[msg.seq]
                x = it.x + (1 if msg.seq == self.corrupt_seq else 0)
                self.conn.mav.mission_item_int_send(255, 190, it.seq, it.frame, it.command, it.current,
                                                    it.autocontinue, it.param1, it.param2, it.param3, it.param4,
                                                    x, it.y, it.z, 0)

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
