#!/usr/bin/env python3
"""Benchmark of replanning in flight (issue 9): the remainder of a mission, and plans against moving UEs.

Run: ``.venv/bin/python benchmarks/bench_replan.py [--quick]``. It prints

1. **Remainder replan, static rewards** (paper and large case): a new layout arrives, its reward table is
   computed once (``precompute``), then ``Planner.replan(previous, now, margin)`` plans the rest from the
   committed state (switch at the first step boundary after ``now + 2 s``; ``now`` = 100 s paper, 240 s
   large). *Before* is what the node could do until now: a whole new plan from L_s, ``Planner(...)`` +
   ``plan("pf")`` (reward table included), which also turned the vehicle back. Median of many warm runs.
2. **Moving UEs, large case**, in a fresh process each (peak RSS honest): the plan against the predicted
   motion (time-varying reward schedule, exact: one UE snapshot per step) from L_s: schedule build, DP and
   smoothing, peak RSS of the process; the same with coarser UE snapshots (``period_steps`` r), and
   with the snapshots computed at every c-th cell only and interpolated (``cell_stride`` c), and the
   loss of each plan's J on the exact schedule; and the remainder replan on the cached schedule.
   *Before* is today's static plan (UEs frozen at t = 0).
3. **networkx on the same time-varying graph**: the DP on a moving layout's schedule, from L_s and for
   the remainder (Bezier rule included), against ``networkx.dag_longest_path`` on its pruned time-expanded graph (``nx_baseline.py``), paper and
   medium case: times, ratio and the relative difference of the optima (<= 1e-9).

Cases: paper (11 x 11 grid, N = 30, 100 UEs, 4 MBSs), medium (41 x 41 at 25 m, delta = 4 s, N = 60),
large (101 x 101 = 10,201 grid points at 20 m, 1,000 UEs, 20 MBSs, T = 600 s, delta = 1.6 s, N = 375).
Moving UEs: every UE at 1.5 m/s (pedestrian) in a random direction (``random_ue_velocities``), layout seed 1.
Targets: remainder replan large < 0.1 s median, paper < 0.5 ms warm; moving UEs large < 1 s and < 1 GiB peak.
"""
from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

import numpy as np  # noqa: E402

from uav_cell_planner.core import (Layout, Mission, Planner, available_actions, random_layout,  # noqa: E402
                                   random_ue_velocities)

#: name -> (mission keyword arguments, MBSs, UEs, replan time now, s).
CASES: dict[str, tuple[dict, int, int, float]] = {
    "paper": ({}, 4, 100, 100.0),
    "medium": ({"grid_step": 25.0, "duration": 240.0, "delta": 4.0}, 4, 100, 100.0),
    "large": ({"area": (0.0, 0.0, 2000.0, 2000.0), "grid_step": 20.0, "goal": (2000.0, 2000.0),
               "duration": 600.0, "delta": 1.6}, 20, 1000, 240.0),
}
MARGIN_S = 2.0
UE_SPEED_MPS = 1.5
TARGET_REPLAN_LARGE_S = 0.1
TARGET_REPLAN_PAPER_S = 0.5e-3
TARGET_MOVING_LARGE_S = 1.0
TARGET_BYTES = 1 << 30
VALUE_RTOL = 1e-9


def _mission(case: str) -> Mission:
    return Mission(**CASES[case][0])


def _layouts(case: str) -> tuple[Layout, Layout]:
    """(the layout of the flying plan, the new layout that triggers the replan)."""
    _, n_mbs, n_ues, _ = CASES[case]
    area = _mission(case).area
    return random_layout(1, n_mbs, n_ues, area), random_layout(2, n_mbs, n_ues, area)


def _moving(case: str, seed: int = 1) -> Layout:
    _, n_mbs, n_ues, _ = CASES[case]
    base = random_layout(seed, n_mbs, n_ues, _mission(case).area)
    return Layout(mbs_xy=base.mbs_xy, ue_xy=base.ue_xy, ue_velocity=random_ue_velocities(seed, n_ues, UE_SPEED_MPS))


def _median(fn, repeats: int) -> tuple[float, float]:
    times = []
    for _ in range(repeats):
        began = time.perf_counter()
        fn()
        times.append(time.perf_counter() - began)
    return statistics.median(times), min(times)


def _max_rss_bytes() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux reports KiB


