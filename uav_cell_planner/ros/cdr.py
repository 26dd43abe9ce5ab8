"""CDR (little-endian, XCDR1 as rmw_fastrtps sends it): the package's one CDR module.

- :func:`serialize_exact`, :func:`cdr_size`: any rclpy message, byte for byte as a DDS publisher
  sends it (see "Exact bytes" below); :func:`decode`: bytes back into a message, little-endian only;
- :func:`encode_path`, :func:`decode_pose_array`: the two big messages of the node, vectorised.

Vectorised. 
Building a ``nav_msgs/Path`` of a few hundred poses as Python message objects and serializing it
costs about 10 ms in rclpy; writing the same bytes with numpy costs about 0.1 ms, and reading the
positions of a ``geometry_msgs/PoseArray`` likewise. The bytes are what ``rclpy.serialization``
produces (``deserialize_message`` gives an equal message, see the tests), except that every padding
byte is zero, so equal paths have equal bytes.

CDR rules used: a 4-byte encapsulation header ``00 01 00 00`` (CDR_LE), then every primitive aligned
to its size relative to the byte after that header; a string is a uint32 length including the NUL,
its bytes and the NUL; a sequence is a uint32 count and its elements.

Exact bytes. ``rclpy.serialization.serialize_message`` returns a buffer as long as Fast CDR's size
*estimate*, which counts alignment for empty 8-byte sequences that is never written: the tail
holds a few uninitialised bytes (e.g. 8 per ``rcl_interfaces/Parameter``), and strict readers such
as ``rosbags`` reject the message; alignment padding is uninitialised too. :func:`serialize_exact`
cuts the buffer to the true XCDR1 size and zeroes the padding (both computed from the message's
``SLOT_TYPES``): the payload a subscriber receives from Fast DDS, byte for byte.
"""
from __future__ import annotations

import struct
import threading
from typing import Any

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from rosidl_parser.definition import (
    AbstractNestedType, AbstractSequence, AbstractString, AbstractWString, Array, BasicType, NamespacedType,
)

ENCAPSULATION = b"\x00\x01\x00\x00"
_HEAD = len(ENCAPSULATION)


class CdrError(ValueError):
    """Bytes that are not a CDR_LE message of the expected type."""


def check_little_endian(data: bytes) -> None:
    """:raises CdrError: ``data`` does not begin with the CDR_LE encapsulation (``00 01``)."""
    if bytes(data[:2]) != ENCAPSULATION[:2]:
        raise CdrError(f"expected little-endian CDR (00 01), got encapsulation {bytes(data[:4]).hex()!r}")


def decode(data: bytes, cls: Any) -> Any:
    """The ``cls`` message of CDR_LE bytes (``rclpy.serialization.deserialize_message``).

    :raises CdrError: not little-endian CDR (rclpy would read other bytes as garbage or fail).
    """
    check_little_endian(data)
    return deserialize_message(data, cls)


def _align(offset: int, size: int) -> int:
    return (offset + size - 1) // size * size


def _string_bytes(text: str) -> bytes:
    return text.encode("utf-8") + b"\x00"


