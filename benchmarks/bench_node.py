"""Benchmark: latency from publishing a layout to receiving its planned_path, through the real node.

    .venv/bin/python benchmarks/bench_node.py                 # both scenarios
    .venv/bin/python benchmarks/bench_node.py --scenario paper --plans 50

For each scenario the ``planner`` executable is started as a subprocess (own process group,
private ROS domain, localhost discovery) with the scenario's parameters; this process publishes a
new random layout (both topics, latched QoS) and waits for the Path, ``--plans`` times after one
warm-up plan (discovery), ``--gap`` s apart so that each layout meets an idle node (the node's
adapters, e.g. the MCAP recorder, work on each plan after publishing it). Every layout is new, so each plan recomputes the reward tables. Printed:
median / min / max latency (until the Path's bytes are in this process; the time a
Python subscriber then spends deserializing it is printed apart), the node's own time (planning + conversion + evaluation) and the core's
planning time from /diagnostics, and the planner's peak RSS.

Scenarios: ``paper`` = the defaults of doc/model.md (1 km, 100 m grid, 4 MBSs, 100 UEs, T = 240 s),
``large`` = 20 MBSs and 1,000 UEs on a 2 km area with a 20 m grid (101 x 101 points),
T = 600 s, delta = 1.6 s (N = 375).
"""
from __future__ import annotations

import argparse
import os
import shutil
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

SCENARIOS = {
    "paper": {"mbs": 4, "ues": 100, "params": []},
    "large": {"mbs": 20, "ues": 1000, "params": [
        "area:=[0.0,0.0,2000.0,2000.0]", "grid_step:=20.0", "goal:=[2000.0,2000.0]",
        "duration:=600.0", "delta:=1.6"]},
}


def executable(name: str) -> str:
    found = shutil.which(name, path=str(Path(sys.executable).parent)) or shutil.which(name)
    if found is None:
        raise SystemExit(f"bench_node: error: executable {name!r} not found; install the package")
    return found


