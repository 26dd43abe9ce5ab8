"""Running mission transfers: the one path (:func:`run_transfer`: a transfer on a channel of a
:class:`~.link.VehicleLink`), over a URL (:func:`upload_mission`), or on a worker thread
(:class:`MissionUploader`, made for the ROS node, on its own link or a shared one). The protocol
itself is :mod:`.transfer`.
"""
from __future__ import annotations

import threading
import time
import traceback
from typing import Any, Callable, Sequence

from .compare import compare_items
from .connection import GCS_COMPONENT_ID, GCS_SYSTEM_ID, open_link
from .link import LinkError, VehicleLink
from .mission import MissionItem
from .results import MessageObserver, Phase, UploadResult, UploadStatus, VehicleMission
from .signing import read_signing_key, signing_key
from .transfer import (DEFAULT_HEARTBEAT_TIMEOUT_S, DEFAULT_ITEM_TIMEOUT_S, DEFAULT_RETRIES, DEFAULT_TIMEOUT_S,
                       MissionTransfer)
from .urls import URL_PREFIXES, check_url

__all__ = ["DEFAULT_HEARTBEAT_TIMEOUT_S", "DEFAULT_ITEM_TIMEOUT_S", "DEFAULT_RETRIES", "DEFAULT_TIMEOUT_S",
           "GCS_COMPONENT_ID", "GCS_SYSTEM_ID", "URL_PREFIXES", "MessageObserver", "MissionTransfer",
           "MissionUploader", "Phase", "UploadResult", "UploadStatus", "VehicleMission", "check_url", "compare_items",
           "open_link", "read_signing_key", "run_transfer", "signing_key", "upload_mission"]

#: A link closed after a transfer ending so (the own link of a :class:`MissionUploader` is then
#: reopened for the next job: e.g. a TCP peer that went away, or a vehicle that never answered).
REOPEN_AFTER = frozenset({UploadStatus.NO_HEARTBEAT, UploadStatus.CONNECTION_ERROR, UploadStatus.TIMEOUT,
                          UploadStatus.SIGNING_REQUIRED})


def run_transfer(link: VehicleLink, items: Sequence[MissionItem], **options: Any) -> UploadResult:
    """Run one :class:`~.transfer.MissionTransfer` of ``items`` on a channel of ``link`` (blocking):
    the one way every upload and read-back of the package reaches a vehicle.

    An autopilot whose heartbeat the link heard within ``heartbeat_timeout_s`` (and that matches
    ``target_system`` / ``target_component`` if given) is the target at once (no heartbeat wait).

    :param options: keyword arguments of :class:`MissionTransfer` (timeouts, retries, cancel, ...).
    :returns: the result; ``CONNECTION_ERROR`` if the link is closed; never raises for link or
        vehicle problems.
    """
    if link.closed:
        return UploadResult(UploadStatus.CONNECTION_ERROR, link.lost or f"link to {link.url} closed",
                            Phase.HEARTBEAT, total_s=0.0, item_count=len(items))
    options = dict(options)
    t = link.telemetry()
    window = options.get("heartbeat_timeout_s", DEFAULT_HEARTBEAT_TIMEOUT_S)
    want = (options.get("target_system", 0), options.get("target_component", 0))
    if not options.get("target_heard") and t.target != (0, 0) and time.monotonic() - t.heartbeat_wall_s <= window \
            and want[0] in (0, t.target[0]) and want[1] in (0, t.target[1]):
        options.update(target_system=t.target[0], target_component=t.target[1], target_heard=True)
    with link.channel() as channel:
        return MissionTransfer(channel, items, **options).run()


def _not_opened(url: str, err: Exception, began: float, items: Sequence[MissionItem]) -> UploadResult:
    return UploadResult(UploadStatus.CONNECTION_ERROR, str(err) if isinstance(err, LinkError) else
                        f"cannot open {url}: {err}", Phase.HEARTBEAT, total_s=time.monotonic() - began,
                        item_count=len(items))


