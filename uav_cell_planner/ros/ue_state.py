"""UE positions and velocities as a ``sensor_msgs/msg/PointCloud2`` (topic ``ue_state``): read and write.

One point per UE, in the order of the layout (row-major over ``height`` x ``width``), with the
fields ``x``, ``y`` (position, m) and ``vx``, ``vy`` (velocity, m/s), map frame (REP 103 ENU:
x east, y north), each a single number (``count`` 1) of any numeric ``PointField`` type; the
planner's publishers write FLOAT64 so that the positions are the scenario's doubles bit for bit
(FLOAT32 would round a position by up to ~30 µm at 1 km and change plans). Other fields
(``z``, ``intensity``, ...) and padding are ignored; the fields may come in any order, either byte
order (``is_bigendian``), with any ``point_step``/``row_step`` that holds them. ``vx``/``vy`` are
optional as a pair: a cloud of ``x``, ``y`` alone is a layout of static UEs.

``header.stamp`` is the ROS time at which the positions hold; **0 means the mission start**
(mission time 0), as in a scenario file. The node plans with the UEs at
:func:`layout_time_s` = (stamp - mission start) s under the motion model of doc/model.md.

:func:`read_ue_state` is numpy over the message fields: the node, ``layout_publisher`` and
``uav-cell-replay --check`` decode a cloud with the same function, so a plan is reproducible
from the recorded bytes.
"""
from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import PointCloud2, PointField

from ..core import ScenarioError

NS_PER_S = 1_000_000_000

#: The fields a UE state cloud is read from: positions (m) and velocities (m/s).
POSITION_FIELDS = ("x", "y")
VELOCITY_FIELDS = ("vx", "vy")
#: sensor_msgs/PointField datatype constants -> numpy type (native byte order chosen per cloud).
POINT_FIELD_TYPES: dict[int, str] = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}
#: PointField.FLOAT64: what :func:`ue_state_cloud` writes.
FLOAT64 = 8


@dataclass(frozen=True, eq=False)
class UeState:
    """A decoded UE state cloud.

    :param xy: (K, 2) positions, m, map frame, float64.
    :param velocity: (K, 2) velocities, m/s (zeros for a cloud without ``vx``/``vy``).
    :param stamp_ns: ``header.stamp``, ns of ROS time (0: the positions hold at the mission start).
    :param has_velocity: the cloud had ``vx``/``vy`` fields.
    """

    xy: np.ndarray
    velocity: np.ndarray
    stamp_ns: int
    has_velocity: bool


def layout_time_s(stamp_ns: int, mission_start_ns: int) -> float:
    """Mission time, s, at which a cloud's positions hold: 0 for stamp 0, else (stamp - start) / 1e9.

    Integer nanoseconds first, one division: the node and ``--check`` get the same double."""
    if int(stamp_ns) == 0:
        return 0.0
    return (int(stamp_ns) - int(mission_start_ns)) / NS_PER_S


def read_ue_state(msg: Any, frame_id: str | None, what: str) -> UeState:
    """The UE positions and velocities of a ``PointCloud2`` (see the module docstring).

    :param msg: a ``sensor_msgs/msg/PointCloud2`` (or any object with its fields).
    :param frame_id: the frame the cloud must be in (the planner's ``frame_id``); None: any.
    :param what: topic name for the error messages.
    :raises ScenarioError: naming the reason: another frame, no ``x``/``y`` field, only one of
        ``vx``/``vy``, a field of count != 1 or unknown type, fields outside ``point_step`` or
        overlapping, a data size that is not ``row_step * height``, no point, a NaN/inf value.
    """
    if frame_id is not None and msg.header.frame_id != frame_id:
        raise ScenarioError(f"{what}: frame_id {msg.header.frame_id!r} is not the planning frame {frame_id!r}")
    stamp_ns = int(msg.header.stamp.sec) * NS_PER_S + int(msg.header.stamp.nanosec)
    width, height, point_step, row_step = int(msg.width), int(msg.height), int(msg.point_step), int(msg.row_step)
    order = ">" if msg.is_bigendian else "<"
    fields, all_names = _fields(msg.fields, what)
    names = [n for n in VELOCITY_FIELDS if n in fields]
    if len(names) == 1:
        raise ScenarioError(f"{what}: field {names[0]!r} without {'vy' if names[0] == 'vx' else 'vx'!r}: "
                            f"velocities need both vx and vy (or neither: static UEs)")
    wanted = POSITION_FIELDS + (VELOCITY_FIELDS if names else ())
    missing = [n for n in POSITION_FIELDS if n not in fields]
    if missing:
        raise ScenarioError(f"{what}: no field {' and '.join(repr(n) for n in missing)} "
                            f"(fields: {', '.join(all_names) or 'none'}); x and y are required")
    spans = sorted((fields[n][0], fields[n][0] + np.dtype(fields[n][1]).itemsize, n) for n in wanted)
    for (_, end, a), (start, _, b) in itertools.pairwise(spans):
        if start < end:
            raise ScenarioError(f"{what}: fields {a!r} and {b!r} overlap")
    if spans[-1][1] > point_step:
        raise ScenarioError(f"{what}: field {spans[-1][2]!r} ends at byte {spans[-1][1]}, beyond point_step "
                            f"{point_step}")
    count = width * height
    if count == 0:
        raise ScenarioError(f"{what}: empty cloud (width {width} x height {height}), at least one UE is required")
    data = memoryview(msg.data).cast("B") if not isinstance(msg.data, (bytes, bytearray)) else msg.data
    if row_step < width * point_step or len(data) != row_step * height:
        raise ScenarioError(f"{what}: {len(data)} data bytes do not fit width {width}, height {height}, "
                            f"point_step {point_step}, row_step {row_step} (need row_step >= width * point_step "
                            f"and row_step * height bytes)")
    dtype = np.dtype({"names": list(wanted), "formats": [order + fields[n][1] for n in wanted],
                      "offsets": [fields[n][0] for n in wanted], "itemsize": point_step})
    points = np.ndarray(shape=(height, width), dtype=dtype, buffer=data, strides=(row_step, point_step)).reshape(-1)
    xy = np.column_stack([points["x"].astype(np.float64), points["y"].astype(np.float64)])
    velocity = (np.column_stack([points["vx"].astype(np.float64), points["vy"].astype(np.float64)]) if names
                else np.zeros_like(xy))
    for label, values in (("position", xy), ("velocity", velocity)):
        bad = ~np.isfinite(values).all(axis=1)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ScenarioError(f"{what}: point {i} has a non-finite {label} {values[i].tolist()}")
    return UeState(np.ascontiguousarray(xy), np.ascontiguousarray(velocity), stamp_ns, bool(names))