def encode_path(frame_id: str, stamp_ns: int, stamps_ns: np.ndarray, xyz_m: np.ndarray,
                quaternions_xyzw: np.ndarray) -> bytes:
    """Serialized ``nav_msgs/msg/Path``: header (``frame_id``, ``stamp_ns``) and one PoseStamped per row.

    :param stamps_ns: (S,) int ROS time of each pose, ns; every pose gets ``frame_id``.
    :param xyz_m: (S, 3) positions, m. :param quaternions_xyzw: (S, 4) orientations.
    """
    stamps_ns = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
    count = stamps_ns.shape[0]
    frame = _string_bytes(frame_id)
    sec, nsec = np.divmod(stamps_ns, 1_000_000_000)
    doubles = np.hstack([np.asarray(xyz_m, dtype="<f8").reshape(count, 3),
                         np.asarray(quaternions_xyzw, dtype="<f8").reshape(count, 4)])

    # Path.header, then the sequence count (offsets relative to the payload start).
    head_sec, head_nsec = divmod(int(stamp_ns), 1_000_000_000)
    seq_at = _align(12 + len(frame), 4)
    first = seq_at + 4

    def record(start: int) -> tuple[int, int, int]:
        """(offset of the stamp, of the 7 doubles, end) of a PoseStamped starting at ``start``."""
        doubles_at = _align(start + 12 + len(frame), 8)
        return start, doubles_at, doubles_at + 56

    starts = []
    if count:
        _, _, end = record(first)
        starts.append(first)
        # After the first record every record starts 8-aligned, so they all share one layout.
        _, d_rest, e_rest = record(end)
        stride = e_rest - end
        starts.extend(end + stride * np.arange(count - 1))
        total = end + stride * (count - 1)
    else:
        total = first
    buf = np.zeros(_HEAD + total, dtype=np.uint8)
    raw = buf.data
    struct.pack_into("<iII", raw, _HEAD, head_sec, head_nsec, len(frame))
    buf[_HEAD + 12:_HEAD + 12 + len(frame)] = np.frombuffer(frame, dtype=np.uint8)
    struct.pack_into("<I", raw, _HEAD + seq_at, count)
    if count:
        frame_u8 = np.frombuffer(frame, dtype=np.uint8)
        # First record.
        s0, d0, _ = record(first)
        struct.pack_into("<iII", raw, _HEAD + s0, int(sec[0]), int(nsec[0]), len(frame))
        buf[_HEAD + s0 + 12:_HEAD + s0 + 12 + len(frame)] = frame_u8
        buf[_HEAD + d0:_HEAD + d0 + 56] = np.frombuffer(doubles[0].tobytes(), dtype=np.uint8)
        if count > 1:
            base = _HEAD + end
            rest = count - 1
            d_off = d_rest - end

            def column(offset: int, dtype: str, width: int = 1) -> np.ndarray:
                itemsize = np.dtype(dtype).itemsize
                return np.ndarray(shape=(rest, width), dtype=dtype, buffer=raw, offset=base + offset,
                                  strides=(stride, itemsize))

            column(0, "<i4")[:, 0] = sec[1:]
            column(4, "<u4")[:, 0] = nsec[1:]
            column(8, "<u4")[:, 0] = len(frame)
            column(12, "u1", len(frame))[:] = frame_u8
            column(d_off, "<f8", 7)[:] = doubles[1:]
    buf[:_HEAD] = np.frombuffer(ENCAPSULATION, dtype=np.uint8)
    return buf.tobytes()


def decode_pose_array(data: bytes) -> tuple[str, int, np.ndarray]:
    """(frame_id, stamp ns, (n, 3) positions m) of a serialized ``geometry_msgs/msg/PoseArray``.

    :raises CdrError: not CDR_LE, or shorter than its counts say.
    """
    if len(data) < _HEAD + 16 or data[1] != 0x01 or data[0] != 0x00:
        raise CdrError(f"not a little-endian CDR PoseArray ({len(data)} bytes, header {bytes(data[:4]).hex()})")
    payload = memoryview(data)[_HEAD:]
    sec, nsec, length = struct.unpack_from("<iII", payload, 0)
    if length < 1 or 12 + length > len(payload):
        raise CdrError(f"PoseArray frame_id length {length} does not fit in {len(payload)} bytes")
    frame_id = bytes(payload[12:12 + length - 1]).decode("utf-8", errors="replace")
    seq_at = _align(12 + length, 4)
    if seq_at + 4 > len(payload):
        raise CdrError("PoseArray ends before its pose count")
    (count,) = struct.unpack_from("<I", payload, seq_at)
    if count == 0:
        return frame_id, sec * 1_000_000_000 + nsec, np.zeros((0, 3))
    first = _align(seq_at + 4, 8)
    if first + 56 * count > len(payload):
        raise CdrError(f"PoseArray of {count} poses needs {first + 56 * count} bytes, got {len(payload)}")
    poses = np.frombuffer(payload, dtype="<f8", count=7 * count, offset=first).reshape(count, 7)
    return frame_id, sec * 1_000_000_000 + nsec, poses[:, :3].copy()


# --- exact bytes of any message ------------------------------------------------------------------

_SIZES = {
    "boolean": 1, "octet": 1, "char": 1, "uint8": 1, "int8": 1, "wchar": 2, "uint16": 2, "int16": 2,
    "uint32": 4, "int32": 4, "float": 4, "uint64": 8, "int64": 8, "double": 8, "long double": 16,
}


