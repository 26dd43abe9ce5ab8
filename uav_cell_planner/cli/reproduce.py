"""``uav-cell-reproduce``: the paper's study, its tables with 95 % CIs, its findings and its six figures.

Writes into ``--out``: ``results_per_layout.csv`` (every layout, appended as layouts finish,
with ``sweep.json``, its key: a rerun with the same arguments resumes), ``results.csv``
(means, std and CI half-widths over layouts), ``summary.md`` (tables and the paper's findings
checked) and the six PNG panels. With several UE counts or grid steps, one such directory per
combination under ``--out``. Progress goes to stderr (a bar on a terminal); the list of written
files to stdout.

Engines: the local process pool by default (no scheduler); ``--engine dask`` for a Dask
LocalCluster of ``--workers`` processes on 127.0.0.1; ``--scheduler ADDRESS`` for an existing
Dask scheduler (a dask-jobqueue SLURM/PBS cluster's address works unchanged).
"""
from __future__ import annotations

import argparse
import itertools
import os
import sys
import time
from pathlib import Path
from typing import Any, Sequence

from ..core import DEFAULT_MISSION, ScenarioError
from ..study.engine import ENGINES, make_engine
from ..study.figures import write_figures
from ..study.findings import check_findings
from ..study.report import summary_markdown, write_results_csv
from ..study.store import ResultStore
from ..study.sweep import DESIGNS, METHODS, SweepConfig, run_sweep, stderr_progress
from ..study.sweep_file import load_sweep_file
from .common import OneLineParser, run_cli
from .replan_study import main as replan_main

#: Built-in values of the swept dimensions (the paper's study).
DEFAULTS: dict[str, Any] = {
    "mbs": [4, 5, 6], "ues": [100], "grid_step": [DEFAULT_MISSION.grid_step], "networks": 20, "t_min": None,
    "t_max": 320.0, "t_step": None, "methods": None, "seed_offset": 0, "design": "paired", "mission": {},
}


