"""What the vehicle adapter writes besides /diagnostics: the mission files next to the flight log
(QGC WPL 110 and a QGroundControl ``.plan``, each replaced atomically) and the MAVLink records on
``mavlink/mission`` (diagnostic_msgs/DiagnosticArray, one DiagnosticStatus per message sent or
received, name ``mavlink/<direction>/<kind>``, values as text), which the MCAP recorder writes. A
record that cannot be published (so it is missing from the log too) is counted in
:attr:`MissionOutputs.records_not_published` (on /diagnostics) and its error logged once.
"""
from __future__ import annotations

import os
import threading
from typing import Any, Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.qos import QoSProfile

from ...mavlink.mission import BuiltMission
from ...mavlink.qgc_plan import write_plan
from ...mavlink.wpl import write_wpl

#: Suffixes of the mission files after the log's base name.
WPL_SUFFIX = "_mission.waypoints"
PLAN_SUFFIX = "_mission.plan"
#: The topic of the MAVLink records (relative: it follows the node's namespace, one vehicle each).
MAVLINK_TOPIC = "mavlink/mission"
#: Messages recorded in the MCAP log, by direction (the read-back's requests and items are not).
RECORDED = {"sent": frozenset({"MISSION_CLEAR_ALL", "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ACK"}),
            "received": frozenset({"MISSION_ACK"})}


class MissionOutputs:
    """The mission files and the MAVLink records of one node (see the module docstring)."""

    def __init__(self, node: Any) -> None:
        self.node = node
        self.wpl_path = node.run_file(WPL_SUFFIX)
        self.plan_path = node.run_file(PLAN_SUFFIX)
        self._qos = QoSProfile(depth=100)
        self._pub = node.create_publisher(DiagnosticArray, MAVLINK_TOPIC, self._qos)
        self._lock = threading.Lock()
        #: MAVLink records that could not be published (missing from the log too), count.
        self.records_not_published = 0
        self._publish_error = ""  # the last reason, logged when it changes

    def write_files(self, built: BuiltMission) -> str:
        """Write both files; '' or the first error (``cannot write PATH: why``)."""
        error = ""
        for path, write in ((self.wpl_path, lambda p: write_wpl(p, built.items)),
                            (self.plan_path, lambda p: write_plan(p, built))):
            tmp = path.with_name(path.name + ".tmp")
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                write(tmp)
                os.replace(tmp, path)
            except (OSError, ValueError) as err:
                error = error or f"cannot write {path}: {getattr(err, 'strerror', None) or err}"
        return error

    def record_message(self, direction: str, fields: dict) -> None:
        """``on_message`` observer of the transfers (uploader thread): the recorded kinds are published."""
        kind = str(fields.get("mavpackettype", ""))
        if kind not in RECORDED[direction]:
            return
        self.publish_record(direction, kind, {k: v for k, v in fields.items() if k != "mavpackettype"})

    def publish_record(self, direction: str, kind: str, values: Mapping[str, Any]) -> None:
        """One MAVLink message (or upload result) as a DiagnosticArray on ``mavlink/mission``."""
        status = DiagnosticStatus(level=DiagnosticStatus.OK, name=f"mavlink/{direction}/{kind}", message=kind,
                                  hardware_id="mavlink",
                                  values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()])
        msg = DiagnosticArray(status=[status])
        try:
            now = self.node.get_clock().now().nanoseconds
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now, 1_000_000_000)
            self.node.publish(self._pub, msg, self._qos)
        except Exception as err:  # e.g. the node is being destroyed: counted and logged, never raised
            self._not_published(kind, err)

    def _not_published(self, kind: str, err: Exception) -> None:
        """Count a record that was not published; log the reason when it is a new one."""
        why = f"{type(err).__name__}: {err}"
        with self._lock:
            self.records_not_published += 1
            new, self._publish_error = why != self._publish_error, why
        if new:
            self.node.get_logger().error(f"MAVLink record {kind} not published on {MAVLINK_TOPIC} (so not in the "
                                         f"log): {why}; records_not_published on /diagnostics counts them")
