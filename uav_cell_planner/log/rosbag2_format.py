"""The rosbag2 (Jazzy, bag metadata version 9) metadata strings of an MCAP file.

- Channel metadata ``offered_qos_profiles``: YAML list of QoS profiles with policy names as
  strings (``keep_last``, ``reliable``, ``transient_local``, ``automatic``) and durations as
  ``{sec, nsec}``; an unspecified duration is written as infinite (``9223372036 s 854775807 ns``),
  which is what rosbag2 records from a Fast DDS publisher.
- Channel metadata ``topic_type_hash``: the ``RIHS01_...`` type description hash.
- Metadata record ``rosbag2`` with key ``serialized_metadata``: the YAML of rosbag2's
  ``BagMetadata`` (the body of ``metadata.yaml`` without its ``rosbag2_bagfile_information`` key).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import yaml

#: Bag metadata version written by rosbag2 in ROS 2 Jazzy.
BAG_METADATA_VERSION = 9
ROS_DISTRO = "jazzy"
#: RMW_DURATION_INFINITE as rosbag2 writes it.
INFINITE = {"sec": 9223372036, "nsec": 854775807}


@dataclass(frozen=True)
class Qos:
    """A publisher's offered QoS, the subset that matters for replay (the ``rclpy.qos.QoSProfile`` to
    publish one with: :func:`uav_cell_planner.ros.flight_log.codec.qos_profile`).

    :param depth: history depth (keep_last).
    :param reliable: ``reliable`` (True) or ``best_effort``.
    :param transient_local: ``transient_local`` (latched, True) or ``volatile``.
    """

    depth: int = 10
    reliable: bool = True
    transient_local: bool = False

    def to_dict(self) -> dict[str, Any]:
        """The rosbag2 v9 dictionary of this profile."""
        return {
            "history": "keep_last",
            "depth": int(self.depth),
            "reliability": "reliable" if self.reliable else "best_effort",
            "durability": "transient_local" if self.transient_local else "volatile",
            "deadline": dict(INFINITE),
            "lifespan": dict(INFINITE),
            "liveliness": "automatic",
            "liveliness_lease_duration": dict(INFINITE),
            "avoid_ros_namespace_conventions": False,
        }

    @classmethod
    def from_rclpy(cls, profile: Any) -> "Qos":
        """From an ``rclpy.qos.QoSProfile`` (history depth, reliability, durability; read by attribute: no rclpy import)."""
        return cls(
            depth=int(profile.depth),
            reliable=profile.reliability.name.lower() == "reliable",
            transient_local=profile.durability.name.lower() == "transient_local",
        )

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Qos":
        """From a rosbag2 v9 (names) or older (numbers: reliable=1, transient_local=1) dictionary."""
        rel, dur = data.get("reliability", "reliable"), data.get("durability", "volatile")
        return cls(
            depth=int(data.get("depth", 10) or 10),
            reliable=rel in ("reliable", 1, "1"),
            transient_local=dur in ("transient_local", 1, "1"),
        )


def as_qos(qos: Any) -> Qos:
    """Accept a :class:`Qos`, an ``rclpy.qos.QoSProfile``, a rosbag2 dict or ``None`` (default)."""
    if qos is None:
        return Qos()
    if isinstance(qos, Qos):
        return qos
    if isinstance(qos, Mapping):
        return Qos.from_dict(qos)
    if hasattr(qos, "reliability") and hasattr(qos, "durability"):
        return Qos.from_rclpy(qos)
    raise TypeError(f"QoS must be Qos, rclpy QoSProfile or dict, got {type(qos).__name__}")


def dump(data: Any) -> str:
    """Block-style YAML, key order kept."""
    return yaml.safe_dump(data, default_flow_style=False, sort_keys=False).rstrip("\n")


def offered_qos_profiles(qos: Qos) -> str:
    """The ``offered_qos_profiles`` channel metadata string (one offering publisher)."""
    return dump([qos.to_dict()])


def parse_offered_qos_profiles(text: str) -> list[Qos]:
    """The profiles of an ``offered_qos_profiles`` string (v9 list, or older list with numbers)."""
    if not text:
        return []
    data = yaml.safe_load(text)
    return [Qos.from_dict(item) for item in data or []]


@dataclass
class TopicStats:
    """What the bag metadata says about one topic."""

    name: str
    type_name: str
    qos: Qos
    type_hash: str
    count: int = 0


def serialized_metadata(file_name: str, topics: list[TopicStats], start_ns: int, end_ns: int) -> str:
    """The ``serialized_metadata`` value of the ``rosbag2`` metadata record."""
    count = sum(t.count for t in topics)
    if count == 0:
        start_ns = end_ns = 0
    duration = max(0, end_ns - start_ns)
    data = {
        "version": BAG_METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start_ns},
        "message_count": count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type_name,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": [t.qos.to_dict()],
                    "type_description_hash": t.type_hash,
                },
                "message_count": t.count,
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [
            {
                "path": file_name,
                "starting_time": {"nanoseconds_since_epoch": start_ns},
                "duration": {"nanoseconds": duration},
                "message_count": count,
            }
        ],
        "custom_data": None,
        "ros_distro": ROS_DISTRO,
    }
    return dump(data)
