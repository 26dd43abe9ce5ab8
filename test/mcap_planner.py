"""The ``planner`` node with the MCAP recorder extension attached (until it is in EXTENSIONS).

Usage: mcap_planner.py --ros-args -p mcap_path:=OUT.mcap [...]; same behaviour as ``planner``.
"""
import functools
import sys

from uav_cell_planner.ros.extensions import EXTENSIONS
from uav_cell_planner.ros.planner_node import PlannerNode
from uav_cell_planner.ros.runner import run_node

RECORDER = "uav_cell_planner.log.node_recorder:attach"

if __name__ == "__main__":
    extensions = EXTENSIONS if RECORDER in EXTENSIONS else (*EXTENSIONS, RECORDER)
    sys.exit(run_node(functools.partial(PlannerNode, extensions=list(extensions)), "planner", sys.argv))
