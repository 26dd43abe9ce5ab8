"""QGroundControl ``.plan`` files (JSON): the mission as QGC users open, edit and upload it.

Format (QGC's "Plan File Format", version 1, with its mission object version 2)::

    {"fileType": "Plan", "version": 1, "groundStation": "uav_cell_planner",
     "mission": {"version": 2, "firmwareType": 3, "vehicleType": 2,
                 "cruiseSpeed": 12.5, "hoverSpeed": 12.5,
                 "plannedHomePosition": [lat_deg, lon_deg, alt_m],
                 "items": [{"type": "SimpleItem", "autoContinue": true, "command": 16, "doJumpId": 1,
                            "frame": 3, "params": [p1, p2, p3, p4, lat_deg, lon_deg, z_m]}, ...]},
     "geoFence": {"version": 2, "circles": [], "polygons": []},
     "rallyPoints": {"version": 2, "points": []}}

- **Home.** QGC keeps home out of ``items``, in ``plannedHomePosition``, and sends it as item 0
  only to ArduPilot. So ``firmwareType`` says whether the mission has a home item: ArduPilot
  (``MAV_AUTOPILOT_ARDUPILOTMEGA`` = 3) when item 0 is home (it becomes ``plannedHomePosition``),
  PX4 (``MAV_AUTOPILOT_PX4`` = 12) when there is none (``plannedHomePosition`` is then the start
  on the ground). Read back, an ArduPilot file gives item 0 again (``MAV_FRAME_GLOBAL``
  ``MAV_CMD_NAV_WAYPOINT``, parameters 0); any other firmware gives no home item.
- **Items** are the MISSION_ITEM_INTs in order; ``doJumpId`` is QGC's sequence number (home is 0,
  so the first item is 1) and ``DO_JUMP``'s param1 names the target by it. ``seq``, ``current``
  (1 on the first item) and ``mission_type`` (0) are not in the file and come back from the order.
- **Frames and positions** as in the WPL file: degrees (``x / 1e7``, read back to the same 1e-7
  degree integers) under the float global frames (``MAV_FRAME_GLOBAL_RELATIVE_ALT_INT`` is written
  ``MAV_FRAME_GLOBAL_RELATIVE_ALT`` = 3), read back as the _INT frames; other frames carry the
  integers x, y as they are.
- **NaN** parameters ("autopilot default", e.g. the yaw of our waypoints) are JSON ``null``, as
  QGC writes and reads them; infinities have no JSON form and are refused.
- ``cruiseSpeed``/``hoverSpeed`` (m/s, only QGC's time estimate before the first speed command)
  are the first ``DO_CHANGE_SPEED``'s speed, else QGC's defaults; ``vehicleType`` is
  ``MAV_TYPE_QUADROTOR`` (2).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from pymavlink.dialects.v20 import common as mavlink

from .geodesy import map_to_geodetic
from .mission import MAV_CMD_DO_CHANGE_SPEED, MAV_CMD_NAV_WAYPOINT, BuiltMission, MissionItem
from .wpl import file_frame, is_global, item_frame

FILE_TYPE = "Plan"
FILE_VERSION = 1
MISSION_VERSION = 2
GEOFENCE_VERSION = 2
RALLY_VERSION = 2
GROUND_STATION = "uav_cell_planner"
#: ``firmwareType`` of a mission whose item 0 is home (QGC sends home as item 0 to ArduPilot only).
FIRMWARE_ARDUPILOT = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
#: ``firmwareType`` of a mission without a home item.
FIRMWARE_PX4 = mavlink.MAV_AUTOPILOT_PX4
#: ``vehicleType``: a multirotor.
VEHICLE_QUADROTOR = mavlink.MAV_TYPE_QUADROTOR
#: QGC's own cruise and hover speeds, m/s, for a mission that commands no speed.
QGC_CRUISE_SPEED_MPS = 15.0
QGC_HOVER_SPEED_MPS = 5.0
MAV_CMD_DO_JUMP = mavlink.MAV_CMD_DO_JUMP


@dataclass(frozen=True)
class QgcPlan:
    """A mission read from a ``.plan`` file.

    :param items: the MISSION_ITEM_INTs as the autopilot gets them, seq 0..n-1 (item 0 is home
        when ``home_item``).
    :param home: ``plannedHomePosition``: latitude, deg; longitude, deg; altitude, m.
    :param firmware_type: MAV_AUTOPILOT of the file (3 ArduPilot, 12 PX4).
    :param vehicle_type: MAV_TYPE of the file.
    :param cruise_speed_mps: QGC's cruise speed, m/s.
    :param hover_speed_mps: QGC's hover speed, m/s.
    """

    items: tuple[MissionItem, ...]
    home: tuple[float, float, float]
    firmware_type: int
    vehicle_type: int
    cruise_speed_mps: float
    hover_speed_mps: float

    @property
    def home_item(self) -> bool:
        """Whether item 0 is home (an ArduPilot file)."""
        return self.firmware_type == FIRMWARE_ARDUPILOT


def _json_number(value: float, what: str) -> float | None:
    """``value`` for JSON: NaN as None (QGC's null); an infinity is a ValueError naming ``what``."""
    if math.isnan(value):
        return None
    if math.isinf(value):
        raise ValueError(f"{what} is {value}: a .plan file carries finite numbers and null (NaN) only")
    return float(value)


def _home_of(items: Sequence[MissionItem]) -> tuple[float, float, float]:
    """``plannedHomePosition`` from home item 0, which must be what a .plan can carry back."""
    if not items:
        raise ValueError("a mission with a home item needs at least item 0")
    home = items[0]
    if home.command != MAV_CMD_NAV_WAYPOINT or home.frame != mavlink.MAV_FRAME_GLOBAL:
        raise ValueError(f"home item 0 must be MAV_CMD_NAV_WAYPOINT (16) in MAV_FRAME_GLOBAL (0), "
                         f"got command {home.command} in frame {home.frame}")
    params = [home.param1, home.param2, home.param3, home.param4]
    if any(p != 0.0 for p in params):
        raise ValueError(f"home item 0 must have params 1-4 = 0 (a .plan keeps only its position), got {params}")
    return home.x / 1e7, home.y / 1e7, float(home.z)


def plan_document(mission: BuiltMission | Sequence[MissionItem], *, home_item: bool | None = None,
                  home: tuple[float, float, float] | None = None,
                  vehicle_type: int = VEHICLE_QUADROTOR) -> dict[str, Any]:
    """The ``.plan`` JSON document of a mission (see the module docstring for the fields).

    :param mission: a :class:`BuiltMission`, or its MISSION_ITEM_INTs (seq 0..n-1, mission type 0).
    :param home_item: for a list of items: whether item 0 is home (default True); a BuiltMission
        knows its own.
    :param home: ``(lat_deg, lon_deg, alt_m)`` for ``plannedHomePosition`` of a mission without a
        home item; default for a BuiltMission: its first waypoint on the ground (origin height).
    :param vehicle_type: MAV_TYPE written as ``vehicleType``.
    :raises ValueError: a home that a .plan cannot carry, a missing home, an item out of sequence,
        an infinite parameter, or a DO_JUMP to no item (each naming the value).
    """
    if isinstance(mission, BuiltMission):
        if home_item is not None:
            raise ValueError(f"home_item={home_item!r} is for a list of items: a BuiltMission has its own")
        items = list(mission.items)
        home_item = mission.home_item
        if home is None and not home_item:
            lat0, lon0, alt0 = map_to_geodetic(mission.nav_xy_m[:1], mission.origin, up_m=0.0)
            home = (float(lat0[0]), float(lon0[0]), float(alt0[0]))
    else:
        items = list(mission)
        home_item = True if home_item is None else home_item
    for index, it in enumerate(items):
        if it.seq != index or it.mission_type != mavlink.MAV_MISSION_TYPE_MISSION:
            raise ValueError(f"item {index} has seq {it.seq} and mission_type {it.mission_type}: "
                             f"expected seq {index} and mission_type 0")
    if home_item:
        if home is not None:
            raise ValueError(f"home={home!r} given for a mission whose item 0 is home")
        home = _home_of(items)
        flown = items[1:]
    elif home is None:
        raise ValueError("a mission without a home item needs home=(lat_deg, lon_deg, alt_m) for plannedHomePosition")
    else:
        flown = items
    first_seq = 1 if home_item else 0  # vehicle seq of the first item in the file, whose doJumpId is 1
    speeds = [it.param2 for it in flown if it.command == MAV_CMD_DO_CHANGE_SPEED and it.param2 > 0]
    json_items = []
    for index, it in enumerate(flown):
        what = f"item {it.seq}"
        p1 = it.param1
        if it.command == MAV_CMD_DO_JUMP:
            if not (math.isfinite(p1) and p1 == int(p1) and first_seq <= p1 < first_seq + len(flown)):
                raise ValueError(f"{what}: DO_JUMP to seq {p1!r}, which is no item of the file "
                                 f"(seq {first_seq}..{first_seq + len(flown) - 1})")
            p1 = p1 - first_seq + 1  # the target's doJumpId
        if is_global(it.frame):
            x, y = it.x / 1e7, it.y / 1e7
        else:
            x, y = it.x, it.y
        params = [_json_number(v, f"{what} param{k}") for k, v in
                  enumerate((p1, it.param2, it.param3, it.param4), start=1)]
        params += [x, y, _json_number(it.z, f"{what} z")]
        json_items.append({"type": "SimpleItem", "autoContinue": bool(it.autocontinue), "command": it.command,
                           "doJumpId": index + 1, "frame": file_frame(it.frame), "params": params})
    lat, lon, alt = (float(v) for v in home)
    for name, value in (("latitude", lat), ("longitude", lon), ("altitude", alt)):
        if not math.isfinite(value):
            raise ValueError(f"home {name} must be a finite number, got {value!r}")
    return {
        "fileType": FILE_TYPE,
        "version": FILE_VERSION,
        "groundStation": GROUND_STATION,
        "mission": {
            "version": MISSION_VERSION,
            "firmwareType": FIRMWARE_ARDUPILOT if home_item else FIRMWARE_PX4,
            "vehicleType": int(vehicle_type),
            "cruiseSpeed": speeds[0] if speeds else QGC_CRUISE_SPEED_MPS,
            "hoverSpeed": speeds[0] if speeds else QGC_HOVER_SPEED_MPS,
            "plannedHomePosition": [lat, lon, alt],
            "items": json_items,
        },
        "geoFence": {"version": GEOFENCE_VERSION, "circles": [], "polygons": []},
        "rallyPoints": {"version": RALLY_VERSION, "points": []},
    }


def format_plan(mission: BuiltMission | Sequence[MissionItem], **options: Any) -> str:
    """The ``.plan`` text of ``mission`` (keys sorted and indented like QGC's); options of :func:`plan_document`."""
    return json.dumps(plan_document(mission, **options), indent=4, sort_keys=True, allow_nan=False) + "\n"


def write_plan(path: str | Path, mission: BuiltMission | Sequence[MissionItem], **options: Any) -> Path:
    """Write ``mission`` to ``path`` as a QGC ``.plan`` file; returns the path. Options of :func:`plan_document`."""
    path = Path(path)
    path.write_text(format_plan(mission, **options))
    return path


def _get(obj: Any, key: str, kind: type | tuple[type, ...], where: str) -> Any:
    """``obj[key]`` of JSON type ``kind``, else a ValueError naming ``where.key`` and what it holds."""
    if not isinstance(obj, dict) or key not in obj:
        raise ValueError(f"{where}: missing key {key!r}")
    value = obj[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):  # JSON true is no number
        raise ValueError(f"{where}.{key}: expected {' or '.join(k.__name__ for k in kinds)}, got {value!r}")
    return value


def _number(value: Any, where: str, allow_null: bool = True) -> float:
    """A JSON number as float (null as NaN when ``allow_null``), else a ValueError naming ``where``."""
    if value is None and allow_null:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where}: expected a number{' or null' if allow_null else ''}, got {value!r}")
    return float(value)


