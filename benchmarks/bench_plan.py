#!/usr/bin/env python3
"""Benchmark of one full plan (Planner construction + reward table + DP + Bezier smoothing), and the DP
against networkx's DAG longest path on the same time-expanded graph.

Run: ``.venv/bin/python benchmarks/bench_plan.py [--quick]``. It prints, per case,

- the median wall time of ``Planner(mission, layout).plan("pf")`` over many repeats;
- its peak memory, measured in a fresh subprocess per case: the process's peak RSS
  (``ru_maxrss``, interpreter and numpy included) before and after one plan, and the
  tracemalloc peak of the plan alone (numpy reports its buffers to tracemalloc);
- for the paper and the medium case: the DP alone (``core.dp.solve`` on the cached
  reward table, broadcast to every step) against ``networkx.dag_longest_path`` on the pruned time-expanded
  graph of ``nx_baseline.py`` (graph construction timed apart), the speed ratio, and
  the relative difference of the optimal values (must be <= 1e-9).

Cases: paper (11 x 11 grid, N = 30, 100 UEs, 4 MBSs), medium (41 x 41 grid at 25 m,
delta = 4 s, N = 60, 100 UEs, 4 MBSs), large (2 km x 2 km at 20 m = 101 x 101 grid,
1,000 UEs, 20 MBSs, T = 600 s, delta = 1.6 s, N = 375). Layout seed 1 everywhere.
Targets: paper < 5 ms; large < 1 s and < 1 GiB; DP >= 50x networkx on paper and medium.
"""
from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

from uav_cell_planner.core import Mission, Planner, available_actions, random_layout  # noqa: E402

#: name -> (mission keyword arguments, MBSs, UEs, plan repeats, networkx repeats or 0).
CASES: dict[str, tuple[dict, int, int, int, int]] = {
    "paper": ({}, 4, 100, 200, 20),
    "medium": ({"grid_step": 25.0, "duration": 240.0, "delta": 4.0}, 4, 100, 30, 5),
    "large": ({"area": (0.0, 0.0, 2000.0, 2000.0), "grid_step": 20.0, "goal": (2000.0, 2000.0),
               "duration": 600.0, "delta": 1.6}, 20, 1000, 7, 0),
}
TARGET_PAPER_S = 5e-3
TARGET_LARGE_S = 1.0
TARGET_LARGE_BYTES = 1 << 30
TARGET_RATIO = 50.0
VALUE_RTOL = 1e-9


def _inputs(case: str) -> tuple[Mission, object]:
    kwargs, n_mbs, n_ues, _, _ = CASES[case]
    mission = Mission(**kwargs)
    return mission, random_layout(1, n_mbs, n_ues, mission.area)


def _max_rss_bytes() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux reports KiB


def child(case: str, repeats: int) -> dict:
    """Measurements of one case, in this (fresh) process: memory first (cold), then time."""
    mission, layout = _inputs(case)
    rss_before = _max_rss_bytes()
    Planner(mission, layout).plan("pf")  # first plan of the process: its peak RSS is the honest one
    rss_after = _max_rss_bytes()
    tracemalloc.start()
    Planner(mission, layout).plan("pf")
    traced_peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    times = []
    for _ in range(repeats):
        began = time.perf_counter()
        Planner(mission, layout).plan("pf")
        times.append(time.perf_counter() - began)
    return {
        "case": case, "points": mission.grid.size, "n_steps": mission.n_steps, "repeats": repeats,
        "median_s": statistics.median(times), "min_s": min(times),
        "rss_before_bytes": rss_before, "rss_peak_bytes": rss_after, "traced_peak_bytes": traced_peak,
    }


def run_child(case: str, repeats: int) -> dict:
    done = subprocess.run([sys.executable, __file__, "--child", case, "--repeats", str(repeats)],
                          capture_output=True, text=True, check=True)
    return json.loads(done.stdout)