def peak_rss_mib(pid: int) -> float:
    """VmHWM of a live process, MiB (Linux)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def run(name: str, plans: int, domain_id: int, context, log_dir: Path, gap_s: float) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseArray
    from nav_msgs.msg import Path as PathMsg
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.serialization import deserialize_message, serialize_message

    from uav_cell_planner.core import random_layout
    from uav_cell_planner.ros import conversions as conv
    from uav_cell_planner.ros.interfaces import (DIAGNOSTICS_QOS, DIAGNOSTICS_TOPIC, LATCHED_QOS, MBS_LAYOUT_TOPIC,
                                                 PLANNED_PATH_TOPIC, UE_LAYOUT_TOPIC)
    from uav_cell_planner.ros.parameters import settings_from_values
    from uav_cell_planner.ros.planner_node import DIAGNOSTIC_NAME

    spec = SCENARIOS[name]
    overrides = dict(p.split(":=", 1) for p in spec["params"])
    import yaml
    mission = settings_from_values({k: yaml.safe_load(v) for k, v in overrides.items()}).mission

    node = rclpy.create_node(f"bench_node_{name}", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    mbs_pub = node.create_publisher(PoseArray, MBS_LAYOUT_TOPIC, LATCHED_QOS)
    ue_pub = node.create_publisher(PoseArray, UE_LAYOUT_TOPIC, LATCHED_QOS)
    arrivals: list[tuple[float, bytes]] = []  # raw: stamped when the bytes are in, before Python decoding
    node.create_subscription(PathMsg, PLANNED_PATH_TOPIC, lambda m: arrivals.append((time.perf_counter(), m)),
                             LATCHED_QOS, raw=True)
    diagnostics: list[DiagnosticArray] = []
    node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, diagnostics.append, DIAGNOSTICS_QOS)

    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_LOG_DIR=str(log_dir.resolve()))  # node logs and its default MCAP log
    command = [executable("planner"), "--ros-args"] + [a for p in spec["params"] for a in ("-p", p)]
    log = open(log_dir / f"bench_node_{name}.log", "wb")
    proc = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True)

    def spin_until(condition, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline or proc.poll() is not None:
                raise SystemExit(f"bench_node: error: no path within {timeout:g} s; see {log.name}")
            executor.spin_once(timeout_sec=0.001)

    def node_figures(sequence: int) -> tuple[float, float]:
        for array in reversed(diagnostics):
            for status in array.status:
                values = conv.diagnostic_values(status)
                if status.name == DIAGNOSTIC_NAME and values.get("plans") == str(sequence):
                    return float(values["node_time_s"]), float(values["planning_time_s"])
        return float("nan"), float("nan")

    latencies, node_times, plan_times, decode_times = [], [], [], []
    try:
        for i in range(plans + 1):  # plan 0 is the warm-up (discovery, first imports)
            settle = time.monotonic() + gap_s  # let the node finish the previous plan's listeners
            while time.monotonic() < settle:
                executor.spin_once(timeout_sec=0.01)
            layout = random_layout(1000 + i, spec["mbs"], spec["ues"], mission.area)
            # Serialized beforehand so that both topics go out back to back: one burst, one plan.
            mbs = serialize_message(conv.xy_to_pose_array(layout.mbs_xy, mission.mbs_height, "map", 0))
            ues = serialize_message(conv.xy_to_pose_array(layout.ue_xy, mission.ue_height, "map", 0))
            count = len(arrivals)
            began = time.perf_counter()
            mbs_pub.publish(mbs)
            ue_pub.publish(ues)
            spin_until(lambda: len(arrivals) > count, 60.0)
            received, data = arrivals[-1]
            decode_began = time.perf_counter()
            path = deserialize_message(data, PathMsg)
            decode_times.append(time.perf_counter() - decode_began)
            assert len(path.poses) == int(round(mission.duration)) + 1
            spin_until(lambda: not any(v != v for v in node_figures(i + 1)), 5.0)
            if i > 0:
                latencies.append(received - began)
                node_time, plan_time = node_figures(i + 1)
                node_times.append(node_time)
                plan_times.append(plan_time)
        executor.spin_once(timeout_sec=0.2)
        if len(arrivals) != plans + 1:  # each layout must have given exactly one plan
            raise SystemExit(f"bench_node: error: {len(arrivals)} paths for {plans + 1} layouts")
        rss = peak_rss_mib(proc.pid)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            proc.wait(10)
        node.destroy_node()
        executor.shutdown()
    grid = mission.grid
    ms = [x * 1e3 for x in latencies]
    print(f"{name}: {spec['mbs']} MBSs, {spec['ues']} UEs, {grid.nx} x {grid.ny} grid, N = {mission.n_steps}, "
          f"{len(path.poses)} poses per path")
    print(f"  layout published -> planned_path received: median {statistics.median(ms):.1f} ms "
          f"(min {min(ms):.1f}, max {max(ms):.1f}) over {plans} plans")
    print(f"  (a Python subscriber then spends a median {statistics.median(decode_times) * 1e3:.1f} ms "
          f"deserializing the Path)")
    print(f"  in the node, planning start to paths published: median {statistics.median(node_times) * 1e3:.1f} ms "
          f"(core planning {statistics.median(plan_times) * 1e3:.1f} ms); plus the 20 ms coalescing delay")
    print(f"  planner peak RSS {rss:.0f} MiB; planner exit code after SIGINT {proc.returncode}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", choices=[*SCENARIOS, "both"], default="both")
    parser.add_argument("--plans", type=int, default=20, help="measured plans per scenario (default: 20)")
    parser.add_argument("--domain-id", type=int, default=None, help="default: a free one in 1..100")
    parser.add_argument("--log-dir", type=Path, default=Path("out"), help="planner logs (default: out)")
    parser.add_argument("--gap", type=float, default=0.5,
                        help="pause between plans, s, so that each layout meets an idle node (default: 0.5; "
                             "0 measures back-to-back layouts)")
    args = parser.parse_args(argv)
    if args.domain_id is None:
        from uav_cell_planner.ros.domain import free_domain_id

        args.domain_id = free_domain_id()
    args.log_dir.mkdir(parents=True, exist_ok=True)
    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    os.environ.pop("ROS_LOCALHOST_ONLY", None)

    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    context = Context()
    rclpy.init(context=context, domain_id=args.domain_id, signal_handler_options=SignalHandlerOptions.NO)
    try:
        for name in (SCENARIOS if args.scenario == "both" else [args.scenario]):
            run(name, args.plans, args.domain_id, context, args.log_dir, args.gap)
    finally:
        rclpy.try_shutdown(context=context)
    return 0


if __name__ == "__main__":
    sys.exit(main())
