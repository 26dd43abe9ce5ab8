"""Benchmark: plans and in-flight rewrites a minute for a ``ue_state`` stream at 1 Hz, through the real node.

    .venv/bin/python benchmarks/bench_replan_stream.py                       # T = 320 s, defaults
    .venv/bin/python benchmarks/bench_replan_stream.py -p replan_min_interval:=20.0

A planner node in this process (rclpy over DDS, a private domain, localhost discovery) gets the MBSs
(``mbs_layout``) and then random-waypoint UEs (core ``random_waypoint_network``: seed 1, 4 MBSs, 100 UEs
at 1.5 m/s) on ``ue_state``, one message per second of mission time from t = 0 to T - 1, stamped on the
mission clock. The flight is an adapter in the vehicle adapter's FlightClock role (no vehicle, no SITL):
its mission clock reads the stream's time from ``--flight-from`` on (before it, no flight: whole plans; from
it, the flight flies the newest plan then), and it takes each rest published over at its switch time
(``--swap at_switch``) or at once (``at_once``, as a vehicle that verifies each rest at once). Each message is waited for until the
node has planned or decided. Printed: messages, plans (whole missions, rests written in flight), each a
minute of mission time, and the policy's decisions by reason (``uav_cell_planner: replanning``). The same
script runs against an older tree (``PYTHONPATH=<tree>``), which has no policy, for the figures before.
"""
from __future__ import annotations

import argparse
import collections
import os
import time

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

import uav_cell_planner
from uav_cell_planner.core import DEFAULT_MISSION
from uav_cell_planner.core.ue_motion import random_waypoint_network
from uav_cell_planner.ros import conversions as conv
from uav_cell_planner.ros.interfaces import LATCHED_QOS, MBS_LAYOUT_TOPIC, UE_STATE_TOPIC
from uav_cell_planner.ros.planner_node import PlannerNode
from uav_cell_planner.ros.ue_state import ue_state_cloud
from geometry_msgs.msg import PoseArray
from sensor_msgs.msg import PointCloud2

START_S = 1000.0  # mission_start_time, s
START_NS = 1_000_000_000_000