def _fields(fields: Sequence[Any], what: str) -> tuple[dict[str, tuple[int, str]], list[str]]:
    """(name -> (offset, numpy type) of the fields this module reads (x, y, vx, vy), every field's name)."""
    out: dict[str, tuple[int, str]] = {}
    seen: list[str] = []
    for field in fields:
        name = str(field.name)
        if name in seen:
            raise ScenarioError(f"{what}: field {name!r} appears twice")
        seen.append(name)
        if name not in POSITION_FIELDS + VELOCITY_FIELDS:
            continue  # z, intensity, ...: not ours
        kind = POINT_FIELD_TYPES.get(int(field.datatype))
        if kind is None:
            raise ScenarioError(f"{what}: field {name!r} has unknown PointField datatype {int(field.datatype)}")
        if int(field.count) != 1:
            raise ScenarioError(f"{what}: field {name!r} has count {int(field.count)}, one number per point expected")
        out[name] = (int(field.offset), kind)
    return out, seen


def ue_state_from_cdr(data: bytes, frame_id: str | None, what: str) -> UeState:
    """:func:`read_ue_state` of a serialized ``PointCloud2`` (bytes that are not one: ScenarioError)."""
    try:
        msg = deserialize_message(bytes(data), PointCloud2)
    except Exception as err:  # noqa: BLE001 (rclpy's RMWError is not exported)
        raise ScenarioError(f"{what}: not a valid sensor_msgs/msg/PointCloud2: {' '.join(str(err).split())[:200]}") \
            from None
    return read_ue_state(msg, frame_id, what)


def ue_state_cloud(xy_m: np.ndarray, velocity_mps: np.ndarray, frame_id: str, stamp_ns: int) -> Any:
    """A ``PointCloud2`` of UEs: FLOAT64 fields x, y, vx, vy (32 bytes a point, little endian), one row.

    :param xy_m: (K, 2) positions, m, map frame. :param velocity_mps: (K, 2) velocities, m/s.
    :param stamp_ns: when the positions hold, ns of ROS time (0: at the mission start).
    """
    xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
    v = np.asarray(velocity_mps, dtype=np.float64).reshape(-1, 2)
    if v.shape != xy.shape:
        raise ValueError(f"{v.shape[0]} velocities for {xy.shape[0]} positions")
    names = POSITION_FIELDS + VELOCITY_FIELDS
    msg = PointCloud2()
    msg.header.frame_id = frame_id
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), NS_PER_S)
    msg.height, msg.width = 1, xy.shape[0]
    msg.fields = [PointField(name=n, offset=8 * i, datatype=FLOAT64, count=1) for i, n in enumerate(names)]
    msg.is_bigendian = False
    msg.point_step = 8 * len(names)
    msg.row_step = msg.point_step * xy.shape[0]
    msg.data = np.ascontiguousarray(np.hstack([xy, v]), dtype="<f8").tobytes()
    msg.is_dense = True
    return msg
