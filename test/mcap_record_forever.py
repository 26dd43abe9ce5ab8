"""Records a diagnostics message every 10 ms with the real PlannerLog until killed (SIGKILL test).

Usage: mcap_record_forever.py OUT.mcap [FLUSH_PERIOD_S]. Message i carries key ``seq`` = i and is
logged at ``time.time_ns()``; prints ``recording`` once the first message is on disk.
"""
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from uav_cell_planner.ros.flight_log.planner_log import PlannerLog


def main() -> None:
    flush_period = float(sys.argv[2]) if len(sys.argv) > 2 else 0.5
    log = PlannerLog.open(sys.argv[1], flush_period_s=flush_period)
    seq = 0
    while True:
        seq += 1
        status = DiagnosticStatus(name="uav_cell_planner: recorder test", message="tick")
        status.values = [KeyValue(key="seq", value=str(seq))]
        log.record_diagnostics(DiagnosticArray(status=[status]), time.time_ns())
        if seq == 1:
            log.recorder.flush()
            print("recording", flush=True)
        time.sleep(0.01)


if __name__ == "__main__":
    main()
