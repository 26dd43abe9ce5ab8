"""What a mission transfer reports: how it ended (:class:`UploadStatus`), where (:class:`Phase`), what
the vehicle holds afterwards (:class:`VehicleMission`), all in one :class:`UploadResult`; and the
observer type of the messages a transfer sends and receives (:data:`MessageObserver`).
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any, Callable

from .mission import MissionItem

#: ``on_message(direction, fields)`` observer of a transfer: ``direction`` is ``"sent"`` or
#: ``"received"``, ``fields`` the message as ``pymavlink`` ``to_dict()`` (``mavpackettype`` = kind).
MessageObserver = Callable[[str, dict], None]


class UploadStatus(str, enum.Enum):
    """How an upload ended. Only ``SUCCESS`` means the vehicle holds exactly our mission."""

    SUCCESS = "SUCCESS"
    NO_HEARTBEAT = "NO_HEARTBEAT"            #: no autopilot heartbeat within heartbeat_timeout_s
    TIMEOUT = "TIMEOUT"                      #: the vehicle stopped answering (retries or budget exhausted)
    ERROR_ACK = "ERROR_ACK"                  #: the vehicle answered a MISSION_ACK other than ACCEPTED
    PROTOCOL_ERROR = "PROTOCOL_ERROR"        #: the vehicle broke the protocol (kept asking for item >= count)
    READBACK_MISMATCH = "READBACK_MISMATCH"  #: accepted, but what the vehicle holds differs from ours
    CANCELLED = "CANCELLED"                  #: cancelled by the caller (e.g. a newer plan)
    CONNECTION_ERROR = "CONNECTION_ERROR"    #: the link could not be opened or written
    INVALID_MISSION = "INVALID_MISSION"      #: our items are not a valid mission (seq, count)
    SIGNING_REQUIRED = "SIGNING_REQUIRED"    #: the vehicle signs (MAVLink 2) and ignores us: no key, or a wrong one


class VehicleMission(str, enum.Enum):
    """What the vehicle holds when a transfer ends, as far as a read-back showed it."""

    OURS = "OURS"          #: read back: exactly our mission
    EMPTY = "EMPTY"        #: read back: no mission (cleared after a failed upload; home only on ArduPilot)
    OTHER = "OTHER"        #: read back: a mission that is not ours (``vehicle_items`` items)
    UNKNOWN = "UNKNOWN"    #: not read back (no answer, cancelled, or nothing was tried)


class Phase(str, enum.Enum):
    """Where a transfer is (and, in a result, where it ended)."""

    HEARTBEAT = "HEARTBEAT"
    CLEAR = "CLEAR"
    COUNT = "COUNT"
    ITEMS = "ITEMS"
    ACK = "ACK"
    READBACK_COUNT = "READBACK_COUNT"
    READBACK_ITEMS = "READBACK_ITEMS"
    CLEANUP = "CLEANUP"
    DONE = "DONE"


@dataclass(frozen=True)
class UploadResult:
    """Outcome of one upload.

    :param status: the named outcome.
    :param message: one human-readable line saying why (and, after a failure, what the vehicle holds).
    :param phase: the phase the transfer ended in (for a failure: where it failed, before any cleanup).
    :param mav_result: MAV_MISSION_RESULT name for ``ERROR_ACK`` (e.g. ``MAV_MISSION_NO_SPACE``).
    :param upload_s: wall time from the first MISSION_COUNT to the ACCEPTED ack, s (NaN if never).
    :param readback_s: wall time of the last read-back, s (NaN if never).
    :param total_s: wall time of the whole transfer including the heartbeat wait and cleanup, s.
    :param retries: messages we re-sent after a timeout, all phases (restarts included).
    :param item_count: items in the mission.
    :param target: (sysid, compid) of the autopilot, (0, 0) if none was found.
    :param readback: the items read back from the vehicle (empty if not read).
    :param vehicle_holds: what the vehicle holds now, from a read-back (``UNKNOWN`` if none answered).
    :param vehicle_items: how many items the vehicle reported on that read-back (-1 if unknown).
    """

    status: UploadStatus
    message: str
    phase: Phase
    mav_result: str | None = None
    upload_s: float = math.nan
    readback_s: float = math.nan
    total_s: float = math.nan
    retries: int = 0
    item_count: int = 0
    target: tuple[int, int] = (0, 0)
    readback: tuple[MissionItem, ...] = field(default=(), repr=False)
    vehicle_holds: VehicleMission = VehicleMission.UNKNOWN
    vehicle_items: int = -1

    @property
    def ok(self) -> bool:
        """True only for a verified upload."""
        return self.status is UploadStatus.SUCCESS

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly summary (no items); times never reached are None."""
        def sec(v: float) -> float | None:
            return None if math.isnan(v) else v

        return {"status": self.status.value, "message": self.message, "phase": self.phase.value,
                "mav_result": self.mav_result, "upload_s": sec(self.upload_s), "readback_s": sec(self.readback_s),
                "total_s": sec(self.total_s), "retries": self.retries, "item_count": self.item_count,
                "target": list(self.target), "vehicle_holds": self.vehicle_holds.value,
                "vehicle_items": self.vehicle_items}
