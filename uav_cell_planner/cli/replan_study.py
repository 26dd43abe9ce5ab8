"""``uav-cell-reproduce replan``: what replanning buys with moving UEs (three strategies, doc/study.md).

Writes into ``--out``: ``results_per_layout.csv`` (one row per layout, case, smoothing and strategy),
``summary.md`` (means with 95 % CIs and paired gains) and, unless ``--no-figures``, the PNGs of
:data:`~uav_cell_planner.study.replan.FIGURE_FILES`. Progress on stderr, the written files on stdout.
"""
from __future__ import annotations

import argparse
import os
import time
from pathlib import Path
from typing import Sequence

from ..core import ScenarioError
from ..study.engine import ENGINES, make_engine
from ..study.replan import ReplanStudyConfig, run_replan_study, summary_markdown, write_figures, write_rows
from ..study.sweep import stderr_progress
from .common import OneLineParser, run_cli


def _parser() -> argparse.ArgumentParser:
    d = ReplanStudyConfig()
    parser = OneLineParser(
        prog="uav-cell-reproduce replan",
        description="Moving UEs: plan once at t = 0, replan every k s on the current layout, or plan against the "
        "predicted motion; capacity and outage against the true motion, over random layouts.",
    )
    parser.add_argument("--out", required=True, help="output directory (created if missing)")
    parser.add_argument("--networks", type=int, default=d.networks, help=f"random layouts (default: {d.networks})")
    parser.add_argument("--mbs", type=int, default=d.n_mbs, help=f"MBSs per layout (default: {d.n_mbs})")
    parser.add_argument("--ues", type=int, default=d.n_ues, help=f"UEs per layout (default: {d.n_ues})")
    parser.add_argument("--speeds", type=float, nargs="+", default=list(d.speeds_mps), metavar="V",
                        help="UE speeds of the speed sweep, m/s (default: %(default)s)")
    parser.add_argument("--replan-every", type=float, default=d.replan_every_s, metavar="K",
                        help="replan period of the speed sweep, s (default: %(default)s)")
    parser.add_argument("--periods", type=float, nargs="+", default=list(d.periods_s), metavar="K",
                        help="replan periods of the period sweep, s (default: %(default)s)")
    parser.add_argument("--period-speed", type=float, default=d.period_speed_mps, metavar="V",
                        help="UE speed of the period sweep, m/s (default: %(default)s)")
    parser.add_argument("--margin", type=float, default=d.margin_s, help="switch margin, s (default: %(default)s)")
    parser.add_argument("--seed-offset", type=int, default=0, help="added to every layout seed (default: 0)")
    parser.add_argument("--engine", choices=list(ENGINES), default="pool", help="pool (default) or dask")
    parser.add_argument("--workers", type=int, default=None,
                        help="worker processes (default: os.cpu_count(), here %d)" % (os.cpu_count() or 1))
    parser.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler; implies --engine dask")
    parser.add_argument("--no-figures", action="store_true", help="write the CSV and summary only")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point (through ``uav-cell-reproduce replan``); returns the exit code (2 on a user error)."""
    return run_cli(lambda: _run(_parser().parse_args(argv)))


def _run(args: argparse.Namespace) -> int:
    if args.workers is not None and args.workers < 1:
        raise ScenarioError(f"--workers must be >= 1, got {args.workers}")
    config = ReplanStudyConfig(
        networks=args.networks, n_mbs=args.mbs, n_ues=args.ues, speeds_mps=tuple(args.speeds),
        replan_every_s=args.replan_every, periods_s=tuple(args.periods), period_speed_mps=args.period_speed,
        margin_s=args.margin, seed_offset=args.seed_offset,
    )
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ScenarioError(f"cannot create --out {str(out)!r}: {err.strerror}") from None
    engine = make_engine(args.engine, args.workers, args.scheduler)
    began = time.perf_counter()
    try:
        stderr_progress(f"replan study: {config.networks} layouts x {len(config.cases())} cases x 2 smoothings x "
                        f"3 strategies on {engine.describe()}")
        rows = run_replan_study(config, engine, progress=stderr_progress)
        describe = engine.describe()
    finally:
        engine.close()
    written = [out / "results_per_layout.csv", out / "summary.md"]
    write_rows(rows, written[0])
    if not args.no_figures:
        written += write_figures(config, rows, out)
    written[1].write_text(summary_markdown(config, rows, time.perf_counter() - began, describe))
    for path in written:
        print(path)
    return 0
