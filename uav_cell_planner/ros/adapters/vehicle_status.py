"""What ``/diagnostics`` ``uav_cell_planner: mavlink`` says about the vehicle adapter's uploads: the
:class:`UploadBoard` (state, message, last result, counts, what the vehicle holds from the last
read-back) and the phrases it is told in (:func:`holds_phrase`, :func:`reason_of`, :func:`summary`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ...mavlink.results import UploadResult, UploadStatus, VehicleMission
from ..adapter import diagnostic_status
from .vehicle_params import MavlinkConfig

DIAGNOSTIC_NAME = "uav_cell_planner: mavlink"


def json_safe(value: Any) -> Any:
    """``value``, NaN as None (for a JSON record)."""
    return None if isinstance(value, float) and math.isnan(value) else value


def holds_phrase(holds: VehicleMission, plan: int, items: int) -> str:
    """What the vehicle holds, from a read-back, as the /diagnostics message says it."""
    if holds is VehicleMission.OURS:
        return f"plan {plan} (read back)"
    if holds is VehicleMission.EMPTY:
        return "nothing (cleared)"
    if holds is VehicleMission.OTHER:
        return f"another mission ({items} items, read back)"
    return "unknown (no read-back)"


def reason_of(result: UploadResult) -> str:
    """The named reason of a failed upload: ``NO_HEARTBEAT``, ``ERROR_ACK:MAV_MISSION_NO_SPACE``, ..."""
    if result.status is UploadStatus.ERROR_ACK and result.mav_result:
        return f"{result.status.value}:{result.mav_result}"
    return result.status.value


def summary(result: UploadResult) -> str:
    """One line on an upload: items and timings when verified, else the named reason."""
    if result.ok:
        return (f"{result.item_count} items uploaded and verified (upload {result.upload_s:.3f} s, "
                f"read-back {result.readback_s:.3f} s, {result.retries} retries)")
    return f"{reason_of(result)}: {result.message}"


@dataclass
class UploadBoard:
    """The uploads as /diagnostics shows them (the adapter guards it with its lock).

    :param holds: what the vehicle holds from the last read-back: (kind, plan, items reported).
    :param build_ms: wall time of the last mission build, ms.  :param plan_to_result_s: wall time
        from a plan to its upload's result, s.
    """

    state: str = "inactive"
    message: str = "inactive: MAVLink link closed"
    last: UploadResult | None = None
    last_plan: int = 0        # plan of the last upload started
    latest_plan: int = 0      # newest plan seen
    verified_plan: int = 0    # plan the vehicle was last read back to hold
    items: int = 0
    build_ms: float = math.nan
    plan_to_result_s: float = math.nan
    counts: dict[str, int] = field(default_factory=lambda: {"verified": 0, "failed": 0, "cancelled": 0})
    wpl_error: str = ""
    holds: tuple[VehicleMission, int, int] = (VehicleMission.UNKNOWN, 0, -1)

    def values(self, config: MavlinkConfig, link_open: bool, wpl: str) -> dict[str, object]:
        """The key/values of the status (call under the owner's lock)."""
        return {
            "status": self.state, "url": config.url, "mode": config.mode, "plan": self.last_plan,
            "latest_plan": self.latest_plan, "verified_plan": self.verified_plan,
            "items": self.items, "build_ms": self.build_ms, "wpl": wpl,
            "uploads_verified": self.counts["verified"], "uploads_failed": self.counts["failed"],
            "uploads_cancelled": self.counts["cancelled"], "plan_to_result_s": self.plan_to_result_s,
            "vehicle_holds": self.holds[0].value, "vehicle_holds_plan": self.holds[1],
            "vehicle_items": self.holds[2], "link": "open" if link_open else "closed",
        }


def board_status(config: MavlinkConfig, state: str, message: str, last: UploadResult | None,
                 values: dict[str, object], wpl_error: str, hardware_id: str) -> Any:
    """``uav_cell_planner: mavlink``: OK verified / uploading / idle / disabled, ERROR with the reason."""
    if not config.enabled:
        state, message = "disabled", "disabled (mavlink_url is empty)"
        values["status"] = state
    if last is not None:
        values |= {"reason": "" if last.ok else reason_of(last), "result": last.status.value,
                   "upload_s": last.upload_s, "readback_s": last.readback_s, "total_s": last.total_s,
                   "retries": last.retries, "target": f"{last.target[0]}/{last.target[1]}"}
    values["wpl_error"] = wpl_error
    lost = values.get("records_not_published", 0)  # MAVLink records missing from the log
    level = "ERROR" if state == "failed" else "WARN" if wpl_error or state == "cancelled" or lost else "OK"
    return diagnostic_status(level, DIAGNOSTIC_NAME, message or state, hardware_id, values)
