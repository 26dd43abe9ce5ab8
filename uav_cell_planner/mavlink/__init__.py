"""MAVLink adapter of uav_cell_planner (no ROS): geodesy, timed missions, the upload protocol, mission files.

Typical use (see ``doc/mavlink.md``)::

    from uav_cell_planner.mavlink import GeoOrigin, mission_from_plan, upload_mission, write_plan, write_wpl
    built = mission_from_plan(plan, GeoOrigin(47.3977, 8.5456, 488.0), tolerance_m=0.5)
    write_wpl("mission.waypoints", built.items)
    write_plan("mission.plan", built)                                # QGroundControl opens and edits it
    result = upload_mission("udpout:127.0.0.1:14550", built.items)   # result.ok only if verified

One vehicle, start to end (limits, build, upload verified, fly, rests swapped in), is a
:class:`~.session.VehicleSession`: the CLI's ``--fly`` and the planner node's vehicle adapter
(:mod:`uav_cell_planner.ros.adapters.vehicle`, ROS; nothing here imports ROS) both run it. In a
node, ``MissionUploader(url, callback).submit(built.items)`` runs an upload off the executor.
What differs between ArduCopter and PX4 is one :class:`~.autopilot.Autopilot` each, read from
the vehicle's heartbeat (:mod:`.autopilot`).
"""
from .autopilot import ARDUCOPTER, PX4, Autopilot, autopilot_for
from .build import BuildOptions, build_for_plan
from .geodesy import DEFAULT_ORIGIN, GeoOrigin, geodetic_to_map, geodetic_to_map_xy, map_to_geodetic
from .mission import BuiltMission, FlownMission, MissionItem, arrival_times, build_mission, fly, mission_from_plan
from .upload import (MissionTransfer, MissionUploader, Phase, UploadResult, UploadStatus, check_url,
                     compare_items, upload_mission)
from .qgc_plan import QgcPlan, parse_plan, read_plan, write_plan
from .session import UploadReport, VehicleSession
from .wpl import parse_wpl, read_wpl, write_wpl

__all__ = [
    "DEFAULT_ORIGIN", "GeoOrigin", "geodetic_to_map", "geodetic_to_map_xy", "map_to_geodetic", "BuiltMission",
    "FlownMission", "MissionItem", "arrival_times", "build_mission", "fly", "mission_from_plan",
    "MissionTransfer", "MissionUploader", "Phase", "UploadResult", "UploadStatus", "check_url", "compare_items",
    "upload_mission", "parse_wpl", "read_wpl", "write_wpl",
    "QgcPlan", "parse_plan", "read_plan", "write_plan", "BuildOptions", "build_for_plan", "UploadReport",
    "VehicleSession", "ARDUCOPTER", "PX4", "Autopilot", "autopilot_for",
]
