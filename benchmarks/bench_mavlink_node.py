#!/usr/bin/env python3
"""Benchmark: from publishing a layout to a verified upload, through the planner node, against MAVSDK.

Run from the repository root::

    .venv/bin/python benchmarks/bench_mavlink_node.py [--plans 10]

Starts MAVSDK's autopilot (``test/mavsdk_autopilot.py``) and the ``planner`` (with the MCAP
recorder and the MAVLink adapter, in a private ROS domain), publishes paper-scenario layouts
(4 MBSs, 100 UEs, seeds 1, 2, ...) one after the other and prints, median / min / max over the
plans: layout -> Path received, Path -> ``verified`` on /diagnostics, and the node's own figures
(plan listener -> result, mission build, heartbeat wait, upload, read-back).
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "test"))

import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402

from mavlink_peers import MavsdkAutopilot  # noqa: E402
from ros_helpers import NodeProcess, Probe, allocate_domain_id, executable, ros_environment  # noqa: E402
from test_mavlink_node import Graph  # noqa: E402
from uav_cell_planner.core import DEFAULT_MISSION, random_layout  # noqa: E402
from uav_cell_planner.ros import conversions as conv  # noqa: E402
from uav_cell_planner.ros.interfaces import MBS_LAYOUT_TOPIC, UE_LAYOUT_TOPIC  # noqa: E402


def _row(name: str, values: list[float]) -> str:
    return f"{name:<44} {statistics.median(values):8.1f} {min(values):8.1f} {max(values):8.1f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plans", type=int, default=10)
    args = parser.parse_args()
    domain = allocate_domain_id()
    os.environ.update(ros_environment(domain))
    context = Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    peer = MavsdkAutopilot("udp")
    probe = Probe(context, "mavlink_bench")
    graph = Graph(probe)
    rows: dict[str, list[float]] = {k: [] for k in (
        "layout -> Path received, ms", "Path -> verified on /diagnostics, ms", "node: plan -> verified result, ms",
        "node: mission build, ms", "node: heartbeat wait + link, ms", "node: upload, ms", "node: read-back, ms")}
    items = 0
    with tempfile.TemporaryDirectory() as tmp, NodeProcess(
            [executable("planner"), "--ros-args", "-p", f"mavlink_url:={peer.url}", "-p",
             f"mcap_path:={tmp}/bench.mcap"], tmp) as node:
        try:
            for plan in range(1, args.plans + 1):
                layout = random_layout(plan, 4, 100, DEFAULT_MISSION.area)
                before = len(graph.paths)
                t0 = time.monotonic()
                graph.pubs[MBS_LAYOUT_TOPIC].publish(conv.xy_to_pose_array(layout.mbs_xy, 30.0, "map", 0))
                graph.pubs[UE_LAYOUT_TOPIC].publish(conv.xy_to_pose_array(layout.ue_xy, 2.0, "map", 0))
                if not probe.spin_until(lambda: len(graph.paths) > before, 30.0):
                    print(f"no Path for plan {plan}:\n{node.output()}", file=sys.stderr)
                    return 1
                t_path = time.monotonic()
                sequence = len(graph.paths)  # the node's plan number (one plan per layout pair)
                if not probe.spin_until(lambda: graph.status("verified", sequence) is not None, 30.0):
                    print(f"plan {sequence} not verified:\n{node.output()}", file=sys.stderr)
                    return 1
                t_ok, _, v = graph.status("verified", sequence)
                items = int(v["items"])
                total, up, rb = float(v["total_s"]), float(v["upload_s"]), float(v["readback_s"])
                for key, value in zip(rows, ((t_path - t0) * 1e3, (t_ok - t_path) * 1e3,
                                             float(v["plan_to_result_s"]) * 1e3, float(v["build_ms"]),
                                             (total - up - rb) * 1e3, up * 1e3, rb * 1e3)):
                    rows[key].append(value)
                probe.spin_for(0.2)
            status = Path(f"/proc/{node.process.pid}/status").read_text()
            peak_mb = int(next(ln for ln in status.splitlines() if ln.startswith("VmHWM")).split()[1]) / 1024
        finally:
            node.stop()
            probe.close()
            peer.stop()
            rclpy.try_shutdown(context=context)
    print(f"paper scenario (4 MBSs, 100 UEs, pf, bezier), {items} items, {args.plans} plans, MAVSDK over UDP")
    print(f"{'':<44} {'median':>8} {'min':>8} {'max':>8}")
    for name, values in rows.items():
        print(_row(name, values))
    print(f"peak RSS of the planner node (recorder + MAVLink adapter): {peak_mb:.0f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
