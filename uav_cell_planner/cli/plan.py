"""``uav-cell-plan``: plan one mission from a scenario file (or a seeded random layout) and report it."""
from __future__ import annotations

import argparse
import json
import sys

from ..core import Plan, Planner, sample_times
from ..study.plots import plot_paths
from .common import add_scenario_arguments, run_cli, scenario_from_args


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="uav-cell-plan",
        description="Plan the UAV trajectory that maximises the network objective summed over the mission "
        "(doc/model.md), smooth it, and report capacity and outage.",
    )
    add_scenario_arguments(parser)
    parser.add_argument("--ue-snapshot-steps", type=_at_least_one, default=1, metavar="R",
                        help="moving UEs: decision steps per snapshot of the UE positions in the rewards "
                        "(default 1: every step, exact; R > 1 computes about 1/R of them, an approximation)")
    parser.add_argument("--ue-cell-stride", type=_at_least_one, default=1, metavar="C",
                        help="moving UEs: grid cells between the knots each UE snapshot's rewards are computed at, "
                        "the others interpolated (default 1: every cell, exact; C > 1 computes about 1/C^2 of them)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    parser.add_argument("--plot", metavar="OUT.png", help="draw the raw and smoothed paths over the SIR heat map")
    return parser


def _at_least_one(text: str) -> int:
    """``--ue-snapshot-steps``, ``--ue-cell-stride``: an integer >= 1 (argparse names the option when it is not)."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return value


def report(planner: Planner, objective: str, smoothing: str, period_steps: int = 1,
           cell_stride: int = 1) -> tuple[dict, Plan]:
    """Plan ``objective`` and evaluate the raw and smoothed paths; the JSON document of the CLI.

    :param period_steps: moving UEs: steps per UE-position snapshot of the rewards (1: exact).
    :param cell_stride: moving UEs: grid cells between the knots of each snapshot (1: exact)."""
    plan = planner.plan(objective, smoothing=smoothing, period_steps=period_steps, cell_stride=cell_stride)
    waypoints = plan.waypoint_trajectory()
    raw = planner.evaluate(waypoints)
    smooth = planner.evaluate(plan.trajectory())
    m = plan.mission
    doc = {
        "objective": objective,
        "objective_value": plan.objective_value,
        "optimal_value": plan.optimal_value,
        "waypoints": plan.waypoints_xy.tolist(),
        "times_s": waypoints.times_s.tolist(),
        "duration_s": m.duration,
        "delta_s": m.delta,
        "n_steps": m.n_steps,
        "capacity": raw.capacity,
        "outage": raw.outage,
        "smoothing": smoothing,
        "smooth_capacity": smooth.capacity,
        "smooth_outage": smooth.outage,
        "plan_seconds": plan.plan_seconds,
        "ue_snapshot_steps": plan.period_steps,
        "ue_cell_stride": plan.cell_stride,
        "grid_points": planner.grid.size,
        "ues": int(planner.layout.ue_xy.shape[0]),
        "mbs": int(planner.layout.mbs_xy.shape[0]),
    }
    return doc, plan


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)

    def body() -> int:
        scenario = scenario_from_args(args)
        planner = Planner(scenario.mission, scenario.layout)
        doc, plan = report(planner, args.objective, args.smoothing, args.ue_snapshot_steps, args.ue_cell_stride)
        if args.plot:
            paths = {"DP waypoints": plan.waypoints_xy}
            if args.smoothing == "bezier":
                dense = plan.trajectory(times_s=sample_times(plan.mission.duration, plan.mission.duration / 400.0))
                paths["Bezier-smoothed"] = dense.xy_m
            plot_paths(planner, paths, args.plot, title=f"{args.objective}, T = {plan.mission.duration:g} s")
        if args.json:
            json.dump(doc, sys.stdout)
            sys.stdout.write("\n")
        else:
            print(_summary(doc, args.plot))
        return 0

    return run_cli(body)


def _summary(doc: dict, plot: str | None) -> str:
    start, goal = doc["waypoints"][0], doc["waypoints"][-1]
    lines = [
        f"objective        {doc['objective']}  J = {doc['objective_value']:.6g}",
        f"mission          {doc['n_steps']} steps of {doc['delta_s']:g} s = {doc['duration_s']:g} s, "
        f"{start} -> {goal} m, {doc['grid_points']} grid points, {doc['mbs']} MBSs, {doc['ues']} UEs",
        f"DP path          capacity {doc['capacity']:.4f} bps/Hz per UE, outage {100 * doc['outage']:.2f} %",
        f"{doc['smoothing']:<16} capacity {doc['smooth_capacity']:.4f} bps/Hz per UE, outage {100 * doc['smooth_outage']:.2f} %",
        f"planning time    {1000 * doc['plan_seconds']:.2f} ms (reward table + DP + smoothing)",
    ]
    if plot:
        lines.append(f"plot             {plot}")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
