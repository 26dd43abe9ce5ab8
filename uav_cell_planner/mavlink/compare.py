"""Is the mission a vehicle reports the one we sent? (:func:`compare_items`, the read-back's rule), and
the :class:`~.mission.MissionItem` of a MISSION_ITEM_INT or float MISSION_ITEM (:func:`item_from_msg`)."""
from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from .mission import MAV_FRAME_MISSION, MissionItem

#: Equivalent frames: an autopilot may report the float-frame name for an _INT frame (ArduPilot does).
_FRAME_CLASS = {
    mavlink.MAV_FRAME_GLOBAL: 0, mavlink.MAV_FRAME_GLOBAL_INT: 0,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT: 3, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: 3,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT: 10, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: 10,
}


def _close(value: float, expected: float, abs_tol: float) -> bool:
    if math.isnan(expected):
        return True  # NaN = "autopilot default": any reported value is that default
    return math.isclose(value, expected, rel_tol=1e-6, abs_tol=abs_tol)


def _f32_step_e7(value_e7: int) -> int:
    """One float32 step, in 1e-7 units, at ``value_e7 / 1e7`` (what a float MISSION_ITEM resolves)."""
    deg = np.float32(value_e7 / 1e7)
    return int(math.ceil(abs(float(np.spacing(deg))) * 1e7)) + 1


def compare_items(sent: Sequence[MissionItem], read: Sequence[MissionItem], home_item: bool = True,
                  float_xy: bool = False) -> str | None:
    """None if ``read`` (reported by the vehicle) is the mission ``sent``, else the first difference.

    Rules: same count; per item same seq, command and autocontinue; frame equal up to the
    float/_INT naming (not compared for items without a position, frame MAV_FRAME_MISSION);
    x, y equal; params and z equal to float32 precision (abs 1e-4, z 1e-3 m), a NaN param of ours
    matching anything; ``current`` is the vehicle's own state and not compared. With
    ``home_item`` only the command of item 0 is compared: the autopilot owns home.

    :param float_xy: the vehicle reported positions in float MISSION_ITEMs (degrees as float32):
        x, y then match within one float32 step of ours (<= 0.42 m at |latitude| 32-64 deg).
    """
    if len(read) != len(sent):
        return f"vehicle holds {len(read)} items, we sent {len(sent)}"
    for ours, theirs in zip(sent, read):
        where = f"item {ours.seq}"
        if theirs.seq != ours.seq or theirs.command != ours.command:
            return f"{where}: vehicle has seq {theirs.seq} command {theirs.command}, we sent command {ours.command}"
        if home_item and ours.seq == 0:
            continue
        if ours.frame != MAV_FRAME_MISSION and _FRAME_CLASS.get(theirs.frame, theirs.frame) != _FRAME_CLASS.get(
                ours.frame, ours.frame):
            return f"{where}: frame {theirs.frame} on the vehicle, we sent {ours.frame}"
        if theirs.autocontinue != ours.autocontinue:
            return f"{where}: autocontinue {theirs.autocontinue} on the vehicle, we sent {ours.autocontinue}"
        if float_xy and ours.frame in _FRAME_CLASS:
            same_xy = all(abs(t - o) <= _f32_step_e7(o) for t, o in ((theirs.x, ours.x), (theirs.y, ours.y)))
        else:
            same_xy = (theirs.x, theirs.y) == (ours.x, ours.y)
        if not same_xy:
            return f"{where}: x, y = {theirs.x}, {theirs.y} on the vehicle, we sent {ours.x}, {ours.y}"
        for name in ("param1", "param2", "param3", "param4"):
            if not _close(getattr(theirs, name), getattr(ours, name), 1e-4):
                return f"{where}: {name} = {getattr(theirs, name)!r} on the vehicle, we sent {getattr(ours, name)!r}"
        if not _close(theirs.z, ours.z, 1e-3):
            return f"{where}: z = {theirs.z!r} on the vehicle, we sent {ours.z!r}"
    return None


def item_from_msg(msg: Any) -> MissionItem:
    """A MissionItem from a MISSION_ITEM_INT, or from a float MISSION_ITEM (degrees -> 1e-7 degrees)."""
    x, y = msg.x, msg.y
    if msg.get_type() == "MISSION_ITEM":
        scale = 1e7 if msg.frame in _FRAME_CLASS else 1.0
        x, y = int(round(x * scale)), int(round(y * scale))
    return MissionItem(seq=msg.seq, frame=msg.frame, command=msg.command, current=msg.current,
                       autocontinue=msg.autocontinue, param1=msg.param1, param2=msg.param2, param3=msg.param3,
                       param4=msg.param4, x=x, y=y, z=msg.z, mission_type=getattr(msg, "mission_type", 0))