def upload_mission(url: str, items: Sequence[MissionItem], *, signing_key: bytes | None = None,
                   **options: Any) -> UploadResult:
    """Upload ``items`` to the autopilot at ``url`` and verify them by reading them back (blocking):
    :func:`run_transfer` on a :class:`~.link.VehicleLink` opened for it and closed after.

    :param url: connection string, e.g. ``udpout:127.0.0.1:14550``, ``tcp:127.0.0.1:5760``,
        MAVSDK's ``udp://:14540`` (see :func:`check_url`).
    :param items: the mission, seq 0..n-1.
    :param signing_key: 32-byte MAVLink 2 signing key (:func:`signing_key`, :func:`read_signing_key`),
        or None for an unsigned link.
    :param options: keyword arguments of :class:`MissionTransfer` (timeouts, retries, cancel, ...).
    :returns: the result; never raises for link or vehicle problems.
    :raises ValueError: a malformed ``url``, key or option.
    """
    check_url(url)
    MissionTransfer(None, items, **options)  # a bad option is a ValueError before any link is opened
    began = time.monotonic()
    try:
        link = VehicleLink(url, signing_key=signing_key)
    except LinkError as err:
        return _not_opened(url, err, began, items)
    with link:
        return run_transfer(link, items, **options)


class MissionUploader:
    """Runs uploads off the caller's thread; a newer mission cancels the one in flight.

    Made for a ROS node: :meth:`submit` returns at once, the upload runs on a worker thread and
    ``callback(job_id, result)`` is called *on that worker thread* when it ends (hand it to your
    executor if it touches ROS state). A job superseded by a newer :meth:`submit` (running or
    still waiting) ends ``CANCELLED`` and is reported too, so every job id gets exactly one result.

    Every job runs on a :class:`~.link.VehicleLink` by :func:`run_transfer` (the one upload path):
    a shared one (``link``), or the uploader's own. With ``keep_link`` its own link stays open
    between jobs, as a ground station's does: its reader thread keeps reading it and sends our
    1 Hz GCS heartbeat (so an autopilot's GCS failsafe does not see the ground station come and
    go), and a job whose target was heard within ``heartbeat_timeout_s`` skips the wait for its
    heartbeat (up to 1 s at 1 Hz). The own link is reopened after ``NO_HEARTBEAT``,
    ``CONNECTION_ERROR``, ``TIMEOUT`` or ``SIGNING_REQUIRED`` (:data:`REOPEN_AFTER`).

    :param url: pymavlink connection string (see :func:`upload_mission`).
    :param callback: called with ``(job_id, UploadResult)`` once per submitted job.
    :param keep_link: keep the link open between jobs (see above); default: one link per job.
    :param link: run every job on this :class:`~.link.VehicleLink` instead of an own link (it is
        not closed here; ``url`` only names it; its signing is the link's own).
    :param signing_key: 32-byte MAVLink 2 signing key, or None (see :func:`upload_mission`).
    :param options: keyword arguments of :class:`MissionTransfer` (not ``cancel``, ``target_heard``).
    :raises ValueError: a malformed ``url``, key or option.
    """

    def __init__(self, url: str, callback: Callable[[int, UploadResult], None], keep_link: bool = False,
                 link: Any = None, signing_key: bytes | None = None, **options: Any) -> None:
        check_url(url)
        if signing_key is not None and (not isinstance(signing_key, bytes) or len(signing_key) != 32):
            raise ValueError("signing_key must be 32 bytes (see signing_key())")
        self._signing_key = signing_key
        for name in ("cancel", "target_heard"):
            if name in options:
                raise ValueError(f"MissionUploader manages {name} itself; do not pass {name}=")
        MissionTransfer(None, (), **options)  # validates the options now, not in the worker
        self.keep_link = keep_link
        self._shared: VehicleLink | None = link
        self._own: VehicleLink | None = None  # the uploader's own link (worker thread)
        self.url = url
        self.callback = callback
        self.options = options
        self._cv = threading.Condition()
        self._pending: tuple[int, tuple[MissionItem, ...]] | None = None
        self._job_options: dict[int, tuple[bool, int | None, int | None, bool | None,
                                          Callable[[threading.Event], None] | None]] = {}
        self._reports: list[tuple[int, UploadResult]] = []
        self._running_cancel: threading.Event | None = None
        self._running_id: int | None = None
        self._next_id = 1
        self._closed = False
        self._thread = threading.Thread(target=self._work, name="mission-uploader", daemon=True)
        self._thread.start()

    @property
    def busy(self) -> bool:
        """True while a job is running or waiting."""
        with self._cv:
            return self._pending is not None or self._running_id is not None

    def submit(self, items: Sequence[MissionItem], clear_first: bool = True, partial_from: int | None = None,
               partial_to: int | None = None, home_item: bool | None = None,
               before: Callable[[threading.Event], None] | None = None) -> int:
        """Queue ``items`` for upload, cancelling any earlier job; returns the new job id.

        :param clear_first: send MISSION_CLEAR_ALL first; False for a mission replaced in flight
            (ArduPilot refuses to clear the mission it is flying in AUTO).
        :param partial_from: send only the items from this seq on (see :class:`~.transfer.MissionTransfer`),
            up to ``partial_to`` (default: the last).
        :param home_item: item 0 is home (the read-back compares only its command); None: the uploader's option.
        :param before: called on the worker thread just before the transfer starts, with the job's cancel
            event (it may wait: e.g. :func:`~.restart_gate.wait_clear_to_restart`).
        """
        with self._cv:
            if self._closed:
                raise RuntimeError("MissionUploader is closed")
            job_id = self._next_id
            self._next_id += 1
            self._drop_pending("superseded by a newer mission before it started")
            self._pending = (job_id, tuple(items))
            self._job_options[job_id] = (clear_first, partial_from, partial_to, home_item, before)
            if self._running_cancel is not None:
                self._running_cancel.set()
            self._cv.notify_all()
        return job_id

    def cancel(self) -> None:
        """Cancel the running and the waiting job (both are reported ``CANCELLED``)."""
        with self._cv:
            self._drop_pending("cancelled before it started")
            if self._running_cancel is not None:
                self._running_cancel.set()
            self._cv.notify_all()

    def cancel_job(self, job_id: int) -> bool:
        """Cancel job ``job_id`` if it is still waiting or running (reported ``CANCELLED``); True if it was."""
        with self._cv:
            if self._pending is not None and self._pending[0] == job_id:
                self._drop_pending("cancelled before it started")
                self._cv.notify_all()
                return True
            if self._running_id == job_id and self._running_cancel is not None:
                self._running_cancel.set()
                return True
        return False

    def close(self, timeout_s: float = 5.0) -> None:
        """Cancel everything, report it, and stop the worker thread (waits up to ``timeout_s``)."""
        with self._cv:
            self._drop_pending("cancelled: uploader closed")
            if self._running_cancel is not None:
                self._running_cancel.set()
            self._closed = True
            self._cv.notify_all()
        self._thread.join(timeout_s)

    def _drop_pending(self, why: str) -> None:
        if self._pending is not None:
            job_id, items = self._pending
            self._reports.append((job_id, UploadResult(UploadStatus.CANCELLED, why, Phase.HEARTBEAT, total_s=0.0,
                                                       item_count=len(items))))
            self._pending = None

    def _work(self) -> None:
        try:
            self._serve()
        finally:
            self._close_link()

    def _serve(self) -> None:
        while True:
            with self._cv:
                if self._pending is None and not self._reports and not self._closed:
                    self._cv.wait()
                reports, self._reports = self._reports, []
                job, self._pending = self._pending, None
                if job is None and not reports and self._closed:
                    return
                cancel = threading.Event()
                if job is not None:
                    self._running_cancel, self._running_id = cancel, job[0]
            for job_id, result in reports:
                self._report(job_id, result)
            if job is None:
                continue
            job_id, items = job
            with self._cv:
                clear_first, partial_from, partial_to, home_item, before = self._job_options.pop(
                    job_id, (True, None, None, None, None))
            try:
                if before is not None:
                    before(cancel)
                result = self._upload(items, cancel, clear_first, partial_from, partial_to, home_item)
            except Exception as err:  # a bug must not kill the worker silently
                result = UploadResult(UploadStatus.CONNECTION_ERROR, f"uploader failed: {err!r}", Phase.HEARTBEAT,
                                      item_count=len(items))
            with self._cv:
                self._running_cancel, self._running_id = None, None
            self._report(job_id, result)

    def _upload(self, items: Sequence[MissionItem], cancel: threading.Event, clear_first: bool = True,
                partial_from: int | None = None, partial_to: int | None = None,
                home_item: bool | None = None) -> UploadResult:
        options = dict(self.options) | {"clear_first": clear_first, "partial_from": partial_from,
                                        "partial_to": partial_to}
        if home_item is not None:
            options["home_item"] = home_item
        link = self._shared
        if link is None:
            began = time.monotonic()
            if self._own is None or self._own.closed:
                self._close_link()
                try:
                    self._own = VehicleLink(self.url, signing_key=self._signing_key)
                except LinkError as err:
                    return _not_opened(self.url, err, began, items)
            link = self._own
        result = run_transfer(link, items, cancel=cancel, **options)
        if link is self._own and (not self.keep_link or result.status in REOPEN_AFTER):
            self._close_link()
        return result

    def _close_link(self) -> None:
        link, self._own = self._own, None
        if link is not None:
            link.close()

    def _report(self, job_id: int, result: UploadResult) -> None:
        try:
            self.callback(job_id, result)
        except Exception:  # the caller's bug; keep the worker alive
            traceback.print_exc()
