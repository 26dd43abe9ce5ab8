"""Crash-safe MCAP recorder in the ROS 2 profile that rosbag2's MCAP storage plugin reads.

The file: profile ``ros2``; message encoding ``cdr``; one schema per type, encoding ``ros2msg``
with the full definition as rosbag2 writes it (:mod:`.msgdefs`); one channel per topic with the
``offered_qos_profiles`` and ``topic_type_hash`` metadata; at close a ``rosbag2`` metadata record
with ``serialized_metadata`` (:mod:`.rosbag2_format`), then the summary and footer. Chunks are
uncompressed (rosbag2's default), so ``ros2 bag``, Foxglove, ``rosbags`` and ``mcap_ros2`` all read it.

Integrity: every chunk carries the CRC of its records, and the data-end record the CRC of the whole
data section (header, chunks, indexes, metadata), the footer that of the summary; the reader
(:mod:`.reader`) checks all of them, so damage is found and named, never read as data.

Crash safety: a chunk is closed and handed to the OS when it reaches ``chunk_size`` bytes, and a
background thread closes the open chunk at least every ``flush_period_s`` (0.5 s) and fsyncs, so a
SIGKILL loses at most the messages of the last ``flush_period_s``; everything before is complete
records that :func:`~.recover.recover` (or any MCAP reader in linear mode) reads back.

Failures: :meth:`McapRecorder.open` raises :class:`RecorderError` naming the path and the reason
(unwritable directory, disk full, ...). Once open, an I/O error while writing (disk full, file too
large) is logged once, the recorder disables itself (``active`` False, ``error`` set) and every
later ``write`` is a no-op returning False: recording never raises into the planner.
"""
from __future__ import annotations

import atexit
import logging
import os
import threading
from pathlib import Path
from typing import Any, Callable

from ..paths import default_log_path  # noqa: F401  (re-exported: the rule lives in uav_cell_planner.paths)
from .bag_writer import DEFAULT_CHUNK_SIZE, BagWriter
from .msgdefs import DefinitionNotFoundError
from .rosbag2_format import as_qos
#: Default upper bound on the age of a message that is not yet on disk, s.
DEFAULT_FLUSH_PERIOD_S = 0.5

_LOG = logging.getLogger("uav_cell_planner.log")


class RecorderError(RuntimeError):
    """The log file cannot be created or written (raised by :meth:`McapRecorder.open`)."""


def normalize_topic(topic: str) -> str:
    """Fully qualified topic name, as rosbag2 stores it (``planned_path`` -> ``/planned_path``)."""
    if not topic or not isinstance(topic, str):
        raise ValueError(f"topic must be a non-empty string, got {topic!r}")
    return topic if topic.startswith("/") else "/" + topic


