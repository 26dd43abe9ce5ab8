"""CDR bytes of an rclpy message exactly as a DDS publisher sends them.

``rclpy.serialization.serialize_message`` returns a buffer as long as Fast CDR's size
*estimate*, which counts alignment for empty 8-byte sequences that is never written: the tail
holds a few uninitialised bytes (e.g. 8 per ``rcl_interfaces/Parameter``), and strict readers such
as ``rosbags`` reject the message; alignment padding is uninitialised too. :func:`serialize_exact`
cuts the buffer to the true XCDR1 size and zeroes the padding (both computed from the message's
``SLOT_TYPES``): the payload a subscriber receives from Fast DDS, byte for byte.
"""
from __future__ import annotations

import threading
from typing import Any

from rosidl_parser.definition import (
    AbstractNestedType, AbstractSequence, AbstractString, AbstractWString, Array, BasicType, NamespacedType,
)

_SIZES = {
    "boolean": 1, "octet": 1, "char": 1, "uint8": 1, "int8": 1, "wchar": 2, "uint16": 2, "int16": 2,
    "uint32": 4, "int32": 4, "float": 4, "uint64": 8, "int64": 8, "double": 8, "long double": 16,
}


_LOCK = threading.Lock()
_PADS: list[tuple[int, int]] = []  # padding (start, length) found by the last walk (held under _walk)


def _align(pos: int, size: int) -> int:
    pad = (-pos) % min(size, 8)
    if pad:
        _PADS.append((pos, pad))
    return pos + pad


def _elements(value: Any, item_type: Any, count: int, pos: int) -> int:
    if isinstance(item_type, BasicType):
        size = _SIZES[item_type.typename]
        return _align(pos, size) + size * count if count else pos
    for item in value:
        pos = _field(item, item_type, pos)
    return pos


def _field(value: Any, field_type: Any, pos: int) -> int:
    if isinstance(field_type, BasicType):
        size = _SIZES[field_type.typename]
        return _align(pos, size) + size
    if isinstance(field_type, AbstractString):
        return _align(pos, 4) + 4 + len(value.encode("utf-8")) + 1
    if isinstance(field_type, AbstractWString):
        return _align(pos, 4) + 4 + 2 * len(value.encode("utf-16-le")) // 2
    if isinstance(field_type, NamespacedType):
        return _message(value, pos)
    if isinstance(field_type, Array):
        return _elements(value, field_type.value_type, field_type.size, pos)
    if isinstance(field_type, AbstractSequence):
        return _elements(value, field_type.value_type, len(value), _align(pos, 4) + 4)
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
    from rclpy.serialization import serialize_message

    data = serialize_message(msg)
    size, pads = _walk(msg)
    if size > len(data):  # a type this walk gets wrong: keep rclpy's bytes untouched
        return data
    out = bytearray(data[:size])
    for start, length in pads:
        out[start:start + length] = bytes(length)
    return bytes(out)
