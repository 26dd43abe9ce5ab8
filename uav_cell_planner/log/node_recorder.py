"""Planner-node extension that writes the MCAP flight log: ``uav_cell_planner.log.node_recorder:attach``.

Enable it by adding ``"uav_cell_planner.log.node_recorder:attach"`` to
:data:`uav_cell_planner.ros.extensions.EXTENSIONS`. It follows the contract of
:mod:`.planner_log` through the node's seams:

- parameter ``mcap_path`` (read at start): the file to write; a directory (existing, or ending in
  ``/``) gets a timestamped ``uav_cell_planner_YYYYmmdd_HHMMSS.mcap`` inside; ``""`` disables.
  Default: ``$ROS_LOG_DIR`` or ``~/.ros/log``, then ``uav_cell_planner/<timestamped name>``.
  An unwritable path is logged as an error, shown on ``/diagnostics`` (``uav_cell_planner: mcap``
  WARN) and planning goes on without a log; so does a later write error (disk full).
- ``message_hooks``: layouts as the exact bytes received, ``/diagnostics`` as published;
- ``plan_listeners``: per plan the plan inputs, both paths, markers and the SIR heat map;
- post-set parameter callback: a snapshot of all parameters at start and after each change;
- ``node.mcap_log`` is the :class:`~.planner_log.PlannerLog` (or None), for the MAVLink adapter
  to call ``record_mavlink``;
- the returned handle's ``close()`` (node destruction: SIGINT, SIGTERM) closes the file.
"""
from __future__ import annotations

import os
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np

from . import topics as T
from .planner_log import PlannerLog
from .recorder import RecorderError, default_log_path

PARAMETER = "mcap_path"
DIAGNOSTIC_NAME = "uav_cell_planner: mcap"
#: Received layout messages remembered per topic, to find the bytes a plan was made from.
LAYOUT_HISTORY = 8


def resolve_path(value: str) -> Path | None:
    """The file ``mcap_path`` names (None if empty); a directory gets a timestamped file name."""
    value = value.strip()
    if not value:
        return None
    path = Path(os.path.expanduser(value))
    if value.endswith(("/", os.sep)) or path.is_dir():
        return path / default_log_path().name
    return path


class NodeRecorder:
    """The attached recorder; see the module docstring."""

    def __init__(self, node: Any) -> None:
        from rcl_interfaces.msg import ParameterDescriptor

        self.node = node
        self.log: PlannerLog | None = None
        self.error = ""
        self._layouts: dict[str, deque[tuple[bytes, np.ndarray]]] = {
            T.UE_LAYOUT: deque(maxlen=LAYOUT_HISTORY), T.MBS_LAYOUT: deque(maxlen=LAYOUT_HISTORY),
        }
        default = str(default_log_path())
        value = node.declare_parameter(
            PARAMETER, default,
            ParameterDescriptor(description="MCAP flight log file (a directory gets a timestamped file; "
                                            "empty disables); read at start", read_only=True),
        ).value
        path = resolve_path(str(value))
        node.mcap_log = None
        node.diagnostic_providers.append(self.diagnostic_status)
        if path is None:
            node.get_logger().info("MCAP recording disabled (mcap_path is empty)")
            return
        try:
            self.log = PlannerLog.open(path, node_name=node.get_fully_qualified_name(), on_error=self._on_error)
        except RecorderError as err:
            self._on_error(f"{err}; planning goes on without recording")
            return
        node.mcap_log = self.log
        node.get_logger().info(f"recording the flight log to {path}")
        node.message_hooks.append(self.on_message)
        node.plan_listeners.append(self.on_plan)
        node.add_post_set_parameters_callback(lambda _params: self.record_parameters())
        self.record_parameters()

    def _now(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def _on_error(self, message: str) -> None:
        self.error = message
        self.node.get_logger().error(message)

    def record_parameters(self) -> None:
        if self.log is not None:
            params = self.node.get_parameters_by_prefix("")
            self.log.record_parameters({name: p.value for name, p in params.items()}, self._now())

    def on_message(self, record: Any) -> None:
        """Message hook: layouts in (exact bytes), diagnostics out; paths go with their plan."""
        if self.log is None:
            return
        name = "/" + record.topic.rsplit("/", 1)[-1]
        if record.inbound and name in self._layouts:
            xy = np.array([(p.position.x, p.position.y) for p in record.message.poses], dtype=np.float64)
            self._layouts[name].append((record.serialized, xy.reshape(-1, 2)))
            self.log.record_layout(name, record.serialized, record.time_ns)
        elif not record.inbound and record.topic == T.DIAGNOSTICS:
            self.log.record_diagnostics(record.message, record.time_ns)

    def _layout_bytes(self, topic: str, xy: np.ndarray) -> bytes:
        for data, candidate in reversed(self._layouts[topic]):
            if candidate.shape == xy.shape and np.array_equal(candidate, xy):
                return data
        return b""  # not seen: --check will report the plan's layout as missing

    def on_plan(self, event: Any) -> None:
        """Plan listener: plan inputs, both paths, markers and heat map."""
        if self.log is None:
            return
        layout = event.planner.radio.layout
        self.log.record_plan(
            plan=event.plan, planner=event.planner, planned_path=event.path, waypoint_path=event.waypoint_path,
            mission_start_ns=event.mission_start_ns, output_period_s=self.node.settings.output_period,
            frame_id=event.frame_id, ue_layout=self._layout_bytes(T.UE_LAYOUT, layout.ue_xy),
            mbs_layout=self._layout_bytes(T.MBS_LAYOUT, layout.mbs_xy), log_time_ns=self._now(),
            capacity=float(event.flown.capacity), outage=float(event.flown.outage),
        )

    def diagnostic_status(self) -> Any:
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

        log = self.log
        if log is not None and log.active:
            level, message = DiagnosticStatus.OK, f"recording to {log.recorder.path}"
        elif self.error or (log is not None and log.recorder.error):
            level, message = DiagnosticStatus.WARN, self.error or log.recorder.error
        else:
            level, message = DiagnosticStatus.OK, "recording disabled"
        values = [KeyValue(key="path", value=str(log.recorder.path) if log else ""),
                  KeyValue(key="plans_recorded", value=str(log.plans if log else 0))]
        return DiagnosticStatus(level=level, name=DIAGNOSTIC_NAME, message=message,
                                hardware_id=self.node.get_fully_qualified_name(), values=values)

    def close(self) -> None:
        if self.log is not None:
            self.log.close()


def attach(node: Any) -> NodeRecorder:
    """Extension entry point: record ``node``'s flight log (see the module docstring)."""
    return NodeRecorder(node)
