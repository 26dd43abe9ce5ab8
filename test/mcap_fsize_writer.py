"""Records plans into a file capped by RLIMIT_FSIZE (a full disk) and keeps planning after the cap.

Usage: mcap_fsize_writer.py OUT.mcap LIMIT_BYTES. Prints ``disabled: <error>`` when the recorder
gives up and ``planned N`` at the end; must exit 0 (a write failure never stops planning).
"""
import resource
import signal
import sys
import time

from uav_cell_planner.core import Mission, Planner, random_layout
from uav_cell_planner.ros.flight_log.planner_log import PlannerLog

from mcap_support import path_msg


def main() -> None:
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # get EFBIG instead of being killed
    limit = int(sys.argv[2])
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    errors = []
    log = PlannerLog.open(sys.argv[1], on_error=errors.append, flush_period_s=0)
    mission = Mission()
    planner = Planner(mission, random_layout(1, 4, 100, mission.area))
    planned = 0
    for i in range(40):
        plan = planner.plan("pf")
        planned += 1
        log.record_parameters({"i": i, "objective": "pf"}, time.time_ns())
        path = path_msg(plan.waypoint_trajectory(), mission.uav_height, 0)
        log.record_plan(plan=plan, planner=planner, planned_path=path, waypoint_path=path,
                        mission_start_ns=0, output_period_s=1.0, ue_layout=b"u", mbs_layout=b"m",
                        log_time_ns=time.time_ns())
    log.close()
    for err in errors:
        print(f"disabled: {err}")
    print(f"active {log.active}")
    print(f"planned {planned}")


if __name__ == "__main__":
    main()
