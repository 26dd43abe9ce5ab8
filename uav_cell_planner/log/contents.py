"""What reading an MCAP log gives (:func:`~.reader.read_log`): the records, and what is missing or damaged.

- :class:`LogContents` -- header, schemas, channels, messages and metadata records in file order,
  with ``truncated`` / ``stop_reason`` and the :class:`Damage` found; ``topic()`` / ``on()`` find a
  topic by its :data:`~.topics.TOPICS` name through the log's topic map (:data:`~.topics.METADATA_NAME`);
- :class:`RecordedMessage` -- one message: topic, type name, CDR bytes, times (ns since the epoch).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field

from mcap.records import Channel, Header, Metadata, Schema

from .topics import METADATA_NAME


@dataclass(frozen=True)
class Damage:
    """A damaged part of a log.

    :param offset: byte offset of the damaged part in the file.
    :param length: its length, bytes.
    :param what: ``chunk``, ``unreadable bytes``, ``message index``, ``summary section``, ...
    :param reason: why it is considered damaged (CRC mismatch, bad opcode, ...), naming the values.
    :param messages_lost: messages that were in it and are not read; None: unknown; 0: none (an
        index, the summary, a chunk header whose chunk was kept).
    """

    offset: int
    length: int
    what: str
    reason: str
    messages_lost: int | None = None

    def describe(self) -> str:
        """One line: what, where, why, and what was lost."""
        if self.messages_lost is None:
            lost = "an unknown number of messages lost"
        elif self.messages_lost == 0:
            lost = "no message lost"
        else:
            lost = f"{self.messages_lost} message{'s' if self.messages_lost != 1 else ''} lost"
        return f"{self.what} at byte {self.offset} ({self.length} bytes): {self.reason}; {lost}"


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
    """Everything readable in a log, messages in file order, and what is wrong with the file."""

    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[RecordedMessage] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)
    #: True if the file ended before its footer (the recorder did not close it).
    truncated: bool = False
    #: Why reading stopped early, if it did.
    stop_reason: str = ""
    #: The damaged parts, in file order (see the module docstring).
    damage: list[Damage] = field(default_factory=list)
    #: Messages the file says it holds (its statistics record, when its summary is intact), else None.
    expected_messages: int | None = None
    #: Size of the file, bytes.
    size: int = 0

    @property
    def damaged(self) -> bool:
        return bool(self.damage)

    @property
    def complete(self) -> bool:
        """Neither damaged nor truncated."""
        return not (self.damage or self.truncated)

    @property
    def messages_lost(self) -> int | None:
        """Messages lost to damage: per the statistics if known, else the sum of the known losses (None: unknown)."""
        if not self.damage:
            return 0
        if self.expected_messages is not None and self.expected_messages >= len(self.messages):
            return self.expected_messages - len(self.messages)
        losses = [d.messages_lost for d in self.damage]
        return None if any(n is None for n in losses) else sum(n for n in losses if n is not None)

    @property
    def bytes_damaged(self) -> int:
        return sum(d.length for d in self.damage)

    def state(self) -> str:
        """One line: ``complete``, ``TRUNCATED (...)`` and/or ``DAMAGED (...)``."""
        parts = []
        if self.damage:
            lost = self.messages_lost
            lost_text = "an unknown number of messages" if lost is None else f"{lost} message{'s' * (lost != 1)}"
            parts.append(f"DAMAGED ({len(self.damage)} damaged part{'s' * (len(self.damage) != 1)}, "
                         f"{self.bytes_damaged} bytes, {lost_text} lost; first: {self.damage[0].describe()})")
        if self.truncated:
            parts.append(f"TRUNCATED ({self.stop_reason})")
        return "; ".join(parts) if parts else "complete"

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
