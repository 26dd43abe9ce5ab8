"""The study at scale: wall time of the paper's sweep on Dask with 1 and 2 workers, and engine overhead.

Prints, for ``--networks`` layouts per MBS count (default 1,000; 4, 5, 6 MBSs, the paper grid,
31 T x 4 methods per layout):

- wall time of the sweep on a Dask LocalCluster (127.0.0.1, worker processes) with 1 and 2
  workers, layouts/s and the 2-worker speed-up; results are written to the resumable store in
  ``--out/dask{N}`` (so ``uav-cell-reproduce --out --out/dask2 --networks N`` afterwards only
  writes the summary, the figures and the findings of that run);
- the same sweep on the local process pool with ``--pool-networks`` layouts per MBS count
  (default: the same count; 0 skips it) and 2 processes, for the per-layout comparison;
- the per-task overhead of each engine on no-op tasks (``--noop-tasks``, default 2,000):
  wall time / tasks with 2 workers, start-up excluded.

A script that prints figures, not a test; numbers vary with the load of the machine.
"""
from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

from uav_cell_planner.study.engine import DaskEngine, PoolEngine
from uav_cell_planner.study.store import ResultStore
from uav_cell_planner.study.sweep import SweepConfig, run_sweep


def _noop(task: int) -> int:
    """The cheapest task: returns its argument."""
    return task


def _sweep(config: SweepConfig, engine, out: Path) -> float:
    """Wall time of a fresh sweep of ``config`` on ``engine``, results stored in ``out``."""
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    began = time.perf_counter()
    with ResultStore(out, config) as store:
        run_sweep(config, progress=None, engine=engine, store=store, bar=sys.stderr.isatty())
    return time.perf_counter() - began


def _overhead(engine, tasks: int) -> float:
    """Seconds per no-op task (after one warm-up map that starts the workers' pools)."""
    list(engine.map_unordered(_noop, range(4)))
    began = time.perf_counter()
    results = list(engine.map_unordered(_noop, range(tasks)))
    assert sorted(results) == list(range(tasks))
    return (time.perf_counter() - began) / tasks


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--networks", type=int, default=1000, help="layouts per MBS count (default: 1000)")
    parser.add_argument("--pool-networks", type=int, default=None,
                        help="layouts per MBS count of the local-pool run (default: --networks; 0: skip)")
    parser.add_argument("--mbs", type=int, nargs="+", default=[4, 5, 6], help="MBS counts (default: 4 5 6)")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="Dask worker counts (default: 1 2)")
    parser.add_argument("--noop-tasks", type=int, default=2000, help="no-op tasks of the overhead test")
    parser.add_argument("--out", default="out/bench_study_scale", help="where the results stores go")
    args = parser.parse_args()
    out = Path(args.out)
    config = SweepConfig(mbs_counts=tuple(args.mbs), networks=args.networks)
    n_t, n_m = config.durations().size, len(config.methods)
    print(f"sweep: {config.layouts} layouts ({args.networks} per MBS count {args.mbs}) x {n_t} T x {n_m} methods, "
          f"paper grid {config.mission.grid.nx} x {config.mission.grid.ny}")

    walls: dict[int, float] = {}
    for workers in args.workers:
        began = time.perf_counter()
        with DaskEngine(workers=workers) as engine:
            start_s = time.perf_counter() - began
            walls[workers] = _sweep(config, engine, out / f"dask{workers}")
        print(f"dask LocalCluster, {workers} worker(s): {walls[workers]:8.1f} s wall ({config.layouts / walls[workers]:6.1f} "
              f"layouts/s, {walls[workers] / config.layouts * 1e3 * workers:6.1f} ms per layout per worker); "
              f"cluster start {start_s:.1f} s (not included)", flush=True)
    if 1 in walls and 2 in walls:
        print(f"speed-up 1 -> 2 workers: {walls[1] / walls[2]:.2f}x")

    pool_networks = args.networks if args.pool_networks is None else args.pool_networks
    if pool_networks:
        pool_config = SweepConfig(mbs_counts=tuple(args.mbs), networks=pool_networks)
        pool_s = _sweep(pool_config, PoolEngine(2), out / "pool2")
        per_pool = pool_s / pool_config.layouts
        line = (f"local pool, 2 processes, {pool_config.layouts} layouts: {pool_s:8.1f} s wall "
                f"({pool_config.layouts / pool_s:6.1f} layouts/s)")
        if 2 in walls:
            per_dask = walls[2] / config.layouts
            line += f"; Dask minus pool per layout: {(per_dask - per_pool) * 1e3:+.2f} ms ({per_dask / per_pool:.3f}x)"
        print(line)

    with DaskEngine(workers=2) as engine:
        dask_task = _overhead(engine, args.noop_tasks)
    pool_task = _overhead(PoolEngine(2), args.noop_tasks)
    task_ms = f" (a layout task is ~{walls[min(walls)] * min(walls) / config.layouts * 1e3:.0f} ms of one worker)" if walls else ""
    print(f"per-task overhead, {args.noop_tasks} no-op tasks on 2 workers: Dask {dask_task * 1e6:.0f} us, "
          f"local pool {pool_task * 1e6:.0f} us{task_ms}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
