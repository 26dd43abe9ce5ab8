"""Read an MCAP log record by record: tolerant of a truncated tail, strict about damage.

Every record is read in file order, and every check the format allows is made:

- **truncated**: the file ends before its footer (a killed recorder) -- every complete record
  before the cut is read; ``truncated`` and ``stop_reason`` say where it stopped.
- **damaged**: a chunk whose CRC (or uncompressed size, or structure) does not match its content
  is dropped, never read; a record that cannot be parsed (a flipped opcode or length field) is
  skipped up to the next intact chunk (found by scanning for a chunk whose CRC matches); a message
  index that does not match its chunk, a header, schema or metadata record that does not decode,
  a summary section or data section whose CRC does not match, a footer or end magic out of place,
  and a ``rosbag2`` metadata record whose message count disagrees with the file: each is one
  :class:`Damage` in ``damage``, naming where (byte offset and length), what and why, and how many
  messages were lost with it (from the message indexes that follow a dropped chunk, or from the
  file's statistics when its summary is intact).

What is read is a :class:`~.contents.LogContents`. Only :class:`LogReadError` is raised (no file, no MCAP magic); whatever the bytes, reading
never raises anything else. What a chunk's CRC cannot protect (the header's library string,
padding) cannot be checked; a flip there goes unnoticed and changes nothing that is read.
"""
from __future__ import annotations

import mmap
import os
import struct
import zlib
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path
from typing import Any, Callable

import yaml
from mcap.data_stream import ReadDataStream
from mcap.records import Channel, Chunk, Header, Message, Metadata, Schema, Statistics
from mcap.stream_reader import get_chunk_data_stream

from .contents import Damage, LogContents, RecordedMessage


class LogReadError(RuntimeError):
    """The file is not an MCAP log at all (missing or unreadable, or a bad magic)."""


MAGIC = b"\x89MCAP0\r\n"
#: Record opcodes of the MCAP format, with the names used in messages.
OPCODES: dict[int, str] = {
    0x01: "header", 0x02: "footer", 0x03: "schema", 0x04: "channel", 0x05: "message", 0x06: "chunk",
    0x07: "message index", 0x08: "chunk index", 0x09: "attachment", 0x0A: "attachment index",
    0x0B: "statistics", 0x0C: "metadata", 0x0D: "metadata index", 0x0E: "summary offset", 0x0F: "data end",
}
_HEADER, _FOOTER, _SCHEMA, _CHANNEL, _MESSAGE, _CHUNK, _MESSAGE_INDEX = 1, 2, 3, 4, 5, 6, 7
_STATISTICS, _METADATA, _METADATA_INDEX, _DATA_END = 0x0B, 0x0C, 0x0D, 0x0F
_FOOTER_SIZE = 1 + 8 + 20  # opcode, length, summary_start, summary_offset_start, summary_crc
_DATA_END_SIZE = 1 + 8 + 4
#: The profile of the planner's logs (rosbag2's).
PROFILE = "ros2"


def read_log(path: str | os.PathLike[str]) -> LogContents:
    """Read every intact record of ``path`` (see the module docstring).

    :raises LogReadError: the file cannot be opened, or does not start with the MCAP magic.
    """
    path = Path(path)
    try:
        stream = path.open("rb")
    except OSError as err:
        raise LogReadError(f"cannot open log {str(path)!r}: {err.strerror or err}") from err
    with stream:
        try:
            size = path.stat().st_size
            magic = stream.read(8)
            buf = mmap.mmap(stream.fileno(), 0, access=mmap.ACCESS_READ) if size > len(MAGIC) else None
        except OSError as err:
            raise LogReadError(f"cannot read log {str(path)!r}: {err.strerror or err}") from err
    if magic != MAGIC and not (buf is not None and _damaged_magic(magic, buf)):
        if buf is not None:
            buf.close()
        raise LogReadError(f"{str(path)!r} is not an MCAP file (bad magic)")
    out = LogContents(size=size)
    if buf is None:  # only the magic (or less)
        out.truncated, out.stop_reason = True, "no record after the magic"
        return out
    with buf:
        scanner = _Scanner(buf, out)
        if magic != MAGIC:
            scanner.damage(0, len(MAGIC), "start magic", f"{magic!r} is not the MCAP magic", 0)
        scanner.run()
        scanner.finish()
        scanner.check_rosbag2_metadata()
    return out


