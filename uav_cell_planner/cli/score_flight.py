"""``uav-cell-reproduce score-flight LOG.mcap``: what a flown flight bought, scored on the true UE motion.

Prints one row per strategy (flown, planned, plan once, replan every k s, ideal switch): mean per-UE
capacity, outage, the objective's J, all against the truth at t_i = i delta, and the gain over plan-once
(doc/study.md, "Scoring a flown flight"). ``--json`` prints the same as JSON. Needs ROS 2 (rclpy and the
message packages) to decode the log's messages.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
from typing import Any, Sequence

from ..core import ScenarioError
from ..core.evaluation import MovingNetwork
from ..core.ue_motion import random_waypoint_network
from ..log import LogReadError, read_log
from ..ros.flight_log.flown import flight_inputs
from ..scenario_file import load_scenario
from ..study.flight_score import FlightInputs, score_flight, score_table, write_flight_figure
from .common import OneLineParser, run_cli

TRUTHS = ("log", "random-waypoint", "scenario")


def _parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="uav-cell-reproduce score-flight",
        description="Score a flown flight from the planner node's MCAP log: the vehicle's logged positions against "
        "the true UE motion, beside the last planned path, plan-once, replan-every-k and an ideal switch.",
    )
    parser.add_argument("log", metavar="LOG.mcap", help="the planner node's MCAP log (mcap_path)")
    parser.add_argument("--every", type=float, default=10.0, metavar="K",
                        help="replan period of the replan-every-k row, s (default: %(default)s)")
    parser.add_argument("--margin", type=float, default=None, metavar="S",
                        help="switch margin of that row, s (default: the log's replan_margin, else 2)")
    parser.add_argument("--truth", choices=TRUTHS, default="log",
                        help="the true UE motion: the log's /ue_state and /ue_layout messages, interpolated between "
                        "clouds (default), a random-waypoint model (--seed, --ue-speed, --ue-pause, --mbs, --ues), or a "
                        "scenario file's layout (--scenario; constant velocity, reflected)")
    parser.add_argument("--scenario", metavar="FILE", help="scenario file of --truth scenario")
    parser.add_argument("--seed", type=int, default=1, help="seed of --truth random-waypoint (default: 1)")
    parser.add_argument("--ue-speed", type=float, default=1.5, metavar="V",
                        help="UE speed of --truth random-waypoint, m/s (default: %(default)s)")
    parser.add_argument("--ue-pause", type=float, default=0.0, metavar="S",
                        help="pause at each destination of --truth random-waypoint, s (default: %(default)s)")
    parser.add_argument("--mbs", type=int, default=None, help="MBSs of --truth random-waypoint (default: the log's)")
    parser.add_argument("--ues", type=int, default=None, help="UEs of --truth random-waypoint (default: the log's)")
    parser.add_argument("--max-gap", type=float, default=2.0, metavar="S",
                        help="how far before t = 0 or after T the logged positions may end, s (default: %(default)s)")
    parser.add_argument("--json", action="store_true", help="print JSON instead of the table")
    parser.add_argument("--plot", metavar="FILE.png", help="also draw the paths and the capacity per step (matplotlib)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point (through ``uav-cell-reproduce score-flight``); returns the exit code (2 on a user error)."""
    return run_cli(lambda: _run(_parser().parse_args(argv)))


def _truth(args: argparse.Namespace, inputs: FlightInputs) -> tuple[MovingNetwork, str]:
    """The true UE motion the arguments name, and its description."""
    if args.truth != "scenario" and args.scenario:
        raise ScenarioError(f"--scenario {args.scenario} needs --truth scenario, not {args.truth}")
    stream, mission = inputs.stream, inputs.mission
    if args.truth == "log":
        if stream is None:
            raise ScenarioError("the log has no UE layout (/ue_state or /ue_layout): name the truth with "
                                "--truth random-waypoint or --truth scenario")
        return stream, (f"the log's UE layouts ({stream.times_s.size} keyframes at t = {stream.times_s[0]:.2f}.."
                        f"{stream.times_s[-1]:.2f} s, {stream.n_ues} UEs; interpolated between clouds, else moved by their velocities)")
    if args.truth == "scenario":
        if not args.scenario:
            raise ScenarioError("--truth scenario needs --scenario FILE")
        layout = load_scenario(args.scenario).layout
        return layout, f"scenario {args.scenario} ({'moving' if layout.is_moving else 'static'} UEs)"
    if not (math.isfinite(args.ue_pause) and args.ue_pause >= 0):
        raise ScenarioError(f"--ue-pause must be a finite number >= 0 s, got {args.ue_pause!r}")
    n_mbs = args.mbs or (stream.mbs_xy.shape[0] if stream is not None else 4)
    n_ues = args.ues or (stream.n_ues if stream is not None else 100)
    model = random_waypoint_network(args.seed, n_mbs, n_ues, mission.area, args.ue_speed, args.ue_pause)
    return model, (f"random waypoint, seed {args.seed}, {n_mbs} MBSs, {n_ues} UEs at {args.ue_speed:g} m/s, pause "
                   f"{args.ue_pause:g} s")


def _run(args: argparse.Namespace) -> int:
    try:
        contents = read_log(args.log)
    except LogReadError as err:
        raise ScenarioError(str(err)) from None
    inputs = flight_inputs(contents)
    if not contents.complete:
        inputs = dataclasses.replace(inputs, notes=(*inputs.notes, f"log {contents.state()}"))
    truth, name = _truth(args, inputs)
    score = score_flight(inputs, truth, name, every_s=args.every, margin_s=args.margin, max_gap_s=args.max_gap)
    if args.json:
        out: dict[str, Any] = {"log": str(args.log), **score.to_json()}
        print(json.dumps(out, indent=2))
    else:
        print("\n".join([f"log: {args.log}", *score_table(score)]))
    if args.plot:
        try:
            write_flight_figure(score, inputs, truth, args.plot)
        except OSError as err:
            raise ScenarioError(f"cannot write --plot {args.plot!r}: {err.strerror or err}") from None
        if not args.json:
            print(f"plot: {args.plot}")
    return 0
