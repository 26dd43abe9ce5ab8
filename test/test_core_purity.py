"""The core is plain numpy: importing and planning pulls in neither ROS nor plotting nor I/O libraries."""
import subprocess
import sys

CODE = """
import sys
from uav_cell_planner.core import Mission, Planner, random_layout
Planner(Mission(), random_layout(1, 4, 10)).plan("pf").trajectory()
banned = [m for m in sys.modules if m.split(".")[0] in {"rclpy", "rosidl_runtime_py", "matplotlib", "yaml", "pymavlink", "mcap", "networkx"}]
print(",".join(sorted(banned)))
"""


def test_core_imports_and_plans_without_ros_or_plotting():
    proc = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, check=True)
    assert proc.stdout.strip() == ""
