"""Demo: layout_publisher + planner over ROS 2; print the first plan and plot the received path.

    .venv/bin/python scripts/demo.py --out out/        (what `make demo` runs)

Starts both executables as subprocesses (each in its own process group, a private ROS domain,
localhost-only discovery), waits for the first ``planned_path``, prints its summary (J, capacity,
outage and planning time from /diagnostics, poses, first and last stamps), writes
``<out>/demo_path.png`` (the received path over the SIR map) and the node logs, stops both with
SIGINT and exits 0; 1 if no plan arrives in time or a node does not end cleanly.
"""
from __future__ import annotations

import argparse
import datetime as dt
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PARAMS_FILE = REPO / "config" / "planner.yaml"


def executable(name: str) -> str:
    """Console script ``name`` next to this interpreter (the venv's bin), else on PATH."""
    found = shutil.which(name, path=str(Path(sys.executable).parent)) or shutil.which(name)
    if found is None:
        raise SystemExit(f"demo: error: executable {name!r} not found; install the package (make venv)")
    return found


def start(command: list[str], log_path: Path, env: dict[str, str]) -> subprocess.Popen:
    """Start ``command`` in its own process group, output to ``log_path``."""
    log = open(log_path, "wb")
    return subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, env=env,
                            start_new_session=True)


def stop(process: subprocess.Popen, timeout_s: float = 10.0) -> int:
    """SIGINT the process group, SIGKILL it after ``timeout_s``; returns the exit code."""
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGINT)
        try:
            process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    return process.returncode


