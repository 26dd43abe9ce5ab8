"""Figures of the MCAP log: cost and size of recording a plan, and data lost by a SIGKILL.

Run: ``.venv/bin/python benchmarks/bench_mcap.py`` (prints figures; not a test).
"""
import os
import resource
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TEST_DIR = Path(__file__).resolve().parent.parent / "test"
#: The recorder the SIGKILL figure kills (a test helper: it lives in test/, not here).
RECORD_FOREVER = TEST_DIR / "mcap_record_forever.py"
sys.path.insert(0, str(TEST_DIR))

from mcap_support import layout_msg, path_msg  # noqa: E402
from uav_cell_planner.core import Mission, Planner, random_layout, sample_times  # noqa: E402
from uav_cell_planner.log import topics as T  # noqa: E402
from uav_cell_planner.ros.cdr import serialize_exact  # noqa: E402
from uav_cell_planner.ros.flight_log.check import check_log  # noqa: E402
from uav_cell_planner.ros.flight_log.planner_log import PlannerLog  # noqa: E402
from uav_cell_planner.log.reader import read_log  # noqa: E402

SCENARIOS = [
    ("paper: 100 UEs, 4 MBSs, 1 km, 100 m grid", Mission(), 4, 100),
    ("1,000 UEs, 20 MBSs, 2 km, 20 m grid", Mission(area=(0, 0, 2000, 2000), grid_step=20.0, goal=(2000, 2000),
                                                      duration=960.0), 20, 1000),
]


def record_cost(tmp: Path) -> None:
    for name, mission, n_mbs, n_ues in SCENARIOS:
        layout = random_layout(1, n_mbs, n_ues, mission.area)
        planner = Planner(mission, layout)
        plan = planner.plan("pf")
        flown = plan.trajectory(sample_times(mission.duration, 1.0))
        start = 10**18
        planned = path_msg(flown, mission.uav_height, start)
        waypoints = path_msg(plan.waypoint_trajectory(), mission.uav_height, start)
        ue, mbs = serialize_exact(layout_msg(layout.ue_xy)), serialize_exact(layout_msg(layout.mbs_xy))
        out = tmp / "bench.mcap"
        log = PlannerLog.open(out)
        log.record_layout(T.UE_LAYOUT, ue, start)
        log.record_layout(T.MBS_LAYOUT, mbs, start)
        times = []
        for i in range(10):
            began = time.perf_counter()
            log.record_plan(plan=plan, planner=planner, planned_path=planned, waypoint_path=waypoints,
                            mission_start_ns=start, output_period_s=1.0, ue_layout=ue, mbs_layout=mbs,
                            log_time_ns=start + i)
            times.append(time.perf_counter() - began)
        log.close()
        began = time.perf_counter()
        ok = check_log(read_log(out)).ok
        check_s = time.perf_counter() - began
        times.sort()
        print(f"{name}: record_plan median {times[5] * 1e3:.1f} ms (inputs, 2 paths of {len(planned.poses)} and "
              f"{len(waypoints.poses)} poses, markers, SIR map); {os.path.getsize(out) / 10 / 1024:.0f} KiB per plan; "
              f"--check of 10 plans {check_s:.2f} s ({'ok' if ok else 'FAILED'})")


def sigkill_loss(tmp: Path, runs: int = 5) -> list[float]:
    """Kill a recorder ``runs`` times; prints and returns how old the newest message on disk was, s."""
    script = RECORD_FOREVER
    gaps = []
    for k in range(runs):
        out = tmp / f"killed{k}.mcap"
        proc = subprocess.Popen([sys.executable, str(script), str(out)], stdout=subprocess.PIPE, text=True,
                                start_new_session=True)
        proc.stdout.readline()
        time.sleep(1.0 + 0.137 * k)
        killed = time.time_ns()
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        last = max(m.log_time_ns for m in read_log(out).messages)
        gaps.append((killed - last) / 1e9)
    print(f"SIGKILL of a recorder writing at 100 Hz: newest message on disk {min(gaps):.2f}..{max(gaps):.2f} s "
          f"older than the kill over {runs} runs (bound 0.5 s + one message)")
    return gaps


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as tmp:
        record_cost(Path(tmp))
        sigkill_loss(Path(tmp))
    print(f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
