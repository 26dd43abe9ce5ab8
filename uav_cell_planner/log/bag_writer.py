"""One MCAP file in the ROS 2 profile, as rosbag2 writes it: schemas, channels, messages, then the
``rosbag2`` metadata record, summary and footer (:mod:`.recorder` adds the crash safety and threads).

:class:`BagWriter` is an :class:`mcap.writer.Writer` plus the bookkeeping rosbag2's metadata needs
(per-topic counts, QoS, type hashes, the time span); chunks are uncompressed with CRCs, and the
data-end record holds the CRC of the whole data section.
"""
from __future__ import annotations

from typing import Any

from mcap.writer import CompressionType, Writer

from .msgdefs import full_definition, type_hash
from .rosbag2_format import Qos, TopicStats, offered_qos_profiles, serialized_metadata

#: Written into the MCAP header's library field.
LIBRARY = "uav_cell_planner.log.recorder (python mcap)"
#: Default chunk size, bytes: small so that a chunk is written long before it would hold a second.
DEFAULT_CHUNK_SIZE = 64 * 1024


class BagWriter:
    """An :class:`mcap.writer.Writer` plus the bookkeeping rosbag2's metadata needs."""

    def __init__(self, stream: Any, chunk_size: int, file_name: str) -> None:
        self.stream = stream
        self.file_name = file_name
        # Chunk CRCs (the default) protect the messages; the data-section CRC (in DataEnd) everything
        # else a complete file holds before its summary: header, indexes, metadata.
        self.writer = Writer(stream, chunk_size=chunk_size, compression=CompressionType.NONE,
                             enable_data_crcs=True)
        self.schema_ids: dict[str, int] = {}
        self.channel_ids: dict[str, int] = {}
        self.topics: dict[str, TopicStats] = {}
        self.sequence: dict[str, int] = {}
        self.start_ns: int | None = None
        self.end_ns = 0
        self.pending = False

    def start(self) -> None:
        self.writer.start(profile="ros2", library=LIBRARY)

    def add_topic(self, topic: str, type_name: str, qos: Qos, schema_text: str | None = None,
                  type_digest: str | None = None) -> None:
        if topic in self.channel_ids:
            return
        if type_name not in self.schema_ids:
            text = full_definition(type_name) if schema_text is None else schema_text
            self.schema_ids[type_name] = self.writer.register_schema(
                name=type_name, encoding="ros2msg", data=text.encode("utf-8")
            )
        digest = type_hash(type_name) if type_digest is None else type_digest
        self.channel_ids[topic] = self.writer.register_channel(
            topic=topic,
            message_encoding="cdr",
            schema_id=self.schema_ids[type_name],
            metadata={"offered_qos_profiles": offered_qos_profiles(qos), "topic_type_hash": digest},
        )
        self.topics[topic] = TopicStats(topic, type_name, qos, digest)
        self.sequence[topic] = 0

    def add_message(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int,
                    sequence: int | None = None) -> None:
        self.sequence[topic] += 1
        self.writer.add_message(
            channel_id=self.channel_ids[topic],
            log_time=log_time_ns,
            data=data,
            publish_time=publish_time_ns,
            sequence=self.sequence[topic] if sequence is None else sequence,
        )
        self.topics[topic].count += 1
        self.start_ns = log_time_ns if self.start_ns is None else min(self.start_ns, log_time_ns)
        self.end_ns = max(self.end_ns, log_time_ns)
        self.pending = True

    def finish(self) -> None:
        meta = serialized_metadata(
            self.file_name, list(self.topics.values()), self.start_ns or 0, self.end_ns
        )
        self.writer.add_metadata("rosbag2", {"serialized_metadata": meta})
        self.writer.finish()
        self.stream.flush()