_LOCK = threading.Lock()
_PADS: list[tuple[int, int]] = []  # padding (start, length) found by the last walk (held under _walk)


def _align_pad(pos: int, size: int) -> int:
    """``pos`` aligned to ``min(size, 8)``; the padding is recorded in ``_PADS``."""
    pad = (-pos) % min(size, 8)
    if pad:
        _PADS.append((pos, pad))
    return pos + pad


def _elements(value: Any, item_type: Any, count: int, pos: int) -> int:
    if isinstance(item_type, BasicType):
        size = _SIZES[item_type.typename]
        return _align_pad(pos, size) + size * count if count else pos
    for item in value:
        pos = _field(item, item_type, pos)
    return pos


def _field(value: Any, field_type: Any, pos: int) -> int:
    if isinstance(field_type, BasicType):
        size = _SIZES[field_type.typename]
        return _align_pad(pos, size) + size
    if isinstance(field_type, AbstractString):
        return _align_pad(pos, 4) + 4 + len(value.encode("utf-8")) + 1
    if isinstance(field_type, AbstractWString):
        return _align_pad(pos, 4) + 4 + 2 * len(value.encode("utf-16-le")) // 2
    if isinstance(field_type, NamespacedType):
        return _message(value, pos)
    if isinstance(field_type, Array):
        return _elements(value, field_type.value_type, field_type.size, pos)
    if isinstance(field_type, AbstractSequence):
        return _elements(value, field_type.value_type, len(value), _align_pad(pos, 4) + 4)
    if isinstance(field_type, AbstractNestedType):  # pragma: no cover - every nested kind is handled above
        raise TypeError(f"unsupported nested type {field_type!r}")
    raise TypeError(f"unsupported field type {field_type!r}")


_MISSING = object()
#: (class, start offset mod 8) -> (size, padding relative to the start) of fixed-size message classes,
#: None for classes with strings or sequences. A fixed-size message is laid out the same wherever
#: it starts with the same offset mod 8, so its fields need not be visited again.
_FIXED: dict[tuple[type, int], Any] = {}


def _is_fixed(field_type: Any, default: Any) -> bool:
    if isinstance(field_type, BasicType):
        return True
    if isinstance(field_type, Array):
        return isinstance(field_type.value_type, BasicType)
    if isinstance(field_type, NamespacedType):
        return _fixed_layout(type(default), 0) is not None
    return False


def _fixed_layout(cls: Any, mod: int) -> Any:
    key = (cls, mod)
    found = _FIXED.get(key, _MISSING)
    if found is _MISSING:
        default = cls()
        fields = list(zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES))
        found = None
        if all(_is_fixed(t, getattr(default, n)) for n, t in fields):
            mark = len(_PADS)
            end = mod
            for name, field_type in fields:
                end = _field(getattr(default, name), field_type, end)
            found = (end - mod, tuple((start - mod, length) for start, length in _PADS[mark:]))
            del _PADS[mark:]
        _FIXED[key] = found
    return found


def _message(msg: Any, pos: int) -> int:
    cls = type(msg)
    fixed = _fixed_layout(cls, pos % 8)
    if fixed is not None:
        size, pads = fixed
        _PADS.extend((pos + start, length) for start, length in pads)
        return pos + size
    for name, field_type in zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES):
        pos = _field(getattr(msg, name), field_type, pos)
    return pos


def _walk(msg: Any) -> tuple[int, list[tuple[int, int]]]:
    with _LOCK:
        _PADS.clear()
        size = 4 + _message(msg, 0)
        return size, [(4 + start, length) for start, length in _PADS]


def cdr_size(msg: Any) -> int:
    """Size in bytes of the CDR payload of ``msg``, the 4-byte encapsulation header included."""
    return _walk(msg)[0]


def serialize_exact(msg: Any) -> bytes:
    """``serialize_message(msg)`` cut to its true size, alignment padding zeroed: the DDS payload."""
    data = serialize_message(msg)
    size, pads = _walk(msg)
    if size > len(data):  # a type this walk gets wrong: keep rclpy's bytes untouched
        return data
    out = bytearray(data[:size])
    for start, length in pads:
        out[start:start + length] = bytes(length)
    return bytes(out)
