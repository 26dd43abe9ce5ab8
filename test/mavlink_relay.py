"""A loopback TCP relay between a ground-station client and a SITL that can go silent on the vehicle's clock.

:class:`OutageRelay` listens on 127.0.0.1 (:attr:`url` for the client), connects to the vehicle's
TCP port and copies bytes both ways. It parses what the vehicle sends (pymavlink, the test's
independent reader) for the vehicle time (``time_boot_ms`` of GLOBAL_POSITION_INT), the mode and
MISSION_ITEM_REACHED, and what the client sends for its commands. An outage scheduled with
:meth:`OutageRelay.outage` drops every byte in both directions from ``start_s`` of vehicle time
after the vehicle first reports AUTO, for ``length_s`` of vehicle time, measured on the stream it
still reads from the vehicle, so that the outage is the same at every speed-up. Once the client
disconnects the relay keeps reading the vehicle (to see it finish on its own).
"""
from __future__ import annotations

import math
import socket
import threading
import time
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink

#: ArduCopter custom_mode of AUTO.
COPTER_AUTO = 3


@dataclass
class ClientCommand:
    """A command the client sent: vehicle time when it reached the relay (s), message type, command id, forwarded."""

    vehicle_time_s: float
    kind: str
    command: int
    forwarded: bool


@dataclass
class VehicleView:
    """What the relay read from the vehicle (vehicle time, s)."""

    vehicle_time_s: float = math.nan
    custom_mode: int = -1
    auto_at_s: float = math.nan
    reached: dict[int, float] = field(default_factory=dict)
    modes: list[tuple[float, int]] = field(default_factory=list)  # (vehicle time, custom_mode) at each change


class OutageRelay:
    """See the module docstring. ``target_url`` is the vehicle's ``tcp:127.0.0.1:PORT``."""

    def __init__(self, target_url: str) -> None:
        host, port = target_url.removeprefix("tcp:").rsplit(":", 1)
        self._target = (host, int(port))
        self._listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._listener.bind(("127.0.0.1", 0))
        self._listener.listen(1)
        self.vehicle = VehicleView()
        self.commands: list[ClientCommand] = []
        self._outage: tuple[float, float] | None = None  # (start after AUTO, length), vehicle s
        self.outage_window_s: tuple[float, float] = (math.nan, math.nan)  # actual (first, last) dropped, vehicle time
        self.dropped_bytes = 0
        self._lock = threading.Lock()
        self._closed = False
        self._vehicle_sock = socket.create_connection(self._target, timeout=10)
        self._vehicle_sock.settimeout(0.2)
        self._client: socket.socket | None = None
        self._from_vehicle = mavlink.MAVLink(None)
        self._from_vehicle.robust_parsing = True
        self._from_client = mavlink.MAVLink(None)
        self._from_client.robust_parsing = True
        self._threads = [threading.Thread(target=self._accept, daemon=True),
                         threading.Thread(target=self._pump_vehicle, daemon=True)]
        for t in self._threads:
            t.start()

    @property
    def url(self) -> str:
        """The client's connection string."""
        return f"tcp:127.0.0.1:{self._listener.getsockname()[1]}"

    def outage(self, start_s: float, length_s: float) -> None:
        """Drop everything from ``start_s`` of vehicle time after AUTO for ``length_s`` of vehicle time."""
        with self._lock:
            self._outage = (start_s, length_s)

    def silent(self) -> bool:
        """True while the scheduled outage runs (on the last vehicle time read)."""
        with self._lock:
            return self._silent_locked()

    def _silent_locked(self) -> bool:
        if self._outage is None or math.isnan(self.vehicle.auto_at_s):
            return False
        start = self.vehicle.auto_at_s + self._outage[0]
        return start <= self.vehicle.vehicle_time_s < start + self._outage[1]

    def wait(self, predicate, timeout_s: float) -> bool:
        """Wait (wall) until ``predicate(self)`` holds; True if it did."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate(self):
                return True
            time.sleep(0.05)
        return predicate(self)

    def _accept(self) -> None:
        self._listener.settimeout(0.2)
        while not self._closed and self._client is None:
            try:
                client, _ = self._listener.accept()
            except (socket.timeout, OSError):
                continue
            client.settimeout(0.2)
            self._client = client
            self._pump_client(client)

    def _received(self, sock: socket.socket):
        """The bytes ``sock`` gives next (waiting through its time-outs), or None once it is closed."""
        while not self._closed:
            try:
                data = sock.recv(65536)
            except socket.timeout:
                continue
            except OSError:
                return None
            return data or None
        return None

    def _pump_client(self, client: socket.socket) -> None:
        while (data := self._received(client)) is not None:
            with self._lock:
                silent = self._silent_locked()
                vt = self.vehicle.vehicle_time_s
                for msg in self._parse(self._from_client, data):
                    kind = msg.get_type()
                    if kind in ("COMMAND_LONG", "COMMAND_INT"):
                        self.commands.append(ClientCommand(vt, kind, msg.command, not silent))
                    elif kind in ("SET_MODE", "SET_POSITION_TARGET_GLOBAL_INT", "MISSION_SET_CURRENT",
                                  "MISSION_COUNT", "MISSION_WRITE_PARTIAL_LIST"):
                        self.commands.append(ClientCommand(vt, kind, -1, not silent))
                if silent:
                    self.dropped_bytes += len(data)
                    continue
            try:
                self._vehicle_sock.sendall(data)
            except OSError:
                break
        with self._lock:
            self._client = None

    def _pump_vehicle(self) -> None:
        while (data := self._received(self._vehicle_sock)) is not None:
            with self._lock:
                for msg in self._parse(self._from_vehicle, data):
                    self._observe(msg)
                silent = self._silent_locked()
                if silent:
                    self.dropped_bytes += len(data)
                    first, _ = self.outage_window_s
                    self.outage_window_s = (self.vehicle.vehicle_time_s if math.isnan(first) else first,
                                            self.vehicle.vehicle_time_s)
                client = self._client
            if client is not None and not silent:
                try:
                    client.sendall(data)
                except OSError:
                    pass

    @staticmethod
    def _parse(parser: mavlink.MAVLink, data: bytes) -> list:
        try:
            return parser.parse_buffer(data) or []
        except mavlink.MAVError:
            return []

    def _observe(self, msg) -> None:
        kind = msg.get_type()
        v = self.vehicle
        if kind == "GLOBAL_POSITION_INT":
            v.vehicle_time_s = msg.time_boot_ms / 1000.0
        elif kind == "HEARTBEAT" and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID:
            if msg.custom_mode != v.custom_mode:
                v.modes.append((v.vehicle_time_s, msg.custom_mode))
                v.custom_mode = msg.custom_mode
            if msg.custom_mode == COPTER_AUTO and math.isnan(v.auto_at_s) and not math.isnan(v.vehicle_time_s):
                v.auto_at_s = v.vehicle_time_s
        elif kind == "MISSION_ITEM_REACHED":
            v.reached.setdefault(msg.seq, v.vehicle_time_s)

    def close(self) -> None:
        self._closed = True
        for s in (self._listener, self._vehicle_sock, self._client):
            if s is not None:
                try:
                    s.close()
                except OSError:
                    pass
        for t in self._threads:
            t.join(2.0)

    def __enter__(self) -> "OutageRelay":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
