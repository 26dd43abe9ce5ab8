"""Vectorised CDR (little-endian, XCDR1 as rmw_fastrtps sends it) for the two big messages of the node.

Building a ``nav_msgs/Path`` of a few hundred poses as Python message objects and serializing it
costs about 10 ms in rclpy; writing the same bytes with numpy costs about 0.1 ms, and reading the
positions of a ``geometry_msgs/PoseArray`` likewise. The bytes are what ``rclpy.serialization``
produces (``deserialize_message`` gives an equal message, see the tests), except that every padding
byte is zero, so equal paths have equal bytes.

CDR rules used: a 4-byte encapsulation header ``00 01 00 00`` (CDR_LE), then every primitive aligned
to its size relative to the byte after that header; a string is a uint32 length including the NUL,
its bytes and the NUL; a sequence is a uint32 count and its elements.
"""
from __future__ import annotations

import struct

import numpy as np

ENCAPSULATION = b"\x00\x01\x00\x00"
_HEAD = len(ENCAPSULATION)


class CdrError(ValueError):
    """Bytes that are not a CDR_LE message of the expected type."""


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
