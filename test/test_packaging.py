"""Two kinds of users, one package: install_requires holds only what the package imports at run time.

- pip users (``pip install .``) get the package's own run-time imports, never the ``ros-jazzy-*``
  wheels (an apt-installed ROS must not get them) and never a test-only tool;
- the ROS packages the code imports are ``exec_depend``s of package.xml (rosdep installs them);
- the extras (``plot``: matplotlib; ``study``: dask, distributed, tqdm) are imported only inside functions, so the package works without it.
"""
from __future__ import annotations

import ast
import os
import re
import runpy
import sys
from importlib.metadata import packages_distributions
from pathlib import Path

import pytest
import setuptools

REPO = Path(__file__).resolve().parents[1]
PACKAGE_DIR = REPO / "uav_cell_planner"


def _name(requirement: str) -> str:
    """Normalised distribution name of a requirement line (PEP 503)."""
    return re.sub(r"[-_.]+", "-", re.match(r"[A-Za-z0-9_.-]+", requirement).group(0)).lower()


def _plain_lines(path: Path) -> list[str]:
    """The requirement lines of one requirements file, without ``-r`` includes and comments."""
    lines = (ln.split("#")[0].strip() for ln in path.read_text().splitlines())
    return [ln for ln in lines if ln and not ln.startswith("-")]


@pytest.fixture(scope="module")
def setup_kwargs() -> dict:
    """The keyword arguments setup.py passes to ``setuptools.setup`` (nothing is built)."""
    captured: dict = {}
    mp = pytest.MonkeyPatch()
    mp.setattr(setuptools, "setup", lambda **kw: captured.update(kw))
    mp.chdir(REPO)
    try:
        runpy.run_path(str(REPO / "setup.py"), run_name="__main__")
    finally:
        mp.undo()
    assert captured, "setup.py did not call setuptools.setup"
    return captured


def _ament_packages() -> set[str]:
    """ROS packages in the ament index of this environment (the PyPI wheels) and of AMENT_PREFIX_PATH."""
    prefixes = [sys.prefix, *filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep))]
    found = set()
    for prefix in prefixes:
        index = Path(prefix) / "share" / "ament_index" / "resource_index" / "packages"
        if index.is_dir():
            found |= {p.name for p in index.iterdir()}
    return found


def _imports() -> dict[str, dict[str, bool]]:
    """``{top-level module: {file: imported at module level}}`` over the package's own sources.

    An import inside a function or under ``if TYPE_CHECKING:`` is not at module level.
    """
    found: dict[str, dict[str, bool]] = {}

    def visit(node: ast.AST, rel: str, top: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                visit(child, rel, False)
            elif isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                visit(child, rel, False)
            elif isinstance(child, (ast.Import, ast.ImportFrom)):
                if isinstance(child, ast.ImportFrom) and (child.level or child.module is None):
                    continue
                names = [a.name for a in child.names] if isinstance(child, ast.Import) else [child.module]
                for name in names:
                    files = found.setdefault(name.split(".")[0], {})
                    files[rel] = files.get(rel, False) or top
            else:
                visit(child, rel, top)

    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        visit(ast.parse(path.read_text(), str(path)), str(path.relative_to(REPO)), True)
    return found


def test_install_requires_is_the_runtime_file_and_has_no_ros_wheel_or_test_tool(setup_kwargs):
    runtime = setup_kwargs["install_requires"]
    assert runtime == _plain_lines(REPO / "requirements-runtime.txt")
    extras = [r for reqs in setup_kwargs.get("extras_require", {}).values() for r in reqs]
    assert extras == _plain_lines(REPO / "requirements-plot.txt") + _plain_lines(REPO / "requirements-study.txt")
    names = {_name(r) for r in runtime + extras}
    assert not {n for n in names if n.startswith("ros-")}, names
    test_only = {_name(r) for r in _plain_lines(REPO / "requirements-dev.txt")}
    assert {"mcap-ros2-support", "pytest", "rosdep", "colcon-core"} <= test_only  # what the dev file pins
    assert not names & test_only, f"test-only packages in install_requires/extras: {sorted(names & test_only)}"


def test_every_third_party_import_is_a_runtime_requirement_or_a_lazy_extra(setup_kwargs):
    runtime = {_name(r) for r in setup_kwargs["install_requires"]}
    extras = {_name(r) for reqs in setup_kwargs.get("extras_require", {}).values() for r in reqs}
    ros = _ament_packages()
    assert "rclpy" in ros, "no ament index found: the PyPI ROS wheels or a sourced ROS are needed"
    dists = packages_distributions()
    imported_at_top: set[str] = set()
    for module, files in _imports().items():
        if module in sys.stdlib_module_names or module == "uav_cell_planner" or module in ros:
            continue
        assert module in dists, f"{module} (imported by {sorted(files)}) belongs to no installed distribution"
        names = {_name(d) for d in dists[module]}
        if names & runtime:
            imported_at_top |= names & runtime if any(files.values()) else set()
            continue
        assert names & extras, f"{module} (imported by {sorted(files)}) is neither in install_requires nor an extra"
        eager = sorted(f for f, top in files.items() if top)
        assert not eager, f"extra {module} imported at module level by {eager}: import it inside the function"
    unused = sorted(runtime - imported_at_top)
    assert not unused, f"install_requires that the package does not import at module level: {unused}"


def test_every_ros_package_imported_is_an_exec_depend_of_package_xml():
    declared = set(re.findall(r"<(?:exec_)?depend>([\w-]+)</(?:exec_)?depend>", (REPO / "package.xml").read_text()))
    ros = _ament_packages()
    used = {m for m in _imports() if m in ros}
    assert {"rclpy", "nav_msgs"} <= used
    assert used <= declared, f"ROS packages imported but not declared in package.xml: {sorted(used - declared)}"