def versus_networkx(case: str, repeats: int) -> dict:
    """DP alone against networkx's DAG longest path on the same rewards (PF)."""
    from nx_baseline import build_graph, longest_path_cells

    from uav_cell_planner.core import dp

    mission, layout = _inputs(case)
    reward = Planner(mission, layout).reward_grid("pf")
    grid = mission.grid
    args = (reward, mission.n_steps, grid.cell_of(mission.start, "start"), grid.cell_of(mission.goal, "goal"),
            available_actions(mission))
    every_step = np.broadcast_to(reward, (mission.n_steps + 1,) + reward.shape)  # a view: the one table per step
    dp_times = []
    for _ in range(max(50, 5 * repeats)):
        began = time.perf_counter()
        solution = dp.solve(every_step, *args[2:])
        dp_times.append(time.perf_counter() - began)
    began = time.perf_counter()
    teg = build_graph(*args)
    build_s = time.perf_counter() - began
    nx_times = []
    for _ in range(repeats):
        began = time.perf_counter()
        cells = longest_path_cells(teg)
        nx_times.append(time.perf_counter() - began)
    nx_value = float(reward[cells[:, 1], cells[:, 0]].sum())
    valid = bool(
        (cells[0] == args[2]).all() and (cells[-1] == args[3]).all() and len(cells) == mission.n_steps + 1
        and set(map(tuple, (cells[1:] - cells[:-1]).tolist())) <= set(args[4])
    )
    dp_s, nx_s = statistics.median(dp_times), statistics.median(nx_times)
    return {
        "case": case, "nodes": teg.graph.number_of_nodes(), "edges": teg.graph.number_of_edges(),
        "dp_s": dp_s, "nx_s": nx_s, "build_s": build_s, "ratio": nx_s / dp_s,
        "dp_value": solution.optimal_value, "nx_value": nx_value,
        "rel_diff": abs(nx_value - solution.optimal_value) / max(abs(solution.optimal_value), 1e-300),
        "nx_path_valid": valid,
    }


def _mib(n: int) -> str:
    return f"{n / 2**20:.1f} MiB"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    parser.add_argument("--child", choices=list(CASES), help=argparse.SUPPRESS)
    parser.add_argument("--repeats", type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(child(args.child, args.repeats)))
        return 0
    print(f"python {sys.version.split()[0]}, one fresh process per case; full plan = Planner(...) + plan('pf')")
    ok = True
    print(f"{'case':8} {'points':>7} {'N':>4} {'median':>10} {'min':>10} {'peak RSS':>11} {'RSS before':>11} "
          f"{'traced peak':>12}")
    plans = {}
    for case, (_, _, _, repeats, _) in CASES.items():
        r = run_child(case, max(3, repeats // 10) if args.quick else repeats)
        plans[case] = r
        print(f"{case:8} {r['points']:7d} {r['n_steps']:4d} {r['median_s'] * 1e3:8.2f}ms {r['min_s'] * 1e3:8.2f}ms "
              f"{_mib(r['rss_peak_bytes']):>11} {_mib(r['rss_before_bytes']):>11} {_mib(r['traced_peak_bytes']):>12}")
    print()
    print(f"{'case':8} {'nodes':>7} {'edges':>8} {'DP':>9} {'networkx':>10} {'nx build':>9} {'ratio':>7} "
          f"{'rel. diff of optimum':>21}")
    versus = {}
    for case, (_, _, _, _, nx_repeats) in CASES.items():
        if not nx_repeats:
            continue
        r = versus_networkx(case, max(2, nx_repeats // 4) if args.quick else nx_repeats)
        versus[case] = r
        print(f"{case:8} {r['nodes']:7d} {r['edges']:8d} {r['dp_s'] * 1e3:7.2f}ms {r['nx_s'] * 1e3:8.1f}ms "
              f"{r['build_s'] * 1e3:7.0f}ms {r['ratio']:6.1f}x {r['rel_diff']:21.2e}")
    print()
    checks = [
        ("paper plan < 5 ms", plans["paper"]["median_s"] < TARGET_PAPER_S),
        ("large plan < 1 s", plans["large"]["median_s"] < TARGET_LARGE_S),
        ("large peak RSS < 1 GiB", plans["large"]["rss_peak_bytes"] < TARGET_LARGE_BYTES),
    ]
    for case, r in versus.items():
        checks.append((f"{case}: DP >= {TARGET_RATIO:g}x networkx", r["ratio"] >= TARGET_RATIO))
        checks.append((f"{case}: equal optimum (rel. {VALUE_RTOL:g}) and valid nx path",
                       r["rel_diff"] <= VALUE_RTOL and r["nx_path_valid"]))
    for name, passed in checks:
        ok &= passed
        print(f"{'PASS' if passed else 'MISS'}  {name}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
