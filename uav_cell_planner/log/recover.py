"""Rewrite a truncated or damaged MCAP log into a valid, indexed file with every intact message
(``uav-cell-replay --recover``)."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .bag_writer import DEFAULT_CHUNK_SIZE, BagWriter
from .contents import LogContents
from .reader import read_log
from .recorder import RecorderError
from .rosbag2_format import Qos, parse_offered_qos_profiles


class NothingRecoveredError(RecorderError):
    """:func:`recover` found no intact message in its input (cut inside the first chunk, only the magic, ...)."""


def recover(in_path: str | os.PathLike, out_path: str | os.PathLike) -> LogContents:
    """Rewrite a truncated or damaged log into a valid, indexed MCAP file at ``out_path``.

    Every intact message is kept, with its channel metadata, schema text and times; what is damaged
    (a chunk whose CRC does not match, unreadable bytes: see :mod:`.reader`) is dropped and listed
    in the returned contents' ``damage`` (how many messages and bytes); the ``rosbag2`` metadata
    record is rebuilt from what was kept. ``out_path`` appears only when complete (written to a
    temporary file beside it, then renamed).

    :raises ~.reader.LogReadError: ``in_path`` is not an MCAP file.
    :raises NothingRecoveredError: ``in_path`` holds no intact message (``out_path`` is not written).
    :raises RecorderError: ``out_path`` cannot be written, or is ``in_path``.
    """
    contents = read_log(in_path)
    target = Path(out_path)
    if target.resolve() == Path(in_path).resolve():
        raise RecorderError(f"recover would overwrite its input {str(target)!r}; give another output path")
    if not contents.messages:
        raise NothingRecoveredError(f"nothing to recover from {str(in_path)!r}: no intact message "
                                    f"({contents.state()})")
    temporary: Path | None = None
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile("wb", dir=target.parent, prefix=f".{target.name}.", suffix=".part",
                                         delete=False) as stream:
            temporary = Path(stream.name)
            bag = BagWriter(stream, DEFAULT_CHUNK_SIZE, target.name)
            bag.start()
            for channel in contents.channels.values():
                schema = contents.schemas.get(channel.schema_id)
                if schema is None:
                    continue
                profiles = parse_offered_qos_profiles(channel.metadata.get("offered_qos_profiles", ""))
                bag.add_topic(channel.topic, schema.name, profiles[0] if profiles else Qos(),
                              schema_text=schema.data.decode("utf-8", errors="replace"),
                              type_digest=channel.metadata.get("topic_type_hash", ""))
            for msg in contents.messages:
                if msg.topic in bag.channel_ids:
                    bag.add_message(msg.topic, msg.data, msg.log_time_ns, msg.publish_time_ns, msg.sequence)
            for meta in contents.metadata:
                if meta.name != "rosbag2":
                    bag.writer.add_metadata(meta.name, dict(meta.metadata))
            bag.finish()
            os.fsync(stream.fileno())
        os.replace(temporary, target)
        temporary = None
    except OSError as err:
        raise RecorderError(f"cannot write recovered log {str(target)!r}: {err.strerror or err}") from err
    finally:
        if temporary is not None:
            temporary.unlink(missing_ok=True)
    return contents
