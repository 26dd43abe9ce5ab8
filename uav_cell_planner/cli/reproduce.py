"""``uav-cell-reproduce``: the paper's study, its table, its findings and its six figures.

Writes into ``--out``: ``results.csv`` (means over layouts), ``results_per_layout.csv``,
``summary.md`` (table and the paper's findings checked) and the six PNG panels.
Progress goes to stderr; the list of written files to stdout.
"""
from __future__ import annotations

import argparse
import os
import time
from pathlib import Path
from typing import NoReturn, Sequence

from ..core import DEFAULT_MISSION, ScenarioError
from .common import run_cli


class _Parser(argparse.ArgumentParser):
    """argparse with its errors as one stderr line (exit 2) instead of usage + message."""

    def error(self, message: str) -> NoReturn:
        from .common import fail

        fail(message)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="uav-cell-reproduce",
        description="Reproduce the paper's study: capacity and outage against the mission duration T for "
        "PF, sum-rate, 5pSE and Bezier-smoothed PF, over random layouts with 4, 5 and 6 MBSs.",
    )
    parser.add_argument("--out", required=True, help="output directory (created if missing)")
    parser.add_argument("--networks", type=int, default=20, help="random layouts per MBS count (default: 20)")
    parser.add_argument("--workers", type=int, default=None,
                        help="worker processes (default: os.cpu_count(), here %d)" % (os.cpu_count() or 1))
    parser.add_argument("--mbs", type=int, nargs="+", default=[4, 5, 6], metavar="M",
                        help="MBS counts (default: 4 5 6)")
    parser.add_argument("--ues", type=int, default=100, help="UEs per layout (default: 100)")
    parser.add_argument("--t-max", type=float, default=320.0, help="largest duration T, s (default: 320)")
    parser.add_argument("--t-step", type=float, default=None,
                        help=f"step of T, s, a multiple of delta (default: delta = {DEFAULT_MISSION.delta:g})")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Console entry point; returns the exit code (2 on a user error, with one stderr line)."""
    return run_cli(lambda: _run(_parser().parse_args(argv)))


def _run(args: argparse.Namespace) -> int:
    from ..study.figures import write_figures
    from ..study.findings import check_findings
    from ..study.report import summary_markdown, write_per_layout_csv, write_results_csv
    from ..study.sweep import SweepConfig, run_sweep, stderr_progress

    config = SweepConfig(
        mbs_counts=tuple(args.mbs), n_ues=args.ues, networks=args.networks, t_max_s=args.t_max, t_step_s=args.t_step,
    )
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    if workers < 1:
        raise ScenarioError(f"--workers must be >= 1, got {workers}")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ScenarioError(f"--out {str(out)!r} exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ScenarioError(f"cannot create --out {str(out)!r}: {err.strerror}") from None
    began = time.perf_counter()
    durations = config.durations()
    stderr_progress(
        f"sweeping {len(config.mbs_counts) * config.networks} layouts x {durations.size} durations "
        f"({durations[0]:g}-{durations[-1]:g} s) x 4 methods on {workers} worker(s)"
    )
    result = run_sweep(config, workers=workers)
    sweep_s = time.perf_counter() - began
    written = [out / "results.csv", out / "results_per_layout.csv", out / "summary.md"]
    write_results_csv(result, written[0])
    write_per_layout_csv(result, written[1])
    stderr_progress(f"sweep done in {sweep_s:.1f} s; drawing figures")
    written += write_figures(result, out)
    wall_s = time.perf_counter() - began
    written[2].write_text(summary_markdown(result, check_findings(result), wall_s, workers))
    stderr_progress(f"done in {wall_s:.1f} s")
    for path in written:
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