def stamp_text(ns: int) -> str:
    """ROS time ns as exact seconds and as UTC ISO time (to the millisecond, truncated)."""
    sec, nanosec = divmod(int(ns), 10**9)
    utc = dt.datetime.fromtimestamp(sec, dt.timezone.utc) + dt.timedelta(milliseconds=nanosec // 10**6)
    return f"{sec}.{nanosec:09d} s ({utc.isoformat(timespec='milliseconds')})"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out"), help="output directory (default: out)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the random layout (default: 1)")
    parser.add_argument("--mbs", type=int, default=4, help="number of MBSs (default: 4)")
    parser.add_argument("--ues", type=int, default=100, help="number of UEs (default: 100)")
    parser.add_argument("--timeout", type=float, default=60.0, help="wait for the first plan, s (default: 60)")
    parser.add_argument("--domain-id", type=int, default=None,
                        help="ROS_DOMAIN_ID of the demo graph (default: a free one in 1..100)")
    args = parser.parse_args(argv)
    if args.domain_id is None:
        from uav_cell_planner.ros.domain import free_domain_id

        args.domain_id = free_domain_id()
    args.out.mkdir(parents=True, exist_ok=True)

    # ROS_LOG_DIR: the ROS log files and the planner's default MCAP flight log go to <out>/ros_log.
    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1", ROS_LOG_DIR=str((args.out / "ros_log").resolve()))
    env.pop("ROS_LOCALHOST_ONLY", None)
    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    os.environ.pop("ROS_LOCALHOST_ONLY", None)

    # Imported after the environment is set; rclpy is not needed to parse --help.
    import rclpy
    import yaml
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from geometry_msgs.msg import PoseArray
    from nav_msgs.msg import Path as PathMsg
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from uav_cell_planner.core import Layout, Planner
    from uav_cell_planner.ros import conversions as conv
    from uav_cell_planner.ros.interfaces import (DIAGNOSTICS_QOS, DIAGNOSTICS_TOPIC, LATCHED_QOS, MBS_LAYOUT_TOPIC,
                                                 PLANNED_PATH_TOPIC, UE_LAYOUT_TOPIC,
                                                 WAYPOINT_PATH_TOPIC)
    from uav_cell_planner.ros.parameters import PARAMS_FILE_KEY, PLANNER_SPECS, settings_from_values
    from uav_cell_planner.ros.planner_node import DIAGNOSTIC_NAME

    values = yaml.safe_load(PARAMS_FILE.read_text())[PARAMS_FILE_KEY]["ros__parameters"]
    settings = settings_from_values({k: v for k, v in values.items() if k in PLANNER_SPECS})

    context = Context()
    rclpy.init(context=context, domain_id=args.domain_id, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("demo_listener", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    got: dict[str, list] = {"path": [], "waypoints": [], "diagnostics": [], "mbs": [], "ue": []}
    node.create_subscription(PathMsg, PLANNED_PATH_TOPIC, got["path"].append, LATCHED_QOS)
    node.create_subscription(PathMsg, WAYPOINT_PATH_TOPIC, got["waypoints"].append, LATCHED_QOS)
    node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, got["diagnostics"].append, DIAGNOSTICS_QOS)
    node.create_subscription(PoseArray, MBS_LAYOUT_TOPIC, got["mbs"].append, LATCHED_QOS)
    node.create_subscription(PoseArray, UE_LAYOUT_TOPIC, got["ue"].append, LATCHED_QOS)

    def planned_status():
        statuses = [s for a in got["diagnostics"] for s in a.status if s.name == DIAGNOSTIC_NAME]
        return next((s for s in reversed(statuses) if s.level == DiagnosticStatus.OK), None)

    began = time.monotonic()
    began_wall = time.time()
    print(f"demo: ROS_DOMAIN_ID={args.domain_id}, localhost discovery; logs in {args.out}/")
    publisher = start([executable("layout_publisher"), "--ros-args", "-p", f"seed:={args.seed}",
                       "-p", f"mbs:={args.mbs}", "-p", f"ues:={args.ues}"], args.out / "layout_publisher.log", env)
    planner_proc = start([executable("planner"), "--ros-args", "--params-file", str(PARAMS_FILE)],
                         args.out / "planner.log", env)
    code = 0
    try:
        deadline = began + args.timeout
        while not (got["path"] and got["waypoints"] and got["mbs"] and got["ue"] and planned_status()):
            if time.monotonic() > deadline or planner_proc.poll() is not None or publisher.poll() is not None:
                print(f"demo: error: no plan within {args.timeout:g} s; see {args.out}/planner.log", file=sys.stderr)
                return 1
            executor.spin_once(timeout_sec=0.05)
        received_s = time.monotonic() - began
        path, waypoints = got["path"][0], got["waypoints"][0]
        values = conv.diagnostic_values(planned_status())
        stamps = conv.path_stamps_ns(path)
        print(f"first plan received {received_s:.2f} s after start (process start-up and discovery included)")
        print(f"  objective {values['objective']} ({values['smoothing']}), J = {float(values['J']):.6g}")
        print(f"  capacity {float(values['smooth_capacity']):.4f} bps/Hz per UE, outage "
              f"{float(values['smooth_outage']):.4f} (DP waypoints: {float(values['capacity']):.4f}, "
              f"{float(values['outage']):.4f})")
        print(f"  planning time {float(values['planning_time_s']) * 1e3:.1f} ms (core), "
              f"{float(values['node_time_s']) * 1e3:.1f} ms in the node")
        print(f"  planned_path: {len(path.poses)} poses in frame {path.header.frame_id!r}, "
              f"waypoint_path: {len(waypoints.poses)} poses")
        print(f"  first stamp {stamp_text(int(stamps[0]))}")
        print(f"  last stamp  {stamp_text(int(stamps[-1]))}  (= start + {(stamps[-1] - stamps[0]) / 1e9:g} s)")

        from uav_cell_planner.study.plots import plot_paths  # lazy: matplotlib only here

        layout = Layout(mbs_xy=conv.layout_xy(got["mbs"][-1], settings.frame_id, MBS_LAYOUT_TOPIC),
                        ue_xy=conv.layout_xy(got["ue"][-1], settings.frame_id, UE_LAYOUT_TOPIC))
        png = args.out / "demo_path.png"
        plot_paths(Planner(settings.mission, layout),
                   {"planned_path": conv.path_xy(path), "waypoints": conv.path_xy(waypoints)}, png,
                   title=f"received planned_path: {values['objective']}, T = {settings.mission.duration:g} s")
        print(f"  plot: {png}")
    finally:
        codes = {"planner": stop(planner_proc), "layout_publisher": stop(publisher)}
        node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)
        bad = {k: v for k, v in codes.items() if v != 0}
        if bad:
            print(f"demo: error: nodes did not end cleanly: {bad}", file=sys.stderr)
            code = 1
        else:
            print("stopped planner and layout_publisher (exit code 0)")
            for log in sorted(args.out.glob("**/*.mcap")):
                if log.stat().st_mtime >= began_wall:
                    print(f"  flight log: {log}")
    return code


if __name__ == "__main__":
    sys.exit(main())
