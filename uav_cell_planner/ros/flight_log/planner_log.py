"""The planner node's flight log: what to record and when -- the contract with the node.

The node owns one :class:`PlannerLog` (``PlannerLog.open(path, on_error=node.get_logger().error)``
raises :class:`~uav_cell_planner.log.recorder.RecorderError` on an unwritable path: log it, and plan without a log).
Times are the node clock in ns (``node.get_clock().now().nanoseconds``). The node calls:

1. ``record_parameters(params, t)`` once at start and after every accepted parameter change,
   ``params`` = every node parameter (name -> value or ``rclpy.parameter.Parameter``).
2. ``record_layout(topic, data, t)`` in the ``ue_layout`` / ``mbs_layout`` / ``ue_state`` callbacks with the
   **exact received bytes** (a ``raw=True`` subscription; ``deserialize_message`` them for use),
   whether the layout is then accepted or not.
3. ``record_plan(...)`` right after publishing a plan, with the published ``planned_path`` and
   ``waypoint_path`` (messages, or better their CDR bytes exactly as published: recorded as
   they are, no serialization), the core ``Plan`` and ``Planner``, the mission start (ns) the
   stamps were made from, the output period and frame id, and the raw bytes of the two layout
   messages the plan was made from (``ue_state=`` the bytes of the ``ue_state`` cloud instead of
   ``ue_layout`` when the UEs came from one). It records, in this order, the plan inputs
   (``/uav_cell_planner/plan_inputs``), both paths, the layout markers and the SIR heat map
   (``visuals=False`` leaves the last two out; :meth:`PlannerLog.record_visuals` writes them alone).
   The heat map is computed once per radio set-up and re-stamped per plan (:class:`~.visuals.SirMapCache`).
4. ``record_diagnostics(msg, t)`` for every published ``DiagnosticArray``.
5. ``record_published(topic, msg, t)`` for what the node or an adapter publishes on the other
   recorded topics (:data:`~uav_cell_planner.log.topics.RECORDED_AS_PUBLISHED`): ``/mavlink/mission`` (one
   ``DiagnosticStatus`` per MAVLink message, name ``mavlink/<direction>/<kind>``, values = fields),
   ``vehicle_pose``, ``planned_pose``, ``flight_progress``.
6. ``close()`` on shutdown (SIGINT, SIGTERM); a SIGKILL loses at most the last 0.5 s.

The stamps of a recorded path must follow :func:`uav_cell_planner.core.mission_stamps_ns` (mission start + round(t * 1e9)
ns for the pose at mission time t), z = UAV height, poses of ``planned_path`` at
``sample_times(duration, output_period)`` of ``plan.trajectory``, of ``waypoint_path`` at
``i * delta`` of ``plan.waypoint_trajectory()``. ``uav-cell-replay --check`` re-plans from the
recorded plan inputs and layouts and compares on exactly these terms.
"""
from __future__ import annotations

import json
import threading
from typing import Any, Callable, Mapping

import numpy as np

from ...core import Layout, Mission, Plan, Planner
from ...log import topics as T
from ...log.plan_inputs import PlanInputs, layout_digest, remainder_fields
from ...log.recorder import McapRecorder, RecorderError  # noqa: F401  (RecorderError re-exported)
from . import visuals
from .codec import write_message
from .parameter_events import snapshot_event

PATH_TYPE = "nav_msgs/msg/Path"