def _parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="uav-cell-reproduce",
        description="Reproduce the paper's study: capacity and outage against the mission duration T for "
        "PF, sum-rate, 5pSE and Bezier-smoothed PF, over random layouts with 4, 5 and 6 MBSs. The swept "
        "dimensions come from the arguments or a --sweep file (arguments win).",
        epilog="Other studies: 'uav-cell-reproduce replan --help' (replanning with moving UEs) and "
        "'uav-cell-reproduce score-flight --help' (a flown flight from the planner's MCAP log).",
    )
    parser.add_argument("--out", required=True, help="output directory (created if missing; a rerun resumes)")
    parser.add_argument("--sweep", metavar="FILE", help="sweep file (YAML/JSON) with the swept dimensions")
    parser.add_argument("--networks", type=int, help="random layouts per MBS count (default: 20)")
    parser.add_argument("--mbs", type=int, nargs="+", metavar="M", help="MBS counts (default: 4 5 6)")
    parser.add_argument("--ues", type=int, nargs="+", metavar="K",
                        help="UEs per layout; several: one sub-sweep each (default: 100)")
    parser.add_argument("--grid-step", type=float, nargs="+", metavar="M",
                        help=f"decision-grid step, m; several: one sub-sweep each (default: {DEFAULT_MISSION.grid_step:g})")
    parser.add_argument("--t-min", type=float, help="smallest duration T, s (default: the minimum feasible)")
    parser.add_argument("--t-max", type=float, help="largest duration T, s (default: 320)")
    parser.add_argument("--t-step", type=float,
                        help=f"step of T, s, a multiple of delta (default: delta = {DEFAULT_MISSION.delta:g})")
    parser.add_argument("--methods", nargs="+", choices=list(METHODS), help="methods (default: all four)")
    parser.add_argument("--seed-offset", type=int, help="added to every layout seed (default: 0)")
    parser.add_argument("--design", choices=list(DESIGNS),
                        help="paired: same UEs and first MBSs for every MBS count (default); independent: one draw each")
    parser.add_argument("--engine", choices=list(ENGINES), default=None,
                        help="pool: local processes (default); dask: a Dask LocalCluster on 127.0.0.1")
    parser.add_argument("--workers", type=int, default=None,
                        help="worker processes of the pool or LocalCluster (default: os.cpu_count(), here %d)"
                        % (os.cpu_count() or 1))
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="address of an existing Dask scheduler (tcp://host:8786); implies --engine dask")
    parser.add_argument("--fresh", action="store_true", help="discard the results already in --out")
    parser.add_argument("--no-figures", action="store_true", help="write the CSVs and summary only")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point; returns the exit code (2 on a user error, with one stderr line).

    ``uav-cell-reproduce replan ...`` is the moving-UE replanning study (:mod:`.replan_study`);
    ``uav-cell-reproduce score-flight LOG.mcap ...`` scores a flown flight (:mod:`.score_flight`, needs ROS 2).
    """
    args = list(sys.argv[1:] if argv is None else argv)
    if args[:1] == ["replan"]:
        return replan_main(args[1:])
    if args[:1] == ["score-flight"]:
        from .score_flight import main as score_main  # lazy: it decodes ROS messages (rclpy)

        return score_main(args[1:])
    return run_cli(lambda: _run(_parser().parse_args(args)))


def _dimensions(args: argparse.Namespace) -> dict[str, Any]:
    """The swept dimensions: built-in defaults, then the sweep file, then explicit arguments."""
    values = dict(DEFAULTS)
    if args.sweep:
        values.update(load_sweep_file(args.sweep))
    explicit = {
        "mbs": args.mbs, "ues": args.ues, "grid_step": args.grid_step, "networks": args.networks,
        "t_min": args.t_min, "t_max": args.t_max, "t_step": args.t_step, "methods": args.methods,
        "seed_offset": args.seed_offset, "design": args.design,
    }
    values.update({k: v for k, v in explicit.items() if v is not None})
    return values


def _configs(values: dict[str, Any]) -> list[tuple[str, Any]]:
    """``(sub-directory, SweepConfig)`` per (UE count, grid step); ``""`` when there is only one."""
    unknown = sorted(set(values["mission"]) - set(DEFAULT_MISSION.to_dict()))
    if unknown:
        raise ScenarioError(f"sweep file: unknown mission key(s) {', '.join(map(str, unknown))}")
    combos = list(itertools.product(values["ues"], values["grid_step"]))
    if len(set(combos)) != len(combos):
        raise ScenarioError(f"UE counts {values['ues']} and grid steps {values['grid_step']} must be distinct")
    configs = []
    for n_ues, step in combos:
        # One replace, so that the overrides are validated together; the duration is swept (the largest
        # T here only makes the base mission valid, the key leaves it out).
        mission = DEFAULT_MISSION.replace(**{**values["mission"], "grid_step": step, "duration": values["t_max"]})
        config = SweepConfig(
            mbs_counts=tuple(values["mbs"]), n_ues=n_ues, networks=values["networks"], t_max_s=values["t_max"],
            t_step_s=values["t_step"], t_start_s=values["t_min"], mission=mission,
            methods=tuple(values["methods"] or METHODS), seed_offset=values["seed_offset"], design=values["design"],
        )
        configs.append(("" if len(combos) == 1 else f"ues{n_ues}_grid{step:g}m", config))
    return configs


def _run(args: argparse.Namespace) -> int:
    if args.workers is not None and args.workers < 1:
        raise ScenarioError(f"--workers must be >= 1, got {args.workers}")
    if args.scheduler is not None and args.workers is not None:
        raise ScenarioError(f"--workers {args.workers} is for a local pool or cluster; an existing scheduler "
                            f"({args.scheduler}) has its own workers")
    if args.scheduler is not None and args.engine == "pool":
        raise ScenarioError(f"--scheduler {args.scheduler} needs --engine dask, not pool")
    configs = _configs(_dimensions(args))
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ScenarioError(f"--out {str(out)!r} exists and is not a directory")
    for sub, _ in configs:
        try:
            (out / sub).mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise ScenarioError(f"cannot create --out {str(out / sub)!r}: {err.strerror}") from None
    engine = make_engine(args.engine or "pool", args.workers, args.scheduler)
    try:
        written = []
        for sub, config in configs:
            written += _one_sweep(config, out / sub, engine, args.fresh, not args.no_figures)
    finally:
        engine.close()
    for path in written:
        print(path)
    return 0


def _one_sweep(config: Any, out: Path, engine: Any, fresh: bool, figures: bool) -> list[Path]:
    """Run (or resume) one sweep into ``out``; returns the files written."""
    began = time.perf_counter()
    durations = config.durations()
    with ResultStore(out, config, fresh=fresh) as store:
        stderr_progress(
            f"sweeping {config.layouts} layouts ({config.n_ues} UEs, grid {config.mission.grid_step:g} m) x "
            f"{durations.size} durations ({durations[0]:g}-{durations[-1]:g} s) x {len(config.methods)} methods "
            f"on {engine.describe()}; results in {store.path}"
        )
        resumed = len([k for k in store.load() if k[0] in config.mbs_counts and k[1] < config.networks])
        result = run_sweep(config, progress=stderr_progress, engine=engine, store=store, bar=sys.stderr.isatty())
    sweep_s = time.perf_counter() - began
    written = [out / "results.csv", store.path, out / "summary.md"]
    write_results_csv(result, written[0])
    if figures:
        stderr_progress(f"sweep done in {sweep_s:.1f} s; drawing figures")
        written += write_figures(result, out)
    wall_s = time.perf_counter() - began
    written[2].write_text(summary_markdown(result, check_findings(result), wall_s, engine.describe(), resumed))
    stderr_progress(f"done in {wall_s:.1f} s")
    return written


if __name__ == "__main__":
    raise SystemExit(main())
