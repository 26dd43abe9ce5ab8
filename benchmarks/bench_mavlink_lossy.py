#!/usr/bin/env python3
"""Benchmark: uploads over a lossy (and reordering) UDP link to MAVSDK's autopilot, as issue 10 item 13 counts them.

Run from the repository root::

    .venv/bin/python benchmarks/bench_mavlink_lossy.py [--runs 20] [--drop 0.2] [--items 101] [--cap 60]
        [--delay 0.0] [--max-delay 0.3] [--settle 3]

Each run: a fresh seeded relay (``test/mavlink_peers.py``, seed = run number) between
``upload_mission`` (default timeouts, heartbeat wait 10 s) and one MAVSDK 4.1 ``MissionRawServer``
subprocess, one upload of a ``--items`` mission, bounded by ``--cap`` s (``budget_s`` where the
code has it, then its cleanup; else cancelled at the cap). After ``--settle`` s
(MAVSDK ends a failed receive about 2.5 s after its last request, and then keeps its prefix) the
mission MAVSDK holds is compared with ours. Prints one line per run and a summary: verified
uploads, median and max wall time (heartbeat wait included), false successes (verified but MAVSDK
holds something else), failures by status, failed runs that left MAVSDK holding part of a mission,
and failed runs although MAVSDK holds our mission.
"""
from __future__ import annotations

import argparse
import collections
import statistics
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "test"))

from mavlink_peers import LossyUdpRelay, MavsdkAutopilot, same_items, zigzag_mission  # noqa: E402
from uav_cell_planner.mavlink.upload import MissionTransfer, UploadStatus, upload_mission  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--drop", type=float, default=0.2, help="fraction dropped each way")
    parser.add_argument("--delay", type=float, default=0.0, help="fraction of datagrams delayed (reordering)")
    parser.add_argument("--max-delay", type=float, default=0.3, help="longest delay, s")
    parser.add_argument("--items", type=int, default=101, help="mission size (odd)")
    parser.add_argument("--cap", type=float, default=60.0, help="cancel an upload after this long, s")
    parser.add_argument("--settle", type=float, default=3.0, help="wait before reading what MAVSDK holds, s")
    parser.add_argument("--seed0", type=int, default=0, help="seed of the first run")
    args = parser.parse_args()
    items = zigzag_mission(args.items).items
    has_budget = "budget_s" in MissionTransfer.__init__.__kwdefaults__
    options = {"budget_s": args.cap} if has_budget else {}
    stop_after = args.cap + (15.0 if has_budget else 0.0)  # room for the cleanup after the budget
    peer = MavsdkAutopilot("udp")
    times: list[float] = []
    ok_times: list[float] = []
    statuses: collections.Counter[str] = collections.Counter()
    false_ok = partial = false_failure = 0
    print(f"{args.runs} uploads of {len(items)} items, {args.drop:.0%} dropped each way, {args.delay:.0%} delayed "
          f"<= {args.max_delay:g} s, cap {args.cap:g} s ({'budget_s' if has_budget else 'cancel'})")
    try:
        for run in range(args.runs):
            seed = args.seed0 + run
            relay = LossyUdpRelay(peer.port, drop=args.drop, seed=seed, delay=args.delay, max_delay_s=args.max_delay)
            cancel = threading.Event()
            timer = threading.Timer(stop_after, cancel.set)
            timer.start()
            try:
                result = upload_mission(relay.url, items, heartbeat_timeout_s=10.0, cancel=cancel, **options)
            finally:
                timer.cancel()
                relay.close()
            time.sleep(args.settle)
            held = peer.holds()
            exact = same_items(held, items)
            statuses[result.status.value] += 1
            times.append(result.total_s)
            if result.ok:
                ok_times.append(result.total_s)
                false_ok += not exact
            elif exact:
                false_failure += 1
            elif held:
                partial += 1
            vehicle = getattr(result, "vehicle_holds", None)
            parts = f"(upload {result.upload_s:4.1f} s, read-back {result.readback_s:4.1f} s)"
            print(f"seed {seed:3d}: {result.status.value:<17} {result.total_s:6.1f} s {parts}, {result.retries:3d} retries; "
                  f"MAVSDK holds {len(held):3d} items{' (ours)' if exact else ''}"
                  f"{f'; result says {vehicle.value} ' if vehicle is not None else ''}: {result.message[:110]}",
                  flush=True)
    finally:
        peer.stop()
    med = statistics.median(times)
    print(f"verified {statuses[UploadStatus.SUCCESS.value]} of {args.runs}; median {med:.1f} s (all runs), "
          f"{statistics.median(ok_times) if ok_times else float('nan'):.1f} s (verified ones), max {max(times):.1f} s; "
          f"false successes {false_ok}; failed runs leaving part of a mission (or another) on MAVSDK {partial}; "
          f"failed runs although MAVSDK holds ours {false_failure}; "
          f"outcomes {dict(statuses)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