def _damaged_magic(magic: bytes, buf: mmap.mmap) -> bool:
    """A start magic with at most 2 bits flipped in an MCAP file otherwise (a header record after it)."""
    flipped = sum(bin(a ^ b).count("1") for a, b in zip(magic, MAGIC)) + 8 * (len(MAGIC) - len(magic))
    return flipped <= 2 and len(buf) > 9 and buf[8] == _HEADER


# --- the scanner ----------------------------------------------------------------------------------

class _Bad(ValueError):
    """A record that does not parse or does not check out (internal)."""


@dataclass
class _Chunk:
    end: int  # file offset after the chunk record
    data: bytes  # uncompressed records
    crc_checked: bool


def _read(record: Callable[[ReadDataStream], Any], content: bytes) -> Any:
    try:
        return record(ReadDataStream(BytesIO(content)))
    except Exception as err:  # struct.error, UnicodeDecodeError, EndOfFile: the bytes are not that record
        raise _Bad(f"{type(err).__name__}: {err}" if str(err) else type(err).__name__) from None


class _Scanner:
    """Reads ``buf`` (the whole file, mapped) into ``out``."""

    def __init__(self, buf: mmap.mmap, out: LogContents) -> None:
        self.buf = buf
        self.size = len(buf)
        self.out = out
        self.footer_pos = self._footer_position()
        self.data_end_pos = self._data_end_position()
        #: channel id -> sorted (log time, offset) of the messages of the last chunk read, for its indexes.
        self.last_chunk_index: dict[int, list[tuple[int, int]]] = {}
        self.last_chunk_pos = -1
        self.chunks_seen = 0
        #: (offset of the record or chunk holding it, message) in file order; topics resolved by finish().
        self.raw_messages: list[tuple[int, Message]] = []
        self.record_pos = 0
        #: Offset -> metadata record read there (the summary's metadata index must find them).
        self.metadata_at: dict[int, Metadata] = {}

    # -- small readers
    def u8(self, pos: int) -> int:
        return self.buf[pos]

    def u16(self, pos: int) -> int:
        return int(struct.unpack_from("<H", self.buf, pos)[0])

    def u32(self, pos: int) -> int:
        return int(struct.unpack_from("<I", self.buf, pos)[0])

    def u64(self, pos: int) -> int:
        return int(struct.unpack_from("<Q", self.buf, pos)[0])

    def damage(self, offset: int, length: int, what: str, reason: str, lost: int | None) -> None:
        self.out.damage.append(Damage(offset, max(0, length), what, reason, lost))

    # -- where the file says its data section ends
    def _footer_position(self) -> int | None:
        pos = self.size - len(MAGIC) - _FOOTER_SIZE
        if pos < len(MAGIC) or self.buf[pos] != _FOOTER or self.u64(pos + 1) != 20:
            return None
        return pos

    def _data_end_position(self) -> int | None:
        if self.footer_pos is None:
            return None
        summary_start = self.u64(self.footer_pos + 9)
        pos = (summary_start if summary_start else self.footer_pos) - _DATA_END_SIZE
        if len(MAGIC) <= pos < self.footer_pos and self.buf[pos] == _DATA_END and self.u64(pos + 1) == 4:
            return pos
        return None

    # -- the main loop
    def run(self) -> None:
        pos = len(MAGIC)
        while True:
            if pos == self.size:
                self.truncate("no footer")
                return
            if self.size - pos < 9:
                self.truncate(f"the file ends inside a record header at byte {pos}")
                return
            opcode, length = self.u8(pos), self.u64(pos + 1)
            end = pos + 9 + length
            if opcode == _DATA_END and length == 4 and self.data_end_pos in (None, pos):
                self.data_end(pos)
                return
            if opcode == _FOOTER and pos == self.footer_pos:
                self.footer(pos, data_end=None)
                return
            if (opcode not in OPCODES or opcode in (_DATA_END, _FOOTER) or end > self.size
                    or (self.data_end_pos is not None and end > self.data_end_pos)):
                pos = self.unreadable(pos, opcode, length)
                if pos < 0:
                    return
                continue
            self.record_pos = pos
            try:
                pos = self.record(pos, opcode, end)
            except _Bad as err:
                # A record whose length fits but whose content does not parse: skip it by its length.
                self.damage(pos, end - pos, f"{OPCODES[opcode]} record", f"unreadable ({err})",
                            None if opcode in (_CHUNK, _MESSAGE) else 0)
                pos = end

    def truncate(self, reason: str) -> None:
        self.out.truncated = True
        self.out.stop_reason = reason

    def unreadable(self, pos: int, opcode: int, length: int) -> int:
        """A record that cannot be read at ``pos`` (unknown opcode, or a length past the end of the file).

        Returns where to go on (-1: stop). A chunk whose content checks out (its CRC) though its opcode or
        length field is damaged is kept; otherwise the bytes up to the next intact chunk (or the data
        end the footer names) are skipped. With nothing after it, a record cut by the end of the file is
        a truncation.
        """
        chunk = self.parse_chunk(pos, lenient=True)
        if chunk is not None:
            self.chunks_seen += 1
            self.record_pos = pos
            self.damage(pos, 9, "chunk record header", f"opcode 0x{opcode:02x} or length {length} damaged; "
                        "the chunk's content checks out (CRC) and is kept", 0)
            self.read_chunk_records(pos, chunk)
            return chunk.end
        nxt = self.resync(pos + 1)
        if nxt is None:
            name = OPCODES.get(opcode)
            if name is not None and self.footer_pos is None:
                self.truncate(f"the file ends inside a {name} record at byte {pos} "
                              f"({self.size - pos} of {9 + length} bytes present)")
            else:
                self.damage(pos, self.size - pos, "unreadable bytes",
                            f"no record at byte {pos} (opcode 0x{opcode:02x}, length {length}) and no intact "
                            "chunk after it", None)
                if self.footer_pos is None:
                    self.truncate(f"unreadable from byte {pos} to the end")
            return -1
        self.damage(pos, nxt - pos, "unreadable bytes", f"no record at byte {pos} (opcode 0x{opcode:02x}, "
                    f"length {length}); skipped to the next intact {'chunk' if nxt != self.data_end_pos else 'data end'}",
                    None)
        return nxt

    def resync(self, start: int) -> int | None:
        """Offset of the next chunk whose content checks out (its CRC), else of the data end, at or after ``start``."""
        limit = self.data_end_pos if self.data_end_pos is not None else self.size
        pos = start
        while pos < limit:
            pos = self.buf.find(bytes([_CHUNK]), pos, limit)
            if pos < 0:
                break
            if self.parse_chunk(pos, lenient=False, require_crc=True) is not None:
                return pos
            pos += 1
        if self.data_end_pos is not None and self.data_end_pos >= start:
            return self.data_end_pos
        return None

    # -- records
    def record(self, pos: int, opcode: int, end: int) -> int:
        """Read the record at ``pos`` (its length fits the file); returns the offset after it."""
        content = bytes(self.buf[pos + 9:end])
        out = self.out
        if opcode == _CHUNK:
            return self.chunk(pos, end)
        if opcode == _MESSAGE_INDEX:
            self.message_index(pos, end, content)
        elif opcode == _HEADER:
            header = _read(Header.read, content)
            if header.profile != PROFILE:
                self.damage(pos, end - pos, "header", f"profile {header.profile!r}, expected {PROFILE!r}", 0)
            out.header = header
        elif opcode == _METADATA:
            out.metadata.append(_read(Metadata.read, content))
            self.metadata_at[pos] = out.metadata[-1]
        elif opcode in (_SCHEMA, _CHANNEL, _MESSAGE):
            if self.chunks_seen:  # a chunked file has them in its chunks: this is a damaged opcode
                self.damage(pos, end - pos, f"{OPCODES[opcode]} record", "outside a chunk in a chunked file "
                            "(not CRC-protected: a damaged opcode?); not read", 0)
            else:  # an unchunked file: allowed, not CRC-protected
                self.inner_record(opcode, content)
        return end  # indexes, statistics, attachments: nothing to read in the data section

    def inner_record(self, opcode: int, content: bytes) -> tuple[int, int] | None:
        """A schema, channel or message record; returns (channel id, log time) of a message."""
        out = self.out
        if opcode == _SCHEMA:
            schema = _read(Schema.read, content)
            if schema.encoding.startswith("ros2"):
                try:
                    schema.data.decode("utf-8")
                except UnicodeDecodeError as err:
                    raise _Bad(f"schema {schema.name!r} text is not UTF-8 ({err})") from None
            out.schemas[schema.id] = schema
        elif opcode == _CHANNEL:
            channel = _read(Channel.read, content)
            out.channels[channel.id] = channel
        elif opcode == _MESSAGE:
            message = _read(lambda s: Message.read(s, len(content)), content)
            self.raw_messages.append((self.record_pos, message))  # channels resolved at the end (the summary's too)
            return message.channel_id, message.log_time
        return None

    def parse_chunk(self, pos: int, lenient: bool, require_crc: bool = False) -> _Chunk | None:
        """The chunk at ``pos`` if its content checks out, else None.

        ``lenient``: ignore the record's opcode and length fields (damaged); then, as with
        ``require_crc``, only a chunk with a CRC that matches counts.
        """
        try:
            return self._parse_chunk(pos, lenient, require_crc or lenient)
        except _Bad:
            return None

    def _parse_chunk(self, pos: int, lenient: bool, require_crc: bool) -> _Chunk:
        c = pos + 9
        if c + 40 > self.size:
            raise _Bad("chunk header past the end of the file")
        uncompressed_size, crc, name_length = self.u64(c + 16), self.u32(c + 24), self.u32(c + 28)
        if name_length > 16 or c + 40 + name_length > self.size:
            raise _Bad(f"compression name of {name_length} bytes")
        try:
            compression = bytes(self.buf[c + 32:c + 32 + name_length]).decode("ascii")
        except UnicodeDecodeError:
            raise _Bad("compression name is not ASCII") from None
        records_length = self.u64(c + 32 + name_length)
        end = c + 40 + name_length + records_length
        if end > self.size:
            raise _Bad(f"records of {records_length} bytes past the end of the file")
        if not lenient and (self.u8(pos) != _CHUNK or self.u64(pos + 1) != end - c):
            raise _Bad(f"record length {self.u64(pos + 1)} disagrees with its content ({end - c} bytes)")
        if require_crc and crc == 0:
            raise _Bad("no CRC to check")
        data = self._decompress(compression, bytes(self.buf[c + 40 + name_length:end]), uncompressed_size)
        if len(data) != uncompressed_size:
            raise _Bad(f"{len(data)} bytes of records, its header says {uncompressed_size}")
        if crc != 0:
            actual = zlib.crc32(data)
            if actual != crc:
                raise _Bad(f"CRC mismatch: recorded 0x{crc:08x}, content 0x{actual:08x}")
        return _Chunk(end=end, data=data, crc_checked=crc != 0)

    @staticmethod
    def _decompress(compression: str, data: bytes, size: int) -> bytes:
        """The records of a chunk (ours are uncompressed; zstd and lz4 as the mcap package reads them)."""
        if compression == "":
            return data
        if compression not in ("zstd", "lz4"):
            raise _Bad(f"unknown compression {compression!r}")
        chunk = Chunk(compression=compression, data=data, message_start_time=0, message_end_time=0,
                      uncompressed_crc=0, uncompressed_size=size)
        try:
            stream, length = get_chunk_data_stream(chunk)
            return bytes(stream.read(length)) if length else b""
        except Exception as err:  # its package not installed, or data that do not decompress
            raise _Bad(f"{compression} chunk not readable: {type(err).__name__}: {err}") from None

    def chunk(self, pos: int, end: int) -> int:
        self.chunks_seen += 1
        try:
            chunk = self._parse_chunk(pos, lenient=False, require_crc=False)
        except _Bad as err:
            lost = self.indexed_messages_after(end)
            self.damage(pos, end - pos, "chunk", f"{err}; dropped", lost)
            self.last_chunk_pos, self.last_chunk_index = -1, {}
            return end
        self.read_chunk_records(pos, chunk)
        return chunk.end

    def read_chunk_records(self, pos: int, chunk: _Chunk) -> None:
        """The schemas, channels and messages of a chunk that checked out (remembered for its message indexes)."""
        data, offset = chunk.data, 0
        index: dict[int, list[tuple[int, int]]] = {}
        try:
            while offset < len(data):
                if len(data) - offset < 9:
                    raise _Bad(f"record header cut at offset {offset}")
                opcode, length = data[offset], int(struct.unpack_from("<Q", data, offset + 1)[0])
                body_end = offset + 9 + length
                if body_end > len(data):
                    raise _Bad(f"record at offset {offset} runs past the chunk")
                found = self.inner_record(opcode, data[offset + 9:body_end])
                if found is not None:
                    index.setdefault(found[0], []).append((found[1], offset))
                offset = body_end
        except _Bad as err:  # only possible with a writer's bug, or without a CRC
            self.damage(pos, chunk.end - pos, "chunk", f"content unreadable ({err}); the rest of it dropped", None)
        self.last_chunk_pos = pos
        self.last_chunk_index = {k: sorted(v) for k, v in index.items()}

    def indexed_messages_after(self, pos: int) -> int | None:
        """Messages that the message index records at ``pos`` (after a chunk) list; None if there are none."""
        count, seen = 0, False
        while pos + 9 <= self.size and self.buf[pos] == _MESSAGE_INDEX:
            length = self.u64(pos + 1)
            if pos + 9 + length > self.size or length < 6:
                break
            count += self.u32(pos + 11) // 16
            seen = True
            pos += 9 + length
        return count if seen else None

    def message_index(self, pos: int, end: int, content: bytes) -> None:
        """A message index must list exactly the messages of its channel in the chunk before it."""
        if self.last_chunk_pos < 0 or len(content) < 6:
            return  # after a dropped chunk (counted there), or not after a chunk at all
        channel_id, entries_length = struct.unpack_from("<HI", content, 0)
        entries = content[6:6 + entries_length]
        if entries_length % 16 or len(entries) != entries_length:
            self.damage(pos, end - pos, "message index", f"of channel {channel_id}: {entries_length} bytes of "
                        "entries, not a whole number of 16-byte entries within the record", 0)
            return
        listed = sorted(struct.iter_unpack("<QQ", entries))
        if listed != self.last_chunk_index.get(channel_id, []):
            self.damage(pos, end - pos, "message index",
                        f"of channel {channel_id} lists {len(listed)} messages that do not match the "
                        f"{len(self.last_chunk_index.get(channel_id, []))} of the chunk at byte {self.last_chunk_pos}", 0)

    # -- the end of the file
    def data_end(self, pos: int) -> None:
        crc = self.u32(pos + 9)
        if crc != 0:
            actual = zlib.crc32(self.buf[:pos])
            if actual != crc and not self.out.damage:  # else explained by the damage found; the chunks have
                # CRCs of their own: only an unprotected byte (header, index, metadata) can be wrong here
                self.damage(0, pos, "data section", f"CRC mismatch: recorded 0x{crc:08x}, content 0x{actual:08x} "
                            "(a byte outside the chunks: header, message index or metadata)", 0)
        self.footer(self.footer_pos, data_end=pos)

    def footer(self, pos: int | None, data_end: int | None) -> None:
        if pos is None:
            where = data_end if data_end is not None else self.size
            self.truncate(f"no footer after the data section (byte {where} of {self.size}): "
                          "the summary section is cut")
            return
        if bytes(self.buf[self.size - len(MAGIC):]) != MAGIC:
            self.damage(self.size - len(MAGIC), len(MAGIC), "end magic", "not the MCAP magic", 0)
        summary_start, summary_crc = self.u64(pos + 9), self.u32(pos + 25)
        expected_start = data_end + _DATA_END_SIZE if data_end is not None else None
        if summary_start and expected_start is not None and summary_start != expected_start:
            self.damage(pos, _FOOTER_SIZE, "footer", f"summary start {summary_start}, expected {expected_start}", 0)
            return
        if not summary_start:
            return
        if summary_crc != 0:
            actual = zlib.crc32(self.buf[summary_start:pos + 1 + 8 + 16])
            if actual != summary_crc:
                self.damage(summary_start, pos + _FOOTER_SIZE - summary_start, "summary section",
                            f"CRC mismatch: recorded 0x{summary_crc:08x}, content 0x{actual:08x}", 0)
                return
        self.summary(summary_start, pos)

    def summary(self, start: int, stop: int) -> None:
        """An intact summary: the message count of its statistics; every metadata record it lists must have been read."""
        pos = start
        while pos + 9 <= stop:
            opcode, length = self.u8(pos), self.u64(pos + 1)
            if pos + 9 + length > stop:
                return
            content = bytes(self.buf[pos + 9:pos + 9 + length])
            if opcode == _STATISTICS:
                try:
                    self.out.expected_messages = int(_read(Statistics.read, content).message_count)
                except _Bad:
                    pass
            elif opcode in (_SCHEMA, _CHANNEL):  # the definitions, repeated: they may have been in a damaged chunk
                try:
                    record = _read(Schema.read if opcode == _SCHEMA else Channel.read, content)
                except _Bad:
                    pass
                else:
                    known = self.out.schemas if opcode == _SCHEMA else self.out.channels
                    known.setdefault(record.id, record)
            elif opcode == _METADATA_INDEX and len(content) >= 20:
                offset, size = struct.unpack_from("<QQ", content, 0)
                if offset not in self.metadata_at:
                    name = content[20:20 + struct.unpack_from("<I", content, 16)[0]].decode("utf-8", "replace")
                    self.damage(offset, size, "metadata record", f"{name!r}, listed by the summary, not found "
                                "there (a damaged opcode?)", 0)
            pos += 9 + length

    def finish(self) -> None:
        """The messages with their topics; those on a channel whose definition is lost count as damage."""
        out, orphans, where = self.out, 0, -1
        for pos, message in self.raw_messages:
            channel = out.channels.get(message.channel_id)
            if channel is None:
                orphans += 1
                where = pos if where < 0 else where
                continue
            schema = out.schemas.get(channel.schema_id)
            out.messages.append(RecordedMessage(
                topic=channel.topic, type_name=schema.name if schema else "", data=bytes(message.data),
                log_time_ns=message.log_time, publish_time_ns=message.publish_time, sequence=message.sequence,
                channel_id=message.channel_id))
        if orphans:
            self.damage(where, 0, "messages", f"{orphans} intact messages on channels whose definitions were in a "
                        "damaged part (and the file has no intact summary to repeat them)", orphans)
        self.raw_messages = []

    def check_rosbag2_metadata(self) -> None:
        """The ``rosbag2`` metadata record must count the messages the file holds (when nothing else is damaged)."""
        out = self.out
        if out.damage:
            return
        for offset, record in self.metadata_at.items():
            if record.name != "rosbag2":
                continue
            length = 9 + self.u64(offset + 1)
            try:
                info = yaml.safe_load(record.metadata.get("serialized_metadata", ""))
                info = info.get("rosbag2_bagfile_information", info)  # (metadata.yaml has this wrapper)
                said = int(info["message_count"])
            except Exception as err:  # not YAML, or not rosbag2's
                self.damage(offset, length, "rosbag2 metadata record", f"unreadable ({type(err).__name__})", 0)
                return
            if said != len(out.messages):
                self.damage(offset, length, "rosbag2 metadata record",
                            f"says {said} messages, the file holds {len(out.messages)}", 0)
            return
