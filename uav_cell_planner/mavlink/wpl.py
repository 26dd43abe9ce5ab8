"""QGC WPL 110 plain-text mission files (``.waypoints``), as QGroundControl and Mission Planner read them.

Format: a ``QGC WPL 110`` header line, then one tab-separated line per item::

    seq  current  frame  command  param1  param2  param3  param4  lat/x  lon/y  alt/z  autocontinue

Positions are written in degrees (``x / 1e7``) with 7 decimals, so they read back to the same
1e-7 degree integers; the global _INT frames are written under their float names
(``MAV_FRAME_GLOBAL_RELATIVE_ALT_INT`` as ``MAV_FRAME_GLOBAL_RELATIVE_ALT``), as these files
carry degrees, and read back as the _INT frames of MISSION_ITEM_INT.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

from pymavlink.dialects.v20 import common as mavlink

from .mission import MissionItem

HEADER = "QGC WPL 110"
_TO_FILE = {mavlink.MAV_FRAME_GLOBAL_INT: mavlink.MAV_FRAME_GLOBAL,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT}
_FROM_FILE = {v: k for k, v in _TO_FILE.items()}
#: Frames whose x, y are degrees * 1e7 in MISSION_ITEM_INT (plus their _INT twins).
_GLOBAL = set(_TO_FILE) | set(_FROM_FILE)


def file_frame(frame: int) -> int:
    """The MAV_FRAME a mission file (WPL, QGC ``.plan``) carries for an item's ``frame``.

    Files carry degrees, so the global _INT frames go under their float names.
    """
    return _TO_FILE.get(frame, frame)


def item_frame(frame: int) -> int:
    """The MISSION_ITEM_INT frame of a file's ``frame``: float global frames back to _INT, except
    ``MAV_FRAME_GLOBAL`` (0, the home item's frame), which stays as it is."""
    return frame if frame == mavlink.MAV_FRAME_GLOBAL else _FROM_FILE.get(frame, frame)


def is_global(frame: int) -> bool:
    """Whether x, y of ``frame`` are latitude, longitude (degrees * 1e7 in MISSION_ITEM_INT)."""
    return frame in _GLOBAL


def _num(value: float) -> str:
    return "nan" if math.isnan(value) else repr(float(value))


def format_wpl(items: Sequence[MissionItem]) -> str:
    """The WPL 110 text of ``items`` (MAV_FRAME_GLOBAL home kept as is)."""
    lines = [HEADER]
    for it in items:
        frame = file_frame(it.frame)
        if is_global(it.frame):
            x, y = f"{it.x / 1e7:.7f}", f"{it.y / 1e7:.7f}"
        else:
            x, y = str(it.x), str(it.y)
        fields = [str(it.seq), str(it.current), str(frame), str(it.command), _num(it.param1), _num(it.param2),
                  _num(it.param3), _num(it.param4), x, y, _num(it.z), str(it.autocontinue)]
        lines.append("\t".join(fields))
    return "\n".join(lines) + "\n"


def write_wpl(path: str | Path, items: Sequence[MissionItem]) -> Path:
    """Write ``items`` to ``path`` as a QGC WPL 110 file; returns the path."""
    path = Path(path)
    path.write_text(format_wpl(items))
    return path


def parse_wpl(text: str, source: str = "<text>") -> list[MissionItem]:
    """Items of a WPL 110 text. Global float frames come back as their _INT twins, except frame 0 (home).

    :raises ValueError: not a WPL 110 file, or a malformed line (naming it).
    """
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if not lines or lines[0].strip() != HEADER:
        raise ValueError(f"{source}: first line must be {HEADER!r}, got {lines[0][:40] if lines else ''!r}")
    items = []
    for number, line in enumerate(lines[1:], start=2):
        cols = line.split()
        if len(cols) != 12:
            raise ValueError(f"{source}:{number}: need 12 fields, got {len(cols)}")
        try:
            frame = int(cols[2])
            degrees = is_global(frame)
            x = round(float(cols[8]) * 1e7) if degrees else int(float(cols[8]))
            y = round(float(cols[9]) * 1e7) if degrees else int(float(cols[9]))
            items.append(MissionItem(seq=int(cols[0]), current=int(cols[1]), frame=item_frame(frame),
                                     command=int(cols[3]),
                                     param1=float(cols[4]), param2=float(cols[5]), param3=float(cols[6]),
                                     param4=float(cols[7]), x=x, y=y, z=float(cols[10]),
                                     autocontinue=int(cols[11])))
        except ValueError as err:
            raise ValueError(f"{source}:{number}: {err}") from None
    return items


def read_wpl(path: str | Path) -> list[MissionItem]:
    """Items of the WPL 110 file at ``path``."""
    path = Path(path)
    return parse_wpl(path.read_text(), str(path))