class McapRecorder:
    """Records CDR messages into one MCAP file (see the module docstring for the format).

    Thread safe: the planner's callbacks and the flush thread may call it concurrently.

    :param chunk_size: bytes after which a chunk is closed and written.
    :param flush_period_s: the open chunk is written and fsynced at least this often, s;
        0 writes every message at once (one chunk per message).
    :param on_error: called once with a one-line message when the recorder disables itself
        (default: :mod:`logging`); pass ``node.get_logger().error`` in a node.
    """

    def __init__(
        self,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        flush_period_s: float = DEFAULT_FLUSH_PERIOD_S,
        on_error: Callable[[str], Any] | None = None,
    ) -> None:
        if chunk_size <= 0:
            raise ValueError(f"chunk_size must be > 0 bytes, got {chunk_size!r}")
        if not flush_period_s >= 0:
            raise ValueError(f"flush_period_s must be >= 0 s, got {flush_period_s!r}")
        self.chunk_size = int(chunk_size)
        self.flush_period_s = float(flush_period_s)
        self._on_error = on_error or _LOG.error
        self._lock = threading.RLock()
        self._bag: BagWriter | None = None
        self._file: Any = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._sync_fd: int | None = None
        #: Path of the open (or last) file.
        self.path: Path | None = None
        #: Why the recorder disabled itself, or ``''``.
        self.error = ""

    # ----------------------------------------------------------------- lifecycle
    def open(self, path: str | os.PathLike) -> "McapRecorder":
        """Create ``path`` (and its directory) and write the MCAP header; raise :class:`RecorderError`."""
        with self._lock:
            if self._bag is not None:
                raise RecorderError(f"recorder is already recording to {str(self.path)!r}")
            target = Path(path)
            try:
                if target.is_dir():
                    raise IsADirectoryError(21, "is a directory")
                target.parent.mkdir(parents=True, exist_ok=True)
                stream = open(target, "wb")
            except OSError as err:
                raise RecorderError(f"cannot create MCAP log {str(target)!r}: {err.strerror or err}") from err
            bag = BagWriter(stream, self.chunk_size, target.name)
            try:
                bag.start()
                stream.flush()
                os.fsync(stream.fileno())
            except OSError as err:
                try:
                    stream.close()
                except OSError:
                    pass
                raise RecorderError(f"cannot write MCAP log {str(target)!r}: {err.strerror or err}") from err
            self._bag, self._file, self.path, self.error = bag, stream, target, ""
            self._stop.clear()
            if self.flush_period_s > 0:
                # The flush thread fsyncs its own descriptor outside the lock, so that a slow disk
                # never blocks a writer; it stays valid until close() has joined the thread.
                self._sync_fd = os.dup(stream.fileno())
                self._thread = threading.Thread(target=self._flush_loop, name="mcap-flush", daemon=True)
                self._thread.start()
            atexit.register(self.close)
        return self

    def close(self) -> None:
        """Write the rosbag2 metadata, summary and footer and close the file (idempotent)."""
        self._stop.set()
        thread, self._thread = self._thread, None
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=5.0)
        sync_fd, self._sync_fd = self._sync_fd, None
        if sync_fd is not None:
            os.close(sync_fd)
        with self._lock:
            bag, stream = self._bag, self._file
            self._bag = self._file = None
            if bag is None:
                return
            try:
                bag.finish()
                os.fsync(stream.fileno())
            except OSError as err:
                self._report(f"MCAP log {str(self.path)!r} could not be closed cleanly: {err.strerror or err}")
            finally:
                try:
                    stream.close()
                except OSError:
                    pass
        atexit.unregister(self.close)

    def __enter__(self) -> "McapRecorder":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def active(self) -> bool:
        """True while a file is open and writable."""
        return self._bag is not None

    # ----------------------------------------------------------------- writing
    def add_topic(self, topic: str, type_name: str, qos: Any = None) -> bool:
        """Declare a topic (schema + channel) before its first message; False if not recording."""
        with self._lock:
            if self._bag is None:
                return False
            bag, name, profile = self._bag, normalize_topic(topic), as_qos(qos)
            try:
                return self._guard(lambda: bag.add_topic(name, type_name, profile))
            except DefinitionNotFoundError as err:
                self._report(f"MCAP log: topic {name!r} not recorded: {err}")
                return False

    def write(
        self,
        topic: str,
        type_name: str,
        data: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        qos: Any = None,
    ) -> bool:
        """Record one CDR-serialized message; False if not recording or it failed (never raises on I/O).

        :param topic: topic name (made absolute, ``/planned_path``).
        :param type_name: ``pkg/msg/Type``, e.g. ``nav_msgs/msg/Path``.
        :param data: the CDR bytes exactly as received or as ``serialize_message`` gives them (an rclpy
            message: :func:`uav_cell_planner.ros.flight_log.codec.write_message`).
        :param log_time_ns: receive (or record) time, ns since the Unix epoch (the node's clock).
        :param publish_time_ns: publication time, ns; default ``log_time_ns``.
        :param qos: the QoS the topic is offered with (first message of a topic fixes it):
            :class:`~.rosbag2_format.Qos`, ``rclpy.qos.QoSProfile`` or a rosbag2 dict.
        """
        with self._lock:
            bag = self._bag
            if bag is None:
                return False
            name = normalize_topic(topic)
            if name not in bag.channel_ids:
                if not self.add_topic(name, type_name, qos):
                    return False
            elif bag.topics[name].type_name != type_name:
                self._report(
                    f"MCAP log: message of type {type_name!r} on {name!r} dropped, the topic has type "
                    f"{bag.topics[name].type_name!r}"
                )
                return False
            log_ns = int(log_time_ns)
            pub_ns = log_ns if publish_time_ns is None else int(publish_time_ns)
            ok = self._guard(lambda: bag.add_message(name, bytes(data), log_ns, pub_ns))
            if ok and self.flush_period_s == 0:
                ok = self._guard(lambda: self._flush_locked(fsync=False))
            return ok

    def add_metadata(self, name: str, data: dict[str, str]) -> bool:
        """Write a metadata record (name, string map) now; False if not recording or it failed."""
        with self._lock:
            bag = self._bag
            if bag is None:
                return False
            items = {str(k): str(v) for k, v in data.items()}
            return self._guard(lambda: bag.writer.add_metadata(name, items))

    def flush(self, fsync: bool = True) -> bool:
        """Close the open chunk and hand everything to the OS (and the disk if ``fsync``)."""
        with self._lock:
            if self._bag is None:
                return False
            return self._guard(lambda: self._flush_locked(fsync))

    # ----------------------------------------------------------------- internals
    def _flush_locked(self, fsync: bool) -> None:
        bag = self._bag
        if bag is None:
            return
        if bag.pending:
            bag.writer.flush()
            bag.pending = False
            if fsync:
                os.fsync(self._file.fileno())

    def _flush_loop(self) -> None:
        while not self._stop.wait(self.flush_period_s):
            with self._lock:
                if self._bag is None:
                    return
                pending = self._bag.pending
                if not (pending and self._guard(lambda: self._flush_locked(fsync=False))):
                    continue
            try:
                os.fsync(self._sync_fd)  # type: ignore[arg-type]  # None once closed: the TypeError below
            except (OSError, TypeError) as err:
                with self._lock:
                    if self._bag is not None:
                        self._disable(f"MCAP log {str(self.path)!r} disabled after a write error: {err}; "
                                      "planning goes on without recording")
                return

    def _guard(self, action: Callable[[], None]) -> bool:
        """Run ``action``; on an I/O error disable the recorder and report once."""
        try:
            action()
            return True
        except OSError as err:
            self._disable(f"MCAP log {str(self.path)!r} disabled after a write error: {err.strerror or err}; "
                          "planning goes on without recording")
            return False

    def _disable(self, message: str) -> None:
        self.error = message
        stream, self._bag, self._file = self._file, None, None
        self._stop.set()
        try:
            if stream is not None:
                stream.close()
        except OSError:
            pass
        self._report(message)

    def _report(self, message: str) -> None:
        try:
            self._on_error(message)
        except Exception:  # a broken logger must not break the planner either
            pass