class PlannerLog:
    """The node's recorder facade (see the module docstring for the calls the node makes).

    Thread safe: every call may come from any thread (the recorder is locked, plan indices are
    assigned under a lock); records appear in the file in the order the calls were made.

    :param recorder: an open :class:`~uav_cell_planner.log.recorder.McapRecorder`.
    :param node_name: fully qualified node name written into the parameter records.
    :param topics: each topic of :data:`~uav_cell_planner.log.topics.TOPICS` -> the name to record it under (the node's
        resolved names, :func:`~uav_cell_planner.log.topics.resolved_topics`); default: the names of :data:`~uav_cell_planner.log.topics.TOPICS`.
        The calls below always take the :data:`~uav_cell_planner.log.topics.TOPICS` names.
    """

    def __init__(self, recorder: McapRecorder, node_name: str = "/uav_cell_planner",
                 topics: Mapping[str, str] | None = None) -> None:
        self.recorder = recorder
        self.node_name = node_name
        #: Recorded (resolved) name of each topic of :data:`~uav_cell_planner.log.topics.TOPICS`.
        self.topics: dict[str, str] = {t: (topics or {}).get(t, t) for t in T.ALL_TOPICS}
        self.plans = 0
        #: The SIR heat map of the newest radio set-up (computed once, re-stamped per plan).
        self.sir_maps = visuals.SirMapCache()
        self._plan_lock = threading.Lock()  # plan index (any thread may record)
        self._sir_lock = threading.Lock()  # heat-map cache
        recorder.add_metadata(T.METADATA_NAME, {"node": node_name, "topics": json.dumps(self.topics)})
        for topic, (type_name, qos) in T.TOPICS.items():  # ON_FIRST_MESSAGE: with their first message
            recorder.add_topic(self.topics[topic], type_name, qos)

    @classmethod
    def open(cls, path: Any, node_name: str = "/uav_cell_planner", on_error: Callable[[str], Any] | None = None,
             topics: Mapping[str, str] | None = None, **recorder_options: Any) -> "PlannerLog":
        """Open ``path`` for recording; raise :class:`~uav_cell_planner.log.recorder.RecorderError` if it cannot be written."""
        return cls(McapRecorder(on_error=on_error, **recorder_options).open(path), node_name, topics)

    @property
    def active(self) -> bool:
        return self.recorder.active

    def close(self) -> None:
        self.recorder.close()

    def _write(self, topic: str, msg: Any, log_time_ns: int) -> bool:
        return write_message(self.recorder, self.topics[topic], msg, log_time_ns, qos=T.TOPICS[topic][1])

    def record_layout(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> bool:
        """A received layout, ``topic`` ``ue_layout``, ``mbs_layout`` or ``ue_state``, as the exact CDR bytes."""
        name = topic if topic.startswith("/") else "/" + topic
        if name not in T.LAYOUTS:
            raise ValueError(f"layout topic must be ue_layout, mbs_layout or ue_state, got {topic!r}")
        type_name, qos = T.ALL_TOPICS[name]
        return self.recorder.write(self.topics[name], type_name, data, log_time_ns, publish_time_ns, qos)

    def record_parameters(self, params: Mapping[str, Any], log_time_ns: int) -> bool:
        """Snapshot of every node parameter (at start and after each change)."""
        return self._write(T.PARAMETERS, snapshot_event(params, self.node_name, log_time_ns), log_time_ns)

    def record_published(self, topic: str, msg: Any, log_time_ns: int) -> bool:
        """A message published on ``topic`` (one of :data:`~uav_cell_planner.log.topics.RECORDED_AS_PUBLISHED`), as is."""
        if topic not in T.RECORDED_AS_PUBLISHED:
            raise ValueError(f"{topic!r} is not recorded as published")
        return self._write(topic, msg, log_time_ns)

    def record_diagnostics(self, msg: Any, log_time_ns: int) -> bool:
        """A published ``diagnostic_msgs/DiagnosticArray``."""
        return self._write(T.DIAGNOSTICS, msg, log_time_ns)

    def _write_path(self, topic: str, path: Any, log_time_ns: int) -> bool:
        if isinstance(path, (bytes, bytearray, memoryview)):
            return self.recorder.write(self.topics[topic], PATH_TYPE, bytes(path), log_time_ns,
                                       qos=T.TOPICS[topic][1])
        return self._write(topic, path, log_time_ns)

    def record_plan(
        self,
        *,
        plan: Plan,
        planned_path: Any,
        waypoint_path: Any,
        mission_start_ns: int,
        output_period_s: float,
        ue_layout: bytes,
        mbs_layout: bytes,
        log_time_ns: int,
        frame_id: str = "map",
        planner: Planner | None = None,
        capacity: float = float("nan"),
        outage: float = float("nan"),
        visuals: bool = True,
        index: int | None = None,
        continues: int = 0,
        ue_state: bytes | None = None,
    ) -> int:
        """Record one published plan with its inputs (and markers and heat map); returns its number.

        ``index``: the plan's number, recorded as ``plan_index``: the node's (``PlanEvent.sequence``,
        the N of its ``plan N`` log line and /diagnostics ``plans``), 1 for its first plan; default:
        the count of plans recorded so far, from 1.

        ``planned_path``/``waypoint_path``: ``nav_msgs/Path`` messages or their CDR bytes as
        published (recorded unchanged). ``capacity``/``outage`` are taken from
        ``planner.evaluate(plan.trajectory())`` when ``planner`` is given and they are not.
        ``visuals`` (and ``planner`` given): also the layout markers and the SIR heat map.
        ``ue_state``: the bytes of the ``ue_state`` cloud the UEs came from (``ue_layout`` is then ignored).
        """
        if planner is not None and not (np.isfinite(capacity) and np.isfinite(outage)):
            evaluation = planner.evaluate(plan.trajectory())
            capacity, outage = float(evaluation.capacity), float(evaluation.outage)
        with self._plan_lock:
            self.plans += 1
            if index is None:
                index = self.plans
        inputs = PlanInputs(
            index=index, mission=plan.mission, objective=plan.objective, smoothing=plan.smoothing,
            output_period_s=float(output_period_s), frame_id=frame_id, mission_start_ns=int(mission_start_ns),
            ue_layout_sha256="" if ue_state is not None else layout_digest(ue_layout),
            mbs_layout_sha256=layout_digest(mbs_layout),
            ue_state_sha256="" if ue_state is None else layout_digest(ue_state),
            objective_value=float(plan.objective_value), capacity=capacity, outage=outage,
            plan_seconds=float(plan.plan_seconds), ue_snapshot_steps=int(plan.period_steps),
            ue_cell_stride=int(plan.cell_stride),
            **remainder_fields(plan, continues),
        )
        self._write(T.PLAN_INPUTS, snapshot_event(inputs.to_values(), self.node_name, log_time_ns), log_time_ns)
        self._write_path(T.PLANNED_PATH, planned_path, log_time_ns)
        self._write_path(T.WAYPOINT_PATH, waypoint_path, log_time_ns)
        if visuals and planner is not None:
            self.record_visuals(plan.mission, planner.radio.layout, log_time_ns, frame_id)
        return inputs.index

    def record_visuals(self, mission: Mission, layout: Layout, log_time_ns: int, frame_id: str = "map") -> bool:
        """The layout markers and the SIR heat map of a plan's mission and layout, stamped ``log_time_ns``."""
        if not self.recorder.active:
            return False
        ok = self._write(T.LAYOUT_MARKERS, visuals.layout_markers(mission, layout, log_time_ns, frame_id), log_time_ns)
        with self._sir_lock:
            data = self.sir_maps.cdr(mission, layout, log_time_ns, frame_id)
        type_name, qos = T.TOPICS[T.SIR_MAP]
        return self.recorder.write(self.topics[T.SIR_MAP], type_name, data, log_time_ns, qos=qos) and ok
