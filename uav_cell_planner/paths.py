"""Where a run's files go: the flight log and the files beside it (no ROS, no I/O).

``<ROS_LOG_DIR or ~/.ros/log>/uav_cell_planner/uav_cell_planner_YYYYmmdd_HHMMSS.mcap`` (UTC) by
default; parameter ``mcap_path`` names another file, or a directory (existing, or ending in
``/``) that gets the timestamped name; the mission files of a run are
``<log base name>_mission.waypoints`` / ``.plan`` next to it.
"""
from __future__ import annotations

import datetime as _dt
import os
from pathlib import Path

#: The node parameter naming the flight log (declared by the MCAP recorder).
MCAP_PATH_PARAMETER = "mcap_path"


def default_log_path(now: _dt.datetime | None = None, directory: str | os.PathLike | None = None) -> Path:
    """``<ROS_LOG_DIR or ~/.ros/log>/uav_cell_planner/uav_cell_planner_YYYYmmdd_HHMMSS.mcap`` (UTC)."""
    now = now or _dt.datetime.now(_dt.timezone.utc)
    base = Path(directory) if directory else Path(os.environ.get("ROS_LOG_DIR") or Path.home() / ".ros" / "log")
    return base / "uav_cell_planner" / f"uav_cell_planner_{now.strftime('%Y%m%d_%H%M%S')}.mcap"


def log_file_for(value: str, default: Path | None = None) -> Path | None:
    """The file an ``mcap_path`` value names (None if empty); a directory gets the timestamped
    name of ``default`` (or of now)."""
    value = value.strip()
    if not value:
        return None
    path = Path(os.path.expanduser(value))
    if value.endswith(("/", os.sep)) or path.is_dir():
        return path / (default or default_log_path()).name
    return path
