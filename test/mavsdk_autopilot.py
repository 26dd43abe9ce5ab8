#!/usr/bin/env python3
"""A real, independent MAVLink autopilot for the tests: MAVSDK's MissionRawServer (C++ via mavsdk 4.x).

Run as a subprocess::

    python test/mavsdk_autopilot.py --url udpin://127.0.0.1:14600

It prints one JSON object per line on stdout:

- ``{"event": "ready"}`` once the server component is up (it then sends heartbeats
  as an autopilot, sysid 1 / compid 1, to whoever talks to it);
- ``{"event": "clear_all", "mission_type": T}`` for each MISSION_CLEAR_ALL;
- ``{"event": "mission", "result": NAME, "items": [{seq, frame, command, ...}, ...]}``
  for each mission upload MAVSDK finished (its own result name: SUCCESS, TIMEOUT, ...).

It stops on SIGTERM / SIGINT or when stdin is closed.
"""
from __future__ import annotations

import argparse
import json
import signal
import sys
import threading

from mavsdk import ComponentType, Configuration, ConnectionResult, Mavsdk
from mavsdk.plugins.mission_raw_server import MissionRawServer

FIELDS = ("seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3", "param4",
          "x", "y", "z", "mission_type")

_print_lock = threading.Lock()


def emit(obj: dict) -> None:
    """One JSON line on stdout, flushed (the test reads it as it comes)."""
    with _print_lock:
        sys.stdout.write(json.dumps(obj) + "\n")
        sys.stdout.flush()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", required=True, help="MAVSDK connection URL, e.g. udpin://127.0.0.1:14600")
    args = parser.parse_args()

    config = Configuration.create_with_component_type(ComponentType.AUTOPILOT)
    mavsdk = Mavsdk(config)
    result = mavsdk.add_any_connection(args.url)
    if result != ConnectionResult.SUCCESS:
        emit({"event": "error", "message": f"add_any_connection({args.url}) -> {result.name}"})
        return 1
    server = MissionRawServer(mavsdk.server_component())

    def on_mission(res, plan, _user) -> None:
        items = [{f: getattr(it, f) for f in FIELDS} for it in plan.mission_items]
        emit({"event": "mission", "result": res.name, "items": items})

    def on_clear(mission_type, _user) -> None:
        emit({"event": "clear_all", "mission_type": int(mission_type)})

    server.subscribe_incoming_mission(on_mission)
    server.subscribe_clear_all(on_clear)
    emit({"event": "ready"})

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    threading.Thread(target=lambda: (sys.stdin.read(), stop.set()), daemon=True).start()
    stop.wait()
    server.destroy()
    mavsdk.destroy()
    return 0


if __name__ == "__main__":
    sys.exit(main())