class Flight:
    """FlightClock role: mission time ``t_s`` (None: no flight) and the plan flown: the newest rest published
    (``swap`` ``at_once``, as a vehicle that verifies each rest at once) or the newest one whose switch time
    has come (``at_switch``)."""

    def __init__(self, node: PlannerNode, swap: str) -> None:
        self.t_s: float | None = None
        self.swap = swap
        self.rests: list[tuple[float, int]] = []  # (switch time s, plan number) of the rests published
        self.flying = 1

    def on_plan(self, event) -> None:
        if event.continues:
            self.rests.append((event.plan.start_time_s, event.sequence))

    def on_message(self, record) -> None:
        pass

    def diagnostics(self) -> list:
        return []

    def close(self) -> None:
        pass

    def flight_clock(self):
        if self.t_s is None:
            return None
        for start_s, sequence in self.rests:
            if self.swap == "at_once" or start_s <= self.t_s:
                self.flying = max(self.flying, sequence)
        return (self.t_s, self.flying, 0.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=320.0, help="mission duration T, s")
    parser.add_argument("--flight-from", type=float, default=1.0, help="mission time the flight clock starts, s")
    parser.add_argument("--speed", type=float, default=1.5, help="UE walking speed, m/s")
    parser.add_argument("--swap", choices=("at_switch", "at_once"), default="at_switch",
                        help="when the flight takes a rest over: at its switch time, or as soon as it is published")
    parser.add_argument("--flies", choices=("latest", "first"), default="latest",
                        help="the plan the flight flies when its clock starts: the newest, or plan 1 (a vehicle "
                             "started on the first plan, the later whole plans not uploaded while it runs up)")
    parser.add_argument("--domain", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "87")))
    parser.add_argument("-p", action="append", default=[], metavar="NAME:=VALUE", help="a planner parameter")
    args = parser.parse_args()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    context = Context()
    rclpy.init(context=context, domain_id=args.domain, signal_handler_options=SignalHandlerOptions.NO)
    overrides = [Parameter("mission_start_time", value=START_S), Parameter("duration", value=args.duration)]
    for item in args.p:
        name, value = item.split(":=")
        overrides.append(Parameter(name, value=float(value)))
    flights: list[Flight] = []
    node = PlannerNode(adapters=[lambda n: flights.append(Flight(n, args.swap)) or flights[-1]], context=context,
                       parameter_overrides=overrides)
    probe = Node("bench_replan_stream", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(probe)
    events: list = []
    node.plan_listeners.append(events.append)
    mbs_pub = probe.create_publisher(PoseArray, MBS_LAYOUT_TOPIC, LATCHED_QOS)
    state_pub = probe.create_publisher(PointCloud2, UE_STATE_TOPIC, LATCHED_QOS)
    network = random_waypoint_network(1, 4, 100, DEFAULT_MISSION.area, args.speed)
    mbs_pub.publish(conv.xy_to_pose_array(network.mbs_xy, 30.0, "map", 0))
    planning = node._planning  # the node's planning step (read only: its policy's counts, if any)
    calls: list[float] = []  # the node's replan() calls (a plan, a refusal or, with the policy, a decision)
    replan = node.replan

    def counted(*a, **k):
        calls.append(time.monotonic())
        return replan(*a, **k)

    node.replan = counted  # type: ignore[method-assign]

    def progress() -> int:
        return len(calls)

    began = time.perf_counter()
    messages = 0
    gains: list[float] = []
    seen = 0  # the last decision number read
    for t in range(int(args.duration)):
        if t >= args.flight_from and flights[0].t_s is None and node.last_plan is not None:
            # the flight flies the plan the vehicle holds at its start
            flights[0].flying = node.last_plan.sequence if args.flies == "latest" else 1
        flights[0].t_s = float(t) if t >= args.flight_from else None
        xy, v = network.state_at(float(t))
        before = progress()
        state_pub.publish(ue_state_cloud(xy, v, "map", START_NS + t * 1_000_000_000))
        messages += 1
        deadline = time.monotonic() + 5.0
        while progress() == before and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        decision = getattr(planning, "last_decision", None)
        if decision is not None and decision.number != seen:
            seen = decision.number
            if decision.gain is not None:
                gains.append(decision.gain)
    end = time.monotonic() + 0.5
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
    wall = time.perf_counter() - began
    minutes = args.duration / 60.0
    rests = sum(1 for e in events if e.continues)
    print(f"package: {os.path.dirname(uav_cell_planner.__file__)}")
    print(f"T = {args.duration:g} s, ue_state at 1 Hz from t = 0: {messages} messages, flight clock from "
          f"t = {args.flight_from:g} s, rests taken over {args.swap}; {wall:.1f} s wall")
    switches = sorted({start for start, _ in flights[0].rests})
    print(f"replan() calls: {len(calls)}; switch times of the rests published, s: {switches}")
    print(f"plans: {len(events)} ({len(events) / minutes:.1f} a minute), of which rests written in flight: "
          f"{rests} ({rests / minutes:.1f} a minute), whole missions: {len(events) - rests}")
    policy = getattr(planning, "policy", None)
    if policy is not None:
        counts = collections.Counter({k: v for k, v in policy.counts.items() if v})
        print(f"decisions: {policy.decisions}: {dict(counts)}; thresholds min_gain {policy.min_gain:g}, "
              f"min_interval {policy.min_interval_s:g} s")
        if gains:
            quartiles = np.percentile(gains, [0, 25, 50, 75, 100])
            print(f"gain of the rests judged ({len(gains)}): min / quartiles / max "
                  + " / ".join(f"{g:+.4%}" for g in quartiles))
    executor.remove_node(node)
    node.destroy_node()
    probe.destroy_node()
    rclpy.shutdown(context=context)


if __name__ == "__main__":
    main()
