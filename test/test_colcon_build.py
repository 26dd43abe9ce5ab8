"""Packaging for ROS users: ``colcon build`` of the package gives the install tree ``ros2 run`` expects."""
from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
PACKAGE = "uav_cell_planner"


@pytest.fixture(scope="module")
def install(tmp_path_factory) -> Path:
    colcon = shutil.which("colcon", path=str(BIN))
    if colcon is None:
        pytest.fail(f"colcon not found next to {sys.executable}: pip install -r requirements-dev.txt")
    work = tmp_path_factory.mktemp("colcon")
    env = dict(os.environ, PATH=f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}")
    env.pop("COLCON_HOME", None)
    result = subprocess.run(
        [colcon, "build", "--base-paths", str(REPO), "--build-base", str(work / "build"),
         "--install-base", str(work / "install")],
        cwd=work, env=env, capture_output=True, text=True, timeout=240,
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert f"Finished <<< {PACKAGE}" in result.stdout + result.stderr
    return work / "install"


def test_install_tree_has_the_executables_the_index_marker_and_the_share_files(install):
    prefix = install / PACKAGE  # colcon's default isolated layout
    for name in ("planner", "layout_publisher"):
        exe = prefix / "lib" / PACKAGE / name
        assert exe.is_file() and os.access(exe, os.X_OK), f"{exe} missing or not executable"
    marker = prefix / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE
    assert marker.is_file()
    share = prefix / "share" / PACKAGE
    for rel in ("package.xml", "config/planner.yaml", "launch/planner.launch.py"):
        assert (share / rel).is_file(), f"share/{PACKAGE}/{rel} not installed"
    assert (share / "config" / "planner.yaml").read_text() == (REPO / "config" / "planner.yaml").read_text()
    assert (install / "setup.bash").is_file() or (install / "setup.sh").is_file()


def test_installed_planner_runs_from_the_install_tree(install, ros_domain):
    """The installed script starts and imports the installed package (here: refuses an infeasible deadline)."""
    site = next((install / PACKAGE / "lib").glob("python3*/site-packages"))
    env = dict(os.environ, PYTHONPATH=str(site))
    code = f"import uav_cell_planner.ros.planner_node as m; assert m.__file__.startswith({str(site)!r}), m.__file__"
    imported = subprocess.run([sys.executable, "-c", code], env=env, cwd=install, capture_output=True, text=True,
                              timeout=60)
    assert imported.returncode == 0, imported.stderr
    exe = install / PACKAGE / "lib" / PACKAGE / "planner"
    run = subprocess.run([str(exe), "--ros-args", "-p", "duration:=72.0"], env=env, cwd=install,
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and run.stderr.startswith("planner: error: mission infeasible"), run.stderr


def test_launch_file_starts_both_executables_with_the_params_file():
    """launch/launch_ros are not installable here: check the launch file's structure instead. The
    planner is a managed node: a launch_ros LifecycleNode (issue 11), named as before, with the params file."""
    source = (REPO / "launch" / "planner.launch.py").read_text()
    tree = ast.parse(source)
    functions = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in functions
    imported = {alias.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module == "launch_ros.actions"
                for alias in n.names}
    assert {"Node", "LifecycleNode"} <= imported

    def constant_keywords(call: ast.Call) -> dict[str, object]:
        return {kw.arg: kw.value.value for kw in call.keywords if isinstance(kw.value, ast.Constant)}

    calls = {kind: [constant_keywords(c) | {"parameters": any(kw.arg == "parameters" for kw in c.keywords)}
                    for c in ast.walk(tree) if isinstance(c, ast.Call) and getattr(c.func, "id", "") == kind]
             for kind in ("Node", "LifecycleNode")}
    assert [c["executable"] for c in calls["Node"]] == ["layout_publisher"]
    planner = calls["LifecycleNode"]
    assert len(planner) == 1, planner
    assert {k: planner[0].get(k) for k in ("package", "executable", "name", "namespace", "parameters")} == {
        "package": PACKAGE, "executable": "planner", "name": "uav_cell_planner", "namespace": "", "parameters": True}
    params = next(kw.value for c in ast.walk(tree) if isinstance(c, ast.Call) and getattr(c.func, "id", "") ==
                  "LifecycleNode" for kw in c.keywords if kw.arg == "parameters")
    assert isinstance(params, ast.List) and ast.unparse(params) == "[params_file]"  # the params_file argument
    assert '"planner.yaml"' in source and 'LaunchConfiguration("params_file")' in source
    executables = {"planner", "layout_publisher"}
    setup = (REPO / "setup.py").read_text()
    for name in executables:
        assert f"{name} = uav_cell_planner.ros." in setup
