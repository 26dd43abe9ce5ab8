"""The ``planner`` node (its default adapters: the MCAP recorder, the vehicle link), as a script.

Usage: mcap_planner.py --ros-args -p mcap_path:=OUT.mcap [...]; same behaviour as ``planner``.
"""
import sys

from uav_cell_planner.ros.planner_main import main

if __name__ == "__main__":
    sys.exit(main(sys.argv))
