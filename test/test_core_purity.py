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


def test_frozen_dataclasses_of_the_core_are_never_mutated_after_construction():
    """Issue 20 defect 9: ``Planner.plan_remainder`` set ``flown_at_steps`` and ``plan_seconds`` on a
    frozen RemainderPlan after constructing it (``object.__setattr__``). In the core, ``object.__setattr__``
    is allowed only on ``self`` inside ``__post_init__`` (normalising a field as it is constructed)."""
    import ast
    from pathlib import Path

    import uav_cell_planner.core as core

    offenders = []
    for path in sorted(Path(core.__file__).parent.glob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        inside = {id(n): f.name for f in ast.walk(tree) if isinstance(f, ast.FunctionDef) for n in ast.walk(f)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and ast.unparse(node.func) == "object.__setattr__":
                target = ast.unparse(node.args[0]) if node.args else ""
                if inside.get(id(node)) != "__post_init__" or target != "self":
                    offenders.append(f"{path.name}:{node.lineno}: object.__setattr__({target}, ...) in "
                                     f"{inside.get(id(node), 'module')}")
    assert not offenders, offenders
