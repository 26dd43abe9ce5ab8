"""rosdep: every key of package.xml resolves on Ubuntu Noble / ROS 2 Jazzy, with the real ``rosdep``.

The system keys (``python3-numpy``, ``python3-pymavlink-pip``, ...) are resolved by rosdep (PyPI
``rosdep``) against rosdistro's own rule files ``base.yaml`` and ``python.yaml``, read from
``<repo>/../shared/rosdistro`` or ``$UAV_CELL_ROSDISTRO_DIR`` (the test skips without them), offline:
the sources list points at the files and the rosdistro index is an empty local one.

ROS package keys (``rclpy``, ``nav_msgs``, ...) resolve through the Jazzy distribution file, which
those rule files do not hold. Offline, rosdep's own ``--ignore-src`` treats every package on
``AMENT_PREFIX_PATH`` as present: here the PyPI ROS wheels of this environment (``sys.prefix``), on a
ROS machine also ``/opt/ros/jazzy``. Only :data:`ROS_KEYS_NOT_ON_PYPI` may remain besides those.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
RULE_FILES = ("base.yaml", "python.yaml")
#: ROS 2 packages used only by ``launch/planner.launch.py`` that have no PyPI wheel: rosdep resolves
#: them through the Jazzy distribution file (ros-jazzy-launch, ros-jazzy-launch-ros) on a ROS machine.
ROS_KEYS_NOT_ON_PYPI = frozenset({"launch", "launch_ros"})
#: Keys that do not exist (issue 11): rosdep must report each of them, so the check is not vacuous.
KEYS_THAT_DO_NOT_EXIST = ("python3-pymavlink", "python3-mcap", "python3-mcap-ros2-support")
OS_OVERRIDE = "ubuntu:noble"
ROSDISTRO = "jazzy"


def _rule_dir() -> Path:
    return Path(os.environ.get("UAV_CELL_ROSDISTRO_DIR", REPO.parent / "shared" / "rosdistro"))


pytestmark = [
    pytest.mark.skipif(not all((_rule_dir() / f).is_file() for f in RULE_FILES),
                       reason=f"rosdistro rule files not found in {_rule_dir()} (set UAV_CELL_ROSDISTRO_DIR)"),
    pytest.mark.timeout(120),
]


@pytest.fixture(scope="module")
def rosdep(tmp_path_factory):
    """``run(*args)``: the real rosdep with a private ROS_HOME, the shared rule files, and no network."""
    exe = shutil.which("rosdep", path=str(BIN))
    if exe is None:
        pytest.fail(f"rosdep not found next to {sys.executable}: pip install -r requirements-dev.txt")
    work = tmp_path_factory.mktemp("rosdep")
    sources = work / "sources.list.d"
    sources.mkdir()
    (sources / "20-default.list").write_text(
        "".join(f"yaml {(_rule_dir() / f).resolve().as_uri()}\n" for f in RULE_FILES))
    index = work / "index-v4.yaml"  # no distributions: `rosdep update` reads nothing from the network
    index.write_text("type: index\nversion: 4\ndistributions: {}\n")
    prefixes = [sys.prefix, *filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep))]
    env = dict(os.environ, ROS_HOME=str(work / "ros_home"), ROSDEP_SOURCE_PATH=str(sources),
               ROSDISTRO_INDEX_URL=index.as_uri(), ROS_PYTHON_VERSION="3", ROS_DISTRO=ROSDISTRO,
               AMENT_PREFIX_PATH=os.pathsep.join(prefixes))
    env.pop("ROS_PACKAGE_PATH", None)

    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([exe, *args], env=env, cwd=work, capture_output=True, text=True, timeout=60)

    updated = run("update")
    assert updated.returncode == 0, updated.stdout + updated.stderr
    return run


def _resolve(rosdep, keys) -> tuple[dict[str, tuple[str, list[str]]], set[str]]:
    """``({key: (installer, packages)}, {unresolved keys})`` from one ``rosdep resolve`` for Noble/Jazzy."""
    proc = rosdep("resolve", "--os", OS_OVERRIDE, "--rosdistro", ROSDISTRO, *sorted(keys))
    resolved = {}
    for key, installer, packages in re.findall(r"^#ROSDEP\[(.+?)\]\n#(\w+)\n(.*)$", proc.stdout, re.MULTILINE):
        resolved[key] = (installer, packages.split())
    missing = set(re.findall(r"no rosdep rule for '(.+?)'", proc.stderr))
    assert (proc.returncode == 0) == (not missing), proc.stdout + proc.stderr
    return resolved, missing


@pytest.fixture(scope="module")
def package_keys(rosdep, tmp_path_factory) -> set[str]:
    """The keys of package.xml that rosdep still has to install (ROS packages on AMENT_PREFIX_PATH left out)."""
    src = tmp_path_factory.mktemp("src") / "uav_cell_planner"
    src.mkdir()
    shutil.copy(REPO / "package.xml", src / "package.xml")  # only this package, whatever lies in the checkout
    proc = rosdep("keys", "--from-paths", str(src.parent), "--ignore-src", "--rosdistro", ROSDISTRO,
                  "--os", OS_OVERRIDE)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return set(proc.stdout.split())


def test_every_key_of_package_xml_resolves_for_ubuntu_noble(rosdep, package_keys):
    assert "rclpy" not in package_keys, "the ROS wheels' ament index was not seen: check AMENT_PREFIX_PATH"
    system_keys = package_keys - ROS_KEYS_NOT_ON_PYPI
    resolved, missing = _resolve(rosdep, system_keys)
    assert not missing, f"package.xml keys with no rosdep rule for {OS_OVERRIDE}: {sorted(missing)}"
    for key, (installer, packages) in resolved.items():
        assert installer in ("apt", "pip") and packages, f"{key} resolves to {installer} {packages}"
    assert set(resolved) == system_keys


def test_the_runtime_python_libraries_come_with_the_keys(rosdep, package_keys):
    """pymavlink and mcap are pip keys' packages (mcap through mcap-ros2-support, which requires it)."""
    from importlib.metadata import requires

    resolved, _ = _resolve(rosdep, package_keys - ROS_KEYS_NOT_ON_PYPI)
    pip_packages = {p for installer, packages in resolved.values() if installer == "pip" for p in packages}
    assert {"pymavlink", "mcap-ros2-support"} <= pip_packages
    assert any(re.match(r"mcap\b(?!-)", r) for r in requires("mcap-ros2-support") or []), \
        "mcap-ros2-support no longer requires mcap: package.xml needs another way to install mcap"
    apt_packages = {p for installer, packages in resolved.values() if installer == "apt" for p in packages}
    assert {"python3-numpy", "python3-yaml", "python3-pymap3d"} <= apt_packages


def test_ros_keys_left_are_ros_packages_not_rule_file_keys(rosdep):
    """launch / launch_ros come from the distribution file, so the rule files must not know them."""
    declared = (REPO / "package.xml").read_text()
    for key in ROS_KEYS_NOT_ON_PYPI:
        assert f"<exec_depend>{key}</exec_depend>" in declared, f"{key} is listed here but not used"
    _, missing = _resolve(rosdep, ROS_KEYS_NOT_ON_PYPI)
    assert missing == set(ROS_KEYS_NOT_ON_PYPI)


@pytest.mark.parametrize("key", KEYS_THAT_DO_NOT_EXIST)
def test_keys_that_do_not_exist_are_reported(rosdep, key):
    resolved, missing = _resolve(rosdep, [key])
    assert missing == {key} and not resolved