def remainder_static(case: str, repeats: int) -> dict:
    """Section 1: replan on a new static layout with its table precomputed, against a whole new plan."""
    mission = _mission(case)
    old_layout, new_layout = _layouts(case)
    previous = Planner(mission, old_layout).plan("pf")
    now = CASES[case][3]
    began = time.perf_counter()
    planner = Planner(mission, new_layout)
    planner.precompute(["pf"])
    table_s = time.perf_counter() - began
    planner.replan(previous, now, MARGIN_S)  # warm
    replan_s, replan_min = _median(lambda: planner.replan(previous, now, MARGIN_S), repeats)
    whole_s, _ = _median(lambda: Planner(mission, new_layout).plan("pf"), max(3, repeats // 20))
    cached_s, _ = _median(lambda: planner.plan("pf"), max(3, repeats // 5))
    rest = planner.replan(previous, now, MARGIN_S)
    return {"case": case, "points": mission.grid.size, "n_steps": mission.n_steps, "from_step": rest.from_step,
            "left": mission.n_steps - rest.from_step, "table_s": table_s, "replan_s": replan_s,
            "replan_min_s": replan_min, "whole_s": whole_s, "cached_whole_s": cached_s}


def _plan_moving(mission: Mission, layout: Layout, period: int, stride: int) -> tuple[Planner, object, float, float]:
    """A fresh Planner's plan against the predicted motion from L_s: (planner, plan, schedule s, DP + smoothing s)."""
    began = time.perf_counter()
    planner = Planner(mission, layout)
    planner.precompute_schedule(["pf"], period_steps=period, cell_stride=stride)
    build_s = time.perf_counter() - began
    began = time.perf_counter()
    rest = planner.plan_remainder("pf", from_step=0, from_cell=(0, 0), smoothing="none", period_steps=period,
                                  cell_stride=stride)
    return planner, rest, build_s, time.perf_counter() - began


def moving_child(case: str, period: int, stride: int = 1) -> dict:
    """Section 2, in a fresh process: the plan against the predicted motion with snapshots every ``period``
    steps, computed at every ``stride``-th cell.

    The first (cold) plan gives the peak RSS of the process; with ``period > 1`` three more fresh plans give
    the median times (the exact schedule, ``period == 1``, is built once: it takes minutes).
    """
    mission = _mission(case)
    layout = _moving(case)
    rss_before = _max_rss_bytes()
    planner, rest, build_s, dp_s = _plan_moving(mission, layout, period, stride)
    rss_peak = _max_rss_bytes()
    builds, dps = [build_s], [dp_s]
    exact = (period, stride) == (1, 1)
    for _ in range(0 if exact else 3):
        _, _, b, d = _plan_moving(mission, layout, period, stride)
        builds.append(b)
        dps.append(d)
    sched = planner.schedule(period_steps=period, cell_stride=stride)
    out = {"case": case, "period": period, "stride": stride, "build_s": statistics.median(builds), "dp_s": statistics.median(dps),
           "total_s": statistics.median([b + d for b, d in zip(builds, dps)]), "pairs": sched.computed_pairs,
           "snapshots": sched.n_snapshots, "rss_before_bytes": rss_before, "rss_peak_bytes": rss_peak,
           "cells": rest.cells.tolist()}
    if exact:
        # The remainder replan on the cached exact schedule (the new moving layout is the same motion here).
        previous = planner.plan("pf")
        now = CASES[case][3]
        planner.replan(previous, now, MARGIN_S)
        out["replan_s"], _ = _median(lambda: planner.replan(previous, now, MARGIN_S), 7)
        out["static_plan_s"], _ = _median(lambda: Planner(mission, layout.frozen()).plan("pf"), 3)
        static_cells = Planner(mission, layout.frozen()).plan("pf", smoothing="none").cells
        exact = planner.reward_schedule("pf")
        steps = np.arange(mission.n_steps + 1)
        out["exact_values"] = {"static": float(exact[steps, static_cells[:, 1], static_cells[:, 0]].sum())}
        np.save(_exact_path(case), exact)
    return out


def _exact_path(case: str) -> Path:
    return Path("/tmp") / f"bench_replan_{case}_exact_schedule.npy"


def run_child(*args: str) -> dict:
    done = subprocess.run([sys.executable, __file__, "--child", *args], capture_output=True, text=True, check=True)
    return json.loads(done.stdout)


def versus_networkx(case: str, repeats: int, whole: bool) -> dict:
    """Section 3: the DP on a moving layout's schedule against networkx on the same time-varying graph.

    ``whole``: the mission from L_s (no smoothing rule); else the remainder after the replan of section 1's
    switch, Bezier rule (``s_(i+2)`` near ``Q_1``) included.
    """
    from nx_baseline import build_graph_schedule, longest_path_cells

    from uav_cell_planner.core import dp

    mission = _mission(case)
    planner = Planner(mission, _moving(case, seed=3))
    grid = mission.grid
    goal = grid.cell_of(mission.goal, "goal")
    if whole:
        rewards = np.ascontiguousarray(planner.reward_schedule("pf"))
        args = (rewards, grid.cell_of(mission.start, "start"), goal, available_actions(mission), None)
    else:
        previous = Planner(mission, _layouts(case)[0]).plan("pf")
        rest = planner.replan(previous, CASES[case][3], MARGIN_S)
        i = rest.from_step
        rewards = np.ascontiguousarray(planner.reward_schedule("pf", first_step=i))
        lead = (mission.duration - i * mission.delta) / (mission.n_steps - i)
        q1 = rest.start_xy + lead * rest.start_velocity_mps
        pts = grid.points()
        allowed = {2: (np.hypot(pts[:, 0] - q1[0], pts[:, 1] - q1[1]) <= (mission.v_max + 1e-9) * lead)
                   .reshape(grid.ny, grid.nx)}
        args = (rewards, tuple(rest.cells[0]), goal, available_actions(mission), allowed)
    dp_s, _ = _median(lambda: dp.solve(*args), max(50, 5 * repeats))
    solution = dp.solve(*args)
    began = time.perf_counter()
    teg = build_graph_schedule(*args)
    build_s = time.perf_counter() - began
    nx_s, _ = _median(lambda: longest_path_cells(teg), repeats)
    cells = longest_path_cells(teg)
    nx_value = float(rewards[np.arange(len(cells)), cells[:, 1], cells[:, 0]].sum())
    return {"case": case, "what": "whole" if whole else "remainder", "nodes": teg.graph.number_of_nodes(), "edges": teg.graph.number_of_edges(),
            "dp_s": dp_s, "nx_s": nx_s, "build_s": build_s, "ratio": nx_s / dp_s,
            "rel_diff": abs(nx_value - solution.optimal_value) / max(abs(solution.optimal_value), 1e-300)}


def _mib(n: int) -> str:
    return f"{n / 2**20:.0f} MiB"


def _ms(s: float) -> str:
    return f"{s * 1e3:.2f} ms" if s < 1 else f"{s:.2f} s"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats; no exact (r = 1) large moving-UE run")
    parser.add_argument("--child", nargs=3, metavar=("CASE", "PERIOD", "STRIDE"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(moving_child(args.child[0], int(args.child[1]), int(args.child[2]))))
        return 0
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}; switch = first step boundary after now + "
          f"{MARGIN_S:g} s")
    checks: list[tuple[str, bool]] = []

    print("\n1. remainder replan on a new static layout (reward table precomputed when the layout arrives)")
    print(f"{'case':7} {'points':>7} {'N':>4} {'switch':>7} {'left':>5} {'table':>9} {'replan med':>11} "
          f"{'min':>9} {'before: new plan':>17} {'plan, cached':>13}")
    static = {}
    for case, repeats in (("paper", 300 if args.quick else 2000), ("large", 7 if args.quick else 21)):
        r = static[case] = remainder_static(case, repeats)
        print(f"{case:7} {r['points']:7d} {r['n_steps']:4d} {r['from_step']:7d} {r['left']:5d} {_ms(r['table_s']):>9} "
              f"{_ms(r['replan_s']):>11} {_ms(r['replan_min_s']):>9} {_ms(r['whole_s']):>17} "
              f"{_ms(r['cached_whole_s']):>13}")
    checks.append(("remainder replan, large < 0.1 s median", static["large"]["replan_s"] < TARGET_REPLAN_LARGE_S))
    checks.append(("remainder replan, paper < 0.5 ms warm", static["paper"]["replan_s"] < TARGET_REPLAN_PAPER_S))

    print(f"\n2. moving UEs (all {UE_SPEED_MPS:g} m/s), large case, plan against the predicted motion; fresh process each")
    samplings = [(188, 1), (94, 1), (25, 1), (94, 4), (31, 4), (15, 4), (15, 3)]
    runs = {rc: run_child("large", str(rc[0]), str(rc[1])) for rc in ([] if args.quick else [(1, 1)]) + samplings}
    exact = runs.get((1, 1))
    print(f"{'snapshots every':>16} {'knots every':>11} {'snapshots':>9} {'knots x snaps':>13} {'schedule':>9} "
          f"{'DP+smooth':>10} {'total':>9} {'peak RSS':>9} {'J loss vs exact':>16}")
    schedule = np.load(_exact_path("large")) if exact else None
    steps = np.arange(_mission("large").n_steps + 1)
    losses = {}
    for (p, c), r in runs.items():
        loss = ""
        if schedule is not None:
            cells = np.array(r["cells"])
            value = schedule[steps, cells[:, 1], cells[:, 0]].sum()
            best = schedule[steps, np.array(exact["cells"])[:, 1], np.array(exact["cells"])[:, 0]].sum()
            losses[p, c] = (best - value) / abs(best)
            loss = f"{losses[p, c]:.2e}"
        label = "every step" if p == 1 else f"{p} steps"
        knots = "every cell" if c == 1 else f"{c} cells"
        print(f"{label:>16} {knots:>11} {r['snapshots']:9d} {r['pairs']:13,d} {_ms(r['build_s']):>9} "
              f"{_ms(r['dp_s']):>10} {_ms(r['total_s']):>9} {_mib(r['rss_peak_bytes']):>9} {loss:>16}")
    if exact:
        frozen = exact["exact_values"]["static"]
        best = schedule[steps, np.array(exact["cells"])[:, 1], np.array(exact["cells"])[:, 0]].sum()
        print(f"before: static plan (UEs frozen at t = 0) {_ms(exact['static_plan_s'])}, its J on the true motion "
              f"{(best - frozen) / abs(best):.2e} below the exact optimum")
        print(f"remainder replan on the cached exact schedule (switch at step "
              f"{int(np.ceil((CASES['large'][3] + MARGIN_S) / 1.6))}): {_ms(exact['replan_s'])} median")
        checks.append(("moving UEs, large, exact schedule: plan < 1 s", exact["total_s"] < TARGET_MOVING_LARGE_S))
        checks.append(("moving UEs, large, exact schedule: peak RSS < 1 GiB", exact["rss_peak_bytes"] < TARGET_BYTES))
        checks.append(("moving UEs, large: remainder replan on the cached schedule < 1 s",
                       exact["replan_s"] < TARGET_MOVING_LARGE_S))
    fastest = min(runs.values(), key=lambda r: r["total_s"])
    checks.append((f"moving UEs, large, snapshots every {fastest['period']} steps, knots every {fastest['stride']} "
                   f"cells: plan < 1 s", fastest["total_s"] < TARGET_MOVING_LARGE_S))
    if exact:
        lost_frozen = (best - frozen) / abs(best)
        good = [rc for rc, r in runs.items() if rc != (1, 1) and r["total_s"] < TARGET_MOVING_LARGE_S
                and losses[rc] <= 0.1 * lost_frozen]
        checks.append(("moving UEs, large: an approximate schedule plans in < 1 s and recovers 90 % of what the "
                       f"frozen plan loses ({', '.join(f'r = {p}, c = {c}' for p, c in good) or 'none'})", bool(good)))

    print("\n3. DP on a time-varying schedule (moving UEs) vs networkx's longest path on the same graph")
    print(f"{'case':7} {'plan':10} {'nodes':>8} {'edges':>9} {'DP':>9} {'networkx':>10} {'nx build':>9} {'ratio':>7} "
          f"{'rel. diff of optimum':>21}")
    for case in ("paper", "medium"):
        for whole in (True, False):
            r = versus_networkx(case, 3 if args.quick else 10, whole)
            print(f"{case:7} {r['what']:10} {r['nodes']:8d} {r['edges']:9d} {_ms(r['dp_s']):>9} {_ms(r['nx_s']):>10} "
                  f"{_ms(r['build_s']):>9} {r['ratio']:6.0f}x {r['rel_diff']:21.2e}")
            checks.append((f"{case} {r['what']}: equal optimum to networkx (rel. {VALUE_RTOL:g})",
                           r["rel_diff"] <= VALUE_RTOL))
    print()
    ok = True
    for name, passed in checks:
        ok &= passed
        print(f"{'PASS' if passed else 'MISS'}  {name}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
