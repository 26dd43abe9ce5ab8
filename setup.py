"""ament_python package setup; also a plain pip-installable package."""
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "uav_cell_planner"
HERE = Path(__file__).resolve().parent


def requirements() -> list[str]:
    """Runtime requirements, read from the single pinned list."""
    lines = (HERE / "requirements.txt").read_text().splitlines()
    return [ln.split("#")[0].strip() for ln in lines if ln.split("#")[0].strip()]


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
    # On a ROS machine rosdep provides the ROS parts; pip users get everything.
    install_requires=requirements(),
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