def _integer(value: Any, where: str) -> int:
    """A JSON number that is a whole number, as int, else a ValueError naming ``where``."""
    number = _number(value, where, allow_null=False)
    if number != int(number):
        raise ValueError(f"{where}: expected an integer, got {value!r}")
    return int(number)


def parse_plan(text: str, source: str = "<text>") -> QgcPlan:
    """The mission of a ``.plan`` text (ours or QGC's: unknown keys are ignored).

    :raises ValueError: not JSON, not a Plan of version 1 with a mission of version 2, a complex
        item (survey, ...), or a malformed item; the message names the file and the field.
    """
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f"{source}: not JSON: {err}") from None
    if not isinstance(doc, dict) or doc.get("fileType") != FILE_TYPE:
        got = doc.get("fileType") if isinstance(doc, dict) else type(doc).__name__
        raise ValueError(f"{source}: fileType must be {FILE_TYPE!r}, got {got!r}")
    if _get(doc, "version", int, source) != FILE_VERSION:
        raise ValueError(f"{source}: version must be {FILE_VERSION}, got {doc['version']!r}")
    mission = _get(doc, "mission", dict, source)
    where = f"{source}: mission"
    if _get(mission, "version", int, where) != MISSION_VERSION:
        raise ValueError(f"{where}.version must be {MISSION_VERSION}, got {mission['version']!r}")
    firmware = _get(mission, "firmwareType", int, where)
    vehicle = _get(mission, "vehicleType", int, where) if "vehicleType" in mission else VEHICLE_QUADROTOR
    cruise = _number(mission.get("cruiseSpeed", QGC_CRUISE_SPEED_MPS), f"{where}.cruiseSpeed", allow_null=False)
    hover = _number(mission.get("hoverSpeed", QGC_HOVER_SPEED_MPS), f"{where}.hoverSpeed", allow_null=False)
    home_json = _get(mission, "plannedHomePosition", list, where)
    if len(home_json) != 3:
        raise ValueError(f"{where}.plannedHomePosition: expected [lat, lon, alt], got {home_json!r}")
    lat, lon, alt = (_number(v, f"{where}.plannedHomePosition[{k}]", allow_null=False) for k, v in enumerate(home_json))
    home = (lat, lon, alt)
    home_item = firmware == FIRMWARE_ARDUPILOT
    first_seq = 1 if home_item else 0

    rows: list[dict[str, Any]] = []
    for index, obj in enumerate(_get(mission, "items", list, where)):
        at = f"{where}.items[{index}]"
        kind = _get(obj, "type", str, at)
        if kind != "SimpleItem":
            detail = f" ({obj.get('complexItemType')})" if kind == "ComplexItem" else ""
            raise ValueError(f"{at}: only SimpleItem is supported, got {kind!r}{detail}")
        params = _get(obj, "params", list, at)
        if len(params) != 7:
            raise ValueError(f"{at}.params: expected 7 values, got {len(params)}")
        frame = _integer(_get(obj, "frame", (int, float), at), f"{at}.frame")
        values = [_number(v, f"{at}.params[{k}]") for k, v in enumerate(params[:4])]
        if is_global(frame):
            x = round(_number(params[4], f"{at}.params[4]", allow_null=False) * 1e7)
            y = round(_number(params[5], f"{at}.params[5]", allow_null=False) * 1e7)
        else:
            x, y = _integer(params[4], f"{at}.params[4]"), _integer(params[5], f"{at}.params[5]")
        z = _number(params[6], f"{at}.params[6]")
        jump_id = _integer(obj["doJumpId"], f"{at}.doJumpId") if "doJumpId" in obj else index + 1
        rows.append(dict(frame=item_frame(frame), command=_integer(_get(obj, "command", (int, float), at),
                                                                   f"{at}.command"),
                         autocontinue=int(_get(obj, "autoContinue", bool, at)), param1=values[0],
                         param2=values[1], param3=values[2], param4=values[3], x=x, y=y, z=z, jump_id=jump_id))
    seq_of_jump_id = {row["jump_id"]: index + first_seq for index, row in enumerate(rows)}
    items = []
    if home_item:
        items.append(MissionItem(seq=0, frame=mavlink.MAV_FRAME_GLOBAL, command=MAV_CMD_NAV_WAYPOINT, current=1,
                                 autocontinue=1, param1=0.0, param2=0.0, param3=0.0, param4=0.0,
                                 x=round(home[0] * 1e7), y=round(home[1] * 1e7), z=home[2]))
    for index, row in enumerate(rows):
        jump_id = row.pop("jump_id")
        if row["command"] == MAV_CMD_DO_JUMP:
            target = row["param1"]
            if target not in seq_of_jump_id:
                raise ValueError(f"{where}.items[{index}]: DO_JUMP to doJumpId {target!r}, which no item has "
                                 f"(this one is {jump_id})")
            row["param1"] = float(seq_of_jump_id[target])
        try:
            items.append(MissionItem(seq=len(items), current=int(not items), **row))
        except ValueError as err:
            raise ValueError(f"{where}.items[{index}]: {err}") from None
    return QgcPlan(items=tuple(items), home=home, firmware_type=firmware, vehicle_type=vehicle,
                   cruise_speed_mps=cruise, hover_speed_mps=hover)


def read_plan(path: str | Path) -> QgcPlan:
    """The mission of the ``.plan`` file at ``path`` (see :func:`parse_plan`)."""
    path = Path(path)
    return parse_plan(path.read_text(), str(path))
