"""Pure builders of the log's pictures: layout markers and the SIR heat map (map frame, ENU, metres).

- :func:`layout_markers`: ``visualization_msgs/MarkerArray`` -- a DELETEALL, then one red cylinder
  per MBS (antenna height tall), the UEs as one blue sphere list at UE height, the start (green)
  and goal (orange) at UAV height.
- :func:`sir_map`: ``nav_msgs/OccupancyGrid`` of the downlink SIR a ground UE would get from the
  MBSs alone (no UAV: best MBS serves, all other MBSs interfere), doc/model.md's path loss. Cell value
  ``round(100 * clip((SIR_dB - SIR_MAP_MIN_DB) / (SIR_MAP_MAX_DB - SIR_MAP_MIN_DB), 0, 1))``:
  0 is SIR <= -10 dB (where the UAV is needed most), 100 is SIR >= +30 dB; linear in dB in
  between (0.4 dB per step). Cell (row r, column c) is centred at
  ``(x_min + (c + 0.5) res, y_min + (r + 0.5) res)``.
- :class:`SirMapCache`: the heat map computed once per radio set-up (mission radio fields, area,
  grid step, MBS positions, frame) and re-stamped per plan, since only the stamps change from one
  plan to the next; :func:`restamp_sir_map` does the same to a heat map's CDR bytes. Both
  re-serialise (:func:`~uav_cell_planner.ros.cdr.serialize_exact`): no hand-patched offsets.

The SIR itself is :func:`uav_cell_planner.core.sir_map.mbs_sir_db`, the study's figures' too.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from geometry_msgs.msg import Point
from nav_msgs.msg import OccupancyGrid
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from ...core import Layout, Mission
from ...core.sir_map import mbs_sir_db
from .. import cdr
from ..conversions import time_msg

SIR_MAP_MIN_DB = -10.0
SIR_MAP_MAX_DB = 30.0
#: Largest raster side of the heat map, cells (the resolution grows for large areas).
SIR_MAP_MAX_CELLS = 200


def sir_db_grid(mission: Mission, layout: Layout, resolution_m: float) -> np.ndarray:
    """(rows, cols) SIR in dB of a UE at ``ue_height`` at each cell centre, MBSs only; +inf with one MBS."""
    x_min, y_min, x_max, y_max = mission.area
    cols = max(1, int(np.ceil((x_max - x_min) / resolution_m - 1e-9)))
    rows = max(1, int(np.ceil((y_max - y_min) / resolution_m - 1e-9)))
    xs = x_min + (np.arange(cols) + 0.5) * resolution_m
    ys = y_min + (np.arange(rows) + 0.5) * resolution_m
    return mbs_sir_db(mission, layout.mbs_xy, xs, ys)


def sir_to_cells(sir_db: np.ndarray) -> np.ndarray:
    """OccupancyGrid values 0..100 of SIR values in dB (see the module docstring)."""
    scaled = (np.asarray(sir_db, dtype=np.float64) - SIR_MAP_MIN_DB) / (SIR_MAP_MAX_DB - SIR_MAP_MIN_DB)
    return np.round(100.0 * np.clip(np.nan_to_num(scaled, nan=0.0), 0.0, 1.0)).astype(np.int8)


def map_resolution(mission: Mission) -> float:
    """Heat-map cell size, m: a quarter of the grid step, coarser if the raster would exceed 200 cells."""
    x_min, y_min, x_max, y_max = mission.area
    side = max(x_max - x_min, y_max - y_min)
    return max(mission.grid_step / 4.0, side / SIR_MAP_MAX_CELLS)


def sir_map(mission: Mission, layout: Layout, stamp_ns: int, frame_id: str = "map",
            resolution_m: float | None = None) -> Any:
    """The ``nav_msgs/OccupancyGrid`` SIR heat map (values 0..100, see the module docstring)."""
    res = float(resolution_m or map_resolution(mission))
    cells = sir_to_cells(sir_db_grid(mission, layout, res))
    grid = OccupancyGrid()
    grid.header.frame_id = frame_id
    grid.header.stamp = time_msg(stamp_ns)
    grid.info.map_load_time = time_msg(stamp_ns)
    grid.info.resolution = res
    grid.info.height, grid.info.width = (int(n) for n in cells.shape)
    grid.info.origin.position.x = float(mission.area[0])
    grid.info.origin.position.y = float(mission.area[1])
    grid.info.origin.orientation.w = 1.0
    grid.data = cells.ravel().tolist()
    return grid


def _stamped(grid: OccupancyGrid, stamp_ns: int) -> OccupancyGrid:
    """``grid`` with ``header.stamp`` and ``info.map_load_time`` set to ``stamp_ns`` (ns since the epoch).

    :raises ValueError: the stamp is out of range of ``builtin_interfaces/Time``.
    """
    if not 0 <= int(stamp_ns) // 1_000_000_000 < 2**31:
        raise ValueError(f"stamp must be 0 <= ns < 2**31 s (builtin_interfaces/Time), got {stamp_ns!r} ns")
    grid.header.stamp = time_msg(stamp_ns)
    grid.info.map_load_time = time_msg(stamp_ns)
    return grid


def restamp_sir_map(data: bytes, stamp_ns: int) -> bytes:
    """CDR bytes of a :func:`sir_map` message with ``header.stamp`` and ``info.map_load_time`` set to ``stamp_ns``.

    Byte for byte what ``serialize_exact(sir_map(..., stamp_ns))`` gives (decoded, re-stamped, re-serialised).
    :raises ValueError: ``data`` is not little-endian CDR (encapsulation ``00 01``), or the stamp is
        out of range of ``builtin_interfaces/Time``.
    """
    return cdr.serialize_exact(_stamped(cdr.decode(data, OccupancyGrid), stamp_ns))


class SirMapCache:
    """The SIR heat map, computed once per radio set-up and serialised per plan with that plan's stamps.

    The map depends only on the mission's area, grid step and radio fields and on the MBS
    positions (not on the UEs, start, goal or deadline), so one computation serves every plan of a
    Planner (and of later Planners with the same MBSs). Holds one entry (the newest key) and no
    reference to the Planner, so the planner's reward tables are freed when the node drops it.
    Not thread safe (it re-stamps the one message it holds): :class:`~.planner_log.PlannerLog` locks it.
    """

    def __init__(self) -> None:
        self._key: tuple | None = None
        self._grid: OccupancyGrid | None = None
        #: Number of heat maps computed (not re-stamped), for tests and figures.
        self.computed = 0

    @staticmethod
    def key(mission: Mission, layout: Layout, frame_id: str) -> tuple:
        mbs = np.ascontiguousarray(layout.mbs_xy, dtype=np.float64)
        return (tuple(mission.area), mission.grid_step, mission.mbs_height, mission.ue_height,
                mission.carrier_mhz, mission.mbs_power_dbm, mbs.shape, mbs.tobytes(), frame_id)

    def cdr(self, mission: Mission, layout: Layout, stamp_ns: int, frame_id: str = "map") -> bytes:
        """CDR bytes of ``sir_map(mission, layout, stamp_ns, frame_id)`` (serialized exactly as DDS sends it)."""
        key = self.key(mission, layout, frame_id)
        if self._grid is None or key != self._key:
            self._grid = sir_map(mission, layout, 0, frame_id)
            self._key = key
            self.computed += 1
        return cdr.serialize_exact(_stamped(self._grid, stamp_ns))


def _color(r: float, g: float, b: float, a: float = 1.0) -> Any:
    return ColorRGBA(r=r, g=g, b=b, a=a)


def layout_markers(mission: Mission, layout: Layout, stamp_ns: int, frame_id: str = "map") -> Any:
    """The ``visualization_msgs/MarkerArray`` of MBSs, UEs, start and goal (see the module docstring)."""
    stamp = time_msg(stamp_ns)

    def marker(ns: str, ident: int, kind: int) -> Marker:
        m = Marker(ns=ns, id=ident, type=kind, action=Marker.ADD)
        m.header.frame_id, m.header.stamp = frame_id, stamp
        m.pose.orientation.w = 1.0
        return m

    clear = Marker(action=Marker.DELETEALL)
    clear.header.frame_id, clear.header.stamp = frame_id, stamp
    out = MarkerArray(markers=[clear])
    radius = mission.grid_step * 0.3
    for i, (x, y) in enumerate(layout.mbs_xy):
        m = marker("mbs", i, Marker.CYLINDER)
        m.pose.position.x, m.pose.position.y, m.pose.position.z = float(x), float(y), mission.mbs_height / 2.0
        m.scale.x = m.scale.y = radius
        m.scale.z = mission.mbs_height
        m.color = _color(0.85, 0.1, 0.1)
        out.markers.append(m)
    ues = marker("ues", 0, Marker.SPHERE_LIST)
    ues.scale.x = ues.scale.y = ues.scale.z = mission.grid_step * 0.12
    ues.color = _color(0.1, 0.3, 0.9)
    ues.points = [Point(x=float(x), y=float(y), z=mission.ue_height) for x, y in layout.ue_xy]
    out.markers.append(ues)
    for ident, (ns, xy, rgb) in enumerate(
        (("start", mission.start, (0.1, 0.8, 0.2)), ("goal", mission.goal, (1.0, 0.55, 0.0)))
    ):
        m = marker(ns, ident, Marker.SPHERE)
        m.pose.position.x, m.pose.position.y, m.pose.position.z = float(xy[0]), float(xy[1]), mission.uav_height
        m.scale.x = m.scale.y = m.scale.z = mission.grid_step * 0.4
        m.color = _color(*rgb)
        out.markers.append(m)
    return out
