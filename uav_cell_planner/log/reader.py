"""Read an MCAP log record by record, tolerant of a truncated tail (a killed recorder).

Complete files are read the same way; a file whose tail was cut (no footer, a partial last
record) yields every record that is complete and reports ``truncated``.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.records import Channel, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from .topics import METADATA_NAME


class LogReadError(RuntimeError):
    """The file is not an MCAP log at all (missing or unreadable, or a bad magic)."""


@dataclass
class RecordedMessage:
    """One message of the log: topic, type and CDR bytes with its times, ns."""

    topic: str
    type_name: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    channel_id: int


@dataclass
class LogContents:
    """Everything readable in a log, messages in file order."""

    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[RecordedMessage] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)
    #: True if the file ended before its footer (the recorder did not close it).
    truncated: bool = False
    #: Why reading stopped early, if it did.
    stop_reason: str = ""

    def topics(self) -> dict[str, str]:
        """Topic -> type name, in channel order."""
        out: dict[str, str] = {}
        for channel in self.channels.values():
            schema = self.schemas.get(channel.schema_id)
            out[channel.topic] = schema.name if schema else ""
        return out

    def topic(self, name: str) -> str:
        """The recorded name of topic ``name`` of :data:`.topics.TOPICS` (``/ue_layout`` -> ``/uav1/ue_layout``
        in the log of a node under ``/uav1``), from the log's topic metadata record; ``name`` if it has none."""
        import json

        for record in self.metadata:
            if record.name == METADATA_NAME:
                try:
                    names = json.loads(record.metadata.get("topics", "{}"))
                except ValueError:
                    break
                if isinstance(names, dict) and isinstance(names.get(name), str):
                    return names[name]
                break
        return name

    def on(self, topic: str) -> list[RecordedMessage]:
        """The messages of one topic (a :data:`.topics.TOPICS` name, resolved by :meth:`topic`), in file order."""
        name = self.topic(topic)
        return [m for m in self.messages if m.topic == name]


def read_log(path: str | Path) -> LogContents:
    """Read every complete record of ``path``; raise :class:`LogReadError` if it is no MCAP file."""
    path = Path(path)
    try:
        stream = path.open("rb")
    except OSError as err:
        raise LogReadError(f"cannot open log {str(path)!r}: {err.strerror or err}") from err
    out = LogContents()
    with stream:
        if stream.read(8) != b"\x89MCAP0\r\n":
            raise LogReadError(f"{str(path)!r} is not an MCAP file (bad magic)")
        stream.seek(0)
        records = StreamReader(stream, skip_magic=False, validate_crcs=False).records
        try:
            for record in records:
                if isinstance(record, Header):
                    out.header = record
                elif isinstance(record, Schema):
                    out.schemas[record.id] = record
                elif isinstance(record, Channel):
                    out.channels[record.id] = record
                elif isinstance(record, Message):
                    channel = out.channels.get(record.channel_id)
                    if channel is None:
                        continue
                    schema = out.schemas.get(channel.schema_id)
                    out.messages.append(
                        RecordedMessage(
                            topic=channel.topic,
                            type_name=schema.name if schema else "",
                            data=bytes(record.data),
                            log_time_ns=record.log_time,
                            publish_time_ns=record.publish_time,
                            sequence=record.sequence,
                            channel_id=record.channel_id,
                        )
                    )
                elif isinstance(record, Metadata):
                    out.metadata.append(record)
                elif isinstance(record, Footer):
                    return out
        except (McapError, EOFError, struct.error, ValueError, UnicodeDecodeError) as err:
            out.stop_reason = f"{type(err).__name__}: {err}" if str(err) else type(err).__name__
        out.truncated = True
        if not out.stop_reason:
            out.stop_reason = "no footer"
    return out
