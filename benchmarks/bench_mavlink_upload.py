#!/usr/bin/env python3
"""Benchmark: upload + read-back time of the paper mission and of a 500-item mission against MAVSDK.

Run from the repository root::

    .venv/bin/python benchmarks/bench_mavlink_upload.py [--repeat 5]

Prints one line per (mission, transport): median / min / max of the upload (first MISSION_COUNT to
MISSION_ACK ACCEPTED) and the read-back (MISSION_REQUEST_LIST to the last item), in ms. The wait
for the autopilot's first heartbeat (MAVSDK sends them at 1 Hz) is not included.
"""
from __future__ import annotations

import argparse
import resource
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "test"))

from mavlink_peers import MavsdkAutopilot, same_items  # noqa: E402
from test_mavlink_upload import big_mission  # noqa: E402
from uav_cell_planner.core import Mission, Planner, random_layout  # noqa: E402
from uav_cell_planner.mavlink.geodesy import DEFAULT_ORIGIN  # noqa: E402
from uav_cell_planner.mavlink.mission import mission_from_plan  # noqa: E402
from uav_cell_planner.mavlink.upload import upload_mission  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    m = Mission()
    paper = mission_from_plan(Planner(m, random_layout(1, 4, 100, m.area)).plan("pf"), DEFAULT_ORIGIN)
    missions = {f"paper (pf, bezier, {len(paper.items)} items)": paper.items, "500 items": big_mission(500).items}
    print(f"{'mission':<34} {'link':<5} {'upload ms (med/min/max)':>26} {'read-back ms (med/min/max)':>28}")
    for proto in ("udp", "tcp"):
        peer = MavsdkAutopilot(proto)
        try:
            for name, items in missions.items():
                up, rb = [], []
                for _ in range(args.repeat):
                    mark = peer.mark()
                    result = upload_mission(peer.url, items)
                    if not result.ok or not same_items(peer.received_after(mark), items):
                        print(f"{name}: {result.status.value}: {result.message}", file=sys.stderr)
                        return 1
                    up.append(1000 * result.upload_s)
                    rb.append(1000 * result.readback_s)
                fmt = lambda v: f"{statistics.median(v):7.1f} /{min(v):6.1f} /{max(v):6.1f}"  # noqa: E731
                print(f"{name:<34} {proto:<5} {fmt(up):>26} {fmt(rb):>28}")
        finally:
            peer.stop()
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak RSS of the uploading process: {rss_mb:.0f} MB (numpy, pymap3d, pymavlink, planner loaded)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
