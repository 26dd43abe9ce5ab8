"""Fly scenarios on the shared ArduCopter SITL (default WPNAV acceleration and jerk) with and
without the closed loop; print arrival vs T, position error vs the timed plan at equal times
(median / 95th percentile / max), max speed.

    .venv/bin/python benchmarks/bench_sitl_flight.py [--parallel 2] [--speedup 10] [--only paper-240]

Each case is ``uav-cell-mission --fly --json`` against a fresh SITL (``$ARDUPILOT_SITL`` or
``/opt/sitl/arducopter``); flights are timed by the vehicle's ``time_boot_ms``.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
from sitl_support import running_sitl  # noqa: E402

CASES = {
    "paper-240": ["--random-layout", "--seed", "1", "--mbs", "4", "--ues", "100", "--duration", "240"],
    "paper-320": ["--random-layout", "--seed", "1", "--mbs", "4", "--ues", "100", "--duration", "320"],
    "6mbs-320": ["--random-layout", "--seed", "2", "--mbs", "6", "--ues", "100", "--duration", "320"],
    "grid50-240": ["--random-layout", "--seed", "1", "--mbs", "4", "--ues", "100", "--duration", "240",
                   "--grid-step", "50"],
    "paper-240-raw": ["--random-layout", "--seed", "1", "--mbs", "4", "--ues", "100", "--duration", "240",
                      "--smoothing", "none"],
}


def run(case: str, closed: bool, speedup: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp, running_sitl(Path(tmp), speedup=speedup) as url:
        cmd = [sys.executable, "-m", "uav_cell_planner.cli.mission", *CASES[case], "--url", url, "--fly", "--json"]
        if not closed:
            cmd.append("--open-loop")
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    doc = json.loads(out.stdout) if out.stdout.strip() else {}
    return {"case": case, "closed": closed, "rc": out.returncode, "flight": doc.get("flight"),
            "predicted": doc.get("predicted_arrival_s"),
            "items": doc.get("items"), "error": out.stderr.strip().splitlines()[-1:] if out.returncode else None}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--parallel", type=int, default=2, help="SITLs at once (default 2)")
    parser.add_argument("--speedup", type=int, default=10)
    parser.add_argument("--only", nargs="*", choices=sorted(CASES), help="cases to fly (default all)")
    args = parser.parse_args()
    jobs = [(c, closed) for c in (args.only or CASES) for closed in (True, False)]
    with ThreadPoolExecutor(args.parallel) as pool:
        results = list(pool.map(lambda job: run(*job, args.speedup), jobs))
    print("| case | loop | items | arrival (T) | arrival error | error median / p95 / max, m | max speed, m/s "
          "| predicted arrival (closed loop) |")
    print("|---|---|---|---|---|---|---|---|")
    for r in results:
        f = r["flight"]
        loop = "closed" if r["closed"] else "open"
        if not f:
            print(f"| {r['case']} | {loop} | - | failed (rc {r['rc']}): {r['error']} | | | |")
            continue
        print(f"| {r['case']} | {loop} | {r['items']} | {f['arrival_s']:.1f} s ({f['duration_s']:g} s) | "
              f"{f['arrival_error_pct']:+.2f} % | {f['error_median_m']:.1f} / {f['error_p95_m']:.1f} / "
              f"{f['error_max_m']:.1f} | {f['speed_max_mps']:.1f} | "
              + (f"{r['predicted']:.1f} s ({100 * (r['predicted'] - f['duration_s']) / f['duration_s']:+.2f} %) |"
                 if r["closed"] and r["predicted"] is not None else "|"))


if __name__ == "__main__":
    main()
