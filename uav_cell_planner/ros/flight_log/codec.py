"""rclpy messages <-> the log's records: type names, CDR bytes, QoS (the ROS side of :mod:`uav_cell_planner.log`).

The MCAP side (:class:`~uav_cell_planner.log.recorder.McapRecorder`, :func:`~uav_cell_planner.log.read_log`)
handles bytes, schemas and :class:`~uav_cell_planner.log.rosbag2_format.Qos` only; this module turns a
message object into what it records (:func:`write_message`: type name and the exact DDS bytes of
:func:`~uav_cell_planner.ros.cdr.serialize_exact`), a recorded message back into an object
(:func:`deserialize`) and a recorded QoS into the ``rclpy.qos.QoSProfile`` to publish it with.
"""
from __future__ import annotations

import datetime as _dt
import importlib
from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from ...log.contents import RecordedMessage
from ...log.recorder import McapRecorder
from ...log.rosbag2_format import Qos
from ..cdr import serialize_exact


class UndecodableMessage(ValueError):
    """A recorded message that is not a valid CDR message of its type (or whose type is not installed)."""


def type_name_of(msg: Any) -> str:
    """``pkg/msg/Type`` of an rclpy message object."""
    cls = type(msg)
    module = cls.__module__.split(".")
    if len(module) < 2:
        raise ValueError(f"{cls!r} is not a ROS message class")
    return f"{module[0]}/{module[1]}/{cls.__name__}"


def message_class(type_name: str) -> Any:
    """The rclpy message class of ``pkg/msg/Type``."""
    package, namespace, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.{namespace}"), name)


def write_message(recorder: McapRecorder, topic: str, msg: Any, log_time_ns: int,
                  publish_time_ns: int | None = None, qos: Any = None) -> bool:
    """Record an rclpy message as the bytes a DDS publisher sends (:func:`~uav_cell_planner.ros.cdr.serialize_exact`).

    Arguments and result as :meth:`McapRecorder.write <uav_cell_planner.log.recorder.McapRecorder.write>`
    (times in ns since the Unix epoch, node clock).
    """
    return recorder.write(topic, type_name_of(msg), serialize_exact(msg), log_time_ns, publish_time_ns, qos)


def format_time(ns: int) -> str:
    """ISO UTC time of ns since the epoch, with the ns value (how reports name a record)."""
    when = _dt.datetime.fromtimestamp(ns / 1e9, tz=_dt.timezone.utc)
    return f"{when.strftime('%Y-%m-%dT%H:%M:%S.%f')}Z ({ns} ns)"


def deserialize(msg: RecordedMessage) -> Any:
    """The rclpy message object of a recorded message (its type must be installed).

    :raises UndecodableMessage: naming the topic, log time and type (never rclpy's RMWError).
    """
    try:
        return deserialize_message(msg.data, message_class(msg.type_name))
    except Exception as err:  # rclpy raises RMWError (not exported) for bytes that are not the type
        reason = " ".join(str(err).split()) or type(err).__name__
        raise UndecodableMessage(f"{msg.topic} message at {format_time(msg.log_time_ns)} is not a valid "
                                 f"{msg.type_name or 'message of an unknown type'}: {reason[:200]}") from None


def qos_profile(qos: Qos) -> QoSProfile:
    """The ``rclpy.qos.QoSProfile`` to publish with: keep-last ``depth`` (at least 1), the reliability and durability."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max(1, qos.depth),
        reliability=ReliabilityPolicy.RELIABLE if qos.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if qos.transient_local else DurabilityPolicy.VOLATILE,
    )
