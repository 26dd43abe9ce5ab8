"""ament_python package setup; also a plain pip-installable package."""
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "uav_cell_planner"
HERE = Path(__file__).resolve().parent


def requirements(name: str) -> list[str]:
    """The requirements listed in ``name`` (next to this file), the one place of those pins.

    Only plain requirement lines: ``-r`` and other options belong to the pip-only files.
    """
    found = []
    for line in (HERE / name).read_text().splitlines():
        line = line.split("#")[0].strip()
        if line.startswith("-"):
            raise ValueError(f"{name}: setup.py reads plain requirements only, got {line!r}")
        if line:
            found.append(line)
    return found


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
    ],
    include_package_data=True,
    package_data={PACKAGE: ["config/*.yaml"]},
    # What the package imports at run time on any machine; ROS (rclpy, messages) is not here: apt and
    # rosdep provide it on a ROS machine, requirements.txt's PyPI wheels elsewhere (see README).
    install_requires=requirements("requirements-runtime.txt"),
    extras_require={"plot": requirements("requirements-plot.txt"), "study": requirements("requirements-study.txt")},
    zip_safe=True,
    maintainer="uav_cell_planner developers",
    maintainer_email="uav-cell-planner@example.org",
    description="Deadline-constrained UAV trajectory planning for UAV-assisted cellular networks.",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={
        "console_scripts": [
            "planner = uav_cell_planner.ros.entry_points:planner",
            "layout_publisher = uav_cell_planner.ros.entry_points:layout_publisher",
            "uav-cell-plan = uav_cell_planner.cli.plan:main",
            "uav-cell-reproduce = uav_cell_planner.cli.reproduce:main",
            "uav-cell-mission = uav_cell_planner.cli.mission:main",
            "uav-cell-replay = uav_cell_planner.cli.replay:main",
        ],
    },
)
