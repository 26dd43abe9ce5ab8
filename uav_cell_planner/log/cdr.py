"""CDR bytes of an rclpy message exactly as a DDS publisher sends them.

``rclpy.serialization.serialize_message`` returns a buffer as long as Fast CDR's size
*estimate*, which counts alignment for empty 8-byte sequences that is never written: the tail
holds a few uninitialised bytes (e.g. 8 per ``rcl_interfaces/Parameter``), and strict readers such
as ``rosbags`` reject the message. :func:`serialize_exact` cuts the buffer to the true XCDR1 size
(computed from the message's ``SLOT_TYPES``), which is the payload a subscriber receives.
"""
from __future__ import annotations

from typing import Any

from rosidl_parser.definition import (
    AbstractNestedType, AbstractSequence, AbstractString, AbstractWString, Array, BasicType, NamespacedType,
)

_SIZES = {
    "boolean": 1, "octet": 1, "char": 1, "uint8": 1, "int8": 1, "wchar": 2, "uint16": 2, "int16": 2,
    "uint32": 4, "int32": 4, "float": 4, "uint64": 8, "int64": 8, "double": 8, "long double": 16,
}


def _align(pos: int, size: int) -> int:
    size = min(size, 8)
    return pos + (-pos) % size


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


def _message(msg: Any, pos: int) -> int:
    cls = type(msg)
    for name, field_type in zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES):
        pos = _field(getattr(msg, name), field_type, pos)
    return pos


def cdr_size(msg: Any) -> int:
    """Size in bytes of the CDR payload of ``msg``, the 4-byte encapsulation header included."""
    return 4 + _message(msg, 0)


def serialize_exact(msg: Any) -> bytes:
    """``serialize_message(msg)`` without the uninitialised tail (see the module docstring)."""
    from rclpy.serialization import serialize_message

    data = serialize_message(msg)
    size = cdr_size(msg)
    return data[:size] if size <= len(data) else data
