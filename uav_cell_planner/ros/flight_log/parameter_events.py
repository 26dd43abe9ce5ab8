"""The log's parameter records: ``rcl_interfaces/ParameterEvent`` snapshots of a map of values.

``/uav_cell_planner/parameters`` (every node parameter) and ``/uav_cell_planner/plan_inputs`` (a
plan's :class:`~uav_cell_planner.log.plan_inputs.PlanInputs`) are recorded as one ``ParameterEvent``
each (``node`` = the planner's node name, stamp = the record's time, every value in
``new_parameters``, sorted by name); :func:`event_values` reads one back.
"""
from __future__ import annotations

import math
from typing import Any, Mapping

from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterType, ParameterValue

from ..conversions import time_msg


def _parameter_value(name: str, value: Any) -> Any:
    """``rcl_interfaces/ParameterValue`` of a Python value (bool, int, float, str or list of one of them)."""
    out = ParameterValue()
    if isinstance(value, bool):
        out.type, out.bool_value = ParameterType.PARAMETER_BOOL, value
    elif isinstance(value, int):
        out.type, out.integer_value = ParameterType.PARAMETER_INTEGER, value
    elif isinstance(value, float):
        out.type, out.double_value = ParameterType.PARAMETER_DOUBLE, value
    elif isinstance(value, str):
        out.type, out.string_value = ParameterType.PARAMETER_STRING, value
    elif isinstance(value, (bytes, bytearray)):
        out.type, out.byte_array_value = ParameterType.PARAMETER_BYTE_ARRAY, [bytes([b]) for b in value]
    elif value is None:
        out.type = ParameterType.PARAMETER_NOT_SET
    else:
        items = list(value)
        if all(isinstance(v, bool) for v in items) and items:
            out.type, out.bool_array_value = ParameterType.PARAMETER_BOOL_ARRAY, items
        elif all(isinstance(v, int) and not isinstance(v, bool) for v in items) and items:
            out.type, out.integer_array_value = ParameterType.PARAMETER_INTEGER_ARRAY, items
        elif all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in items):
            out.type, out.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, [float(v) for v in items]
        elif all(isinstance(v, str) for v in items):
            out.type, out.string_array_value = ParameterType.PARAMETER_STRING_ARRAY, items
        else:
            raise TypeError(f"parameter {name!r}: cannot record value {value!r}")
    return out


def _python_value(value: Any) -> Any:
    """Python value of an ``rcl_interfaces/ParameterValue`` (lists for arrays)."""
    T = ParameterType
    return {
        T.PARAMETER_NOT_SET: lambda: None,
        T.PARAMETER_BOOL: lambda: bool(value.bool_value),
        T.PARAMETER_INTEGER: lambda: int(value.integer_value),
        T.PARAMETER_DOUBLE: lambda: float(value.double_value),
        T.PARAMETER_STRING: lambda: str(value.string_value),
        T.PARAMETER_BYTE_ARRAY: lambda: b"".join(bytes(b) for b in value.byte_array_value),
        T.PARAMETER_BOOL_ARRAY: lambda: [bool(v) for v in value.bool_array_value],
        T.PARAMETER_INTEGER_ARRAY: lambda: [int(v) for v in value.integer_array_value],
        T.PARAMETER_DOUBLE_ARRAY: lambda: [float(v) for v in value.double_array_value],
        T.PARAMETER_STRING_ARRAY: lambda: [str(v) for v in value.string_array_value],
    }[value.type]()


def snapshot_event(values: Mapping[str, Any], node_name: str, stamp_ns: int) -> Any:
    """A ``ParameterEvent`` whose ``new_parameters`` hold every entry of ``values`` (sorted by name).

    Values may also be ``rclpy.parameter.Parameter`` objects (their ``.value`` is used).
    """
    event = ParameterEvent(node=node_name, stamp=time_msg(stamp_ns))
    for name in sorted(values):
        value = values[name]
        value = getattr(value, "value", value) if not isinstance(value, (str, bytes, list, tuple)) else value
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"parameter {name!r}: non-finite value {value!r} cannot be replayed")
        event.new_parameters.append(Parameter(name=name, value=_parameter_value(name, value)))
    return event


def event_values(event: Any) -> dict[str, Any]:
    """The ``new_parameters`` and ``changed_parameters`` of a ``ParameterEvent`` as a dict."""
    out: dict[str, Any] = {}
    for param in list(event.new_parameters) + list(event.changed_parameters):
        out[param.name] = _python_value(param.value)
    return out
