"""Planner-node adapter that writes the MCAP flight log (:class:`NodeRecorder`, a
:class:`~uav_cell_planner.ros.adapter.PlannerAdapter`; ``planner`` attaches it first).

It follows the contract of :mod:`~uav_cell_planner.ros.flight_log.planner_log` through the adapter interface:

- parameter ``mcap_path`` (read at start): the file to write; a directory (existing, or ending in
  ``/``) gets a timestamped ``uav_cell_planner_YYYYmmdd_HHMMSS.mcap`` inside; ``""`` disables.
  Default: ``$ROS_LOG_DIR`` or ``~/.ros/log``, then ``uav_cell_planner/<timestamped name>``.
  An unwritable path is logged as an error, shown on ``/diagnostics`` (``uav_cell_planner: mcap``
  WARN) and planning goes on without a log; so does a later write error (disk full).
- lifecycle (:class:`~uav_cell_planner.ros.adapter.ManagedAdapter`): the file is written only while
  the node is *active*. ``on_activate`` opens a new file per activation: the first is ``mcap_path``'s
  file, the n-th (after a deactivate) ``<stem>_<n>.mcap`` beside it (an MCAP file cannot be reopened
  for appending once its summary is written); each file begins with one parameter snapshot (every
  parameter is declared by then: the adapters declare theirs at construction) and the layouts
  received before it (the last :data:`LAYOUT_HISTORY` of each topic, with their receive times), so
  that every file checks on its own. ``on_deactivate`` writes everything queued (the newest plan's
  visuals included) and finalises the file before the transition ends: a real MCAP reader reads it
  at once. While inactive nothing is written and no file is open; layouts received are remembered
  for the next file.
- ``on_message``: layouts (``ue_layout``, ``mbs_layout``, ``ue_state``) as the exact bytes received; ``/diagnostics``, ``/mavlink/mission``,
  ``vehicle_pose``, ``planned_pose`` and ``flight_progress`` as published (by the node or any
  adapter: :data:`~uav_cell_planner.log.topics.RECORDED_AS_PUBLISHED`);
- ``on_plan``: per plan the plan inputs, both paths (the CDR bytes the node published,
  ``event.path_cdr`` / ``event.waypoint_path_cdr``: exactly what subscribers receive, recorded
  without deserializing), the layout markers and the SIR heat map;
- post-set parameter callback: a snapshot of all parameters at the start of each file and after each
  change while recording;
- ``close()`` (node destruction: SIGINT, SIGTERM) writes what is queued and finalises the file,
  in whatever state the node is.

Threading (the node's rule: never block planning or the executor): the hooks and the plan
listener run on the executor and only take what they need from the node (the already
serialized bytes, the core plan, the node clock's time, which becomes the record's log time) and
queue it; one worker thread (``mcap-recorder``, one per activation) does everything heavy in queue order: building
the plan-inputs record, finding the bytes of the layouts a plan used, the markers, the heat map
and all writing. So the file holds the same records with the same log times, in the same order,
as if they were written on the executor.

Bounded backlog: the only expensive job is a plan's visuals (markers and heat map, tens of ms
for 1,000 UEs), and they coalesce in a one-plan slot: a plan's record and paths are written at
once, its visuals go to the slot, replacing (skipping, counted as ``visuals_skipped`` on
/diagnostics) those of an older plan not yet built, since the newer plan's markers and heat
map replace them on the latched topics anyway. The worker builds the slot's visuals when the
queue is empty and no plan is pending: after a layout or parameter change newer than the plan,
it waits for the next plan (at most :data:`VISUALS_HOLD_S`; a rejected layout brings none), so
that Python work of the recorder does not compete with the node's planning for the interpreter
lock. Nothing else is ever dropped: every plan record, both paths of every plan, every layout,
diagnostics and parameter record is written; each is one small record per message the node
handled, written much faster than the node can handle them, so the queue stays short. The heat
map is computed once per radio set-up (a Planner) and re-stamped per plan
(:class:`~uav_cell_planner.ros.flight_log.visuals.SirMapCache`). ``close()`` (and, as a fallback, interpreter exit) drains the
queue and builds the newest plan's visuals before closing the file: nothing queued is lost.
"""
from __future__ import annotations

import atexit
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor

from ...core import ScenarioError
from ...log import topics as T
from ...log.recorder import RecorderError
from ...paths import MCAP_PATH_PARAMETER, log_file_for
from ..cdr import CdrError, decode_pose_array
from ..flight_log.planner_log import PlannerLog
from ..ue_state import layout_time_s, ue_state_from_cdr

PARAMETER = MCAP_PATH_PARAMETER
DIAGNOSTIC_NAME = "uav_cell_planner: mcap"
#: Received layout messages remembered per topic, to find the bytes a plan was made from.
LAYOUT_HISTORY = 8
#: Longest wait in ``close()`` for the worker to write what is queued, s.
CLOSE_TIMEOUT_S = 30.0
#: Longest time ``on_deactivate`` blocks the executor waiting for the worker, s; a worker still writing
#: then (a stalled disk) finalises the file in the background once its write ends, the rest of the
#: queue dropped (reported).
DEACTIVATE_TIMEOUT_S = 5.0
#: Longest time a plan's visuals wait for the plan that a newer layout or parameter change should
#: bring (none comes if the layout is rejected), s.
VISUALS_HOLD_S = 2.0


@dataclass(frozen=True)
class _PlanJob:
    """What the worker needs of one PlanEvent (no Planner: its reward tables may be freed)."""

    sequence: int  # the node's plan number (PlanEvent.sequence): the record's plan_index
    plan: Any
    layout: Any
    path_cdr: bytes
    waypoint_path_cdr: bytes
    mission_start_ns: int
    output_period_s: float
    frame_id: str
    capacity: float
    outage: float
    log_time_ns: int
    queued_ns: int  # time.monotonic_ns() when queued
    continues: int = 0  # a rest replanned in flight: the plan whose flight it continues


class NodeRecorder:
    """The attached recorder; see the module docstring."""

    def __init__(self, node: Any) -> None:
        self.node = node
        self.log: PlannerLog | None = None
        self.error = ""
        #: Plans whose markers and heat map were skipped because a newer plan was queued.
        self.visuals_skipped = 0
        #: Thread id of the worker (None until started), for tests.
        self.worker_ident: int | None = None
        #: Per layout topic: (bytes, positions, receive time ns) of the last layouts received.
        self._layouts: dict[str, deque[tuple[bytes, np.ndarray, int]]] = {
            T.UE_LAYOUT: deque(maxlen=LAYOUT_HISTORY), T.MBS_LAYOUT: deque(maxlen=LAYOUT_HISTORY),
        }
        #: Received ue_state clouds: (bytes, positions, velocities, stamp ns, receive time ns).
        self._ue_states: deque[tuple[bytes, np.ndarray, np.ndarray, int, int]] = deque(maxlen=LAYOUT_HISTORY)
        self._queue: deque[Callable[[], Any]] = deque()
        self._cond = threading.Condition()
        self._closing = False
        self._visuals: _PlanJob | None = None  # the newest plan's visuals, not yet built (guarded by _cond)
        self._inputs_changed_ns = 0  # time.monotonic_ns() of the last layout received / parameter change
        self._thread: threading.Thread | None = None
        self._generation = 0  # of the current worker; an older one (left writing by deactivate) takes no new job
        #: True from ``on_activate`` (file open) to ``on_deactivate``: records are queued only then.
        self._recording = False
        #: Activations that opened (or tried to open) a file.
        self.activations = 0
        default = str(node.default_log_path)
        value = node.declare_parameter(
            PARAMETER, default,
            ParameterDescriptor(description="MCAP flight log file (a directory gets a timestamped file; "
                                            "empty disables); read at start; a new file per activation",
                                read_only=True),
        ).value
        #: The first activation's file (later ones: :meth:`file_for`); None: recording disabled.
        self.path = log_file_for(str(value), node.default_log_path)
        self._topics = T.resolved_topics(node.resolve_topic_name)  # as the node names them: namespace, remaps
        #: Recorded (resolved) topic name -> its name in :data:`~uav_cell_planner.log.topics.TOPICS`.
        self._default_names = {resolved: default for default, resolved in self._topics.items()}
        if self.path is None:
            node.get_logger().info("MCAP recording disabled (mcap_path is empty)")
            return
        node.add_post_set_parameters_callback(self._on_parameters_set)

    def file_for(self, activation: int) -> Path:
        """The file of the ``activation``-th activation (1: ``mcap_path``'s file, n: ``<stem>_<n>.mcap``)."""
        assert self.path is not None
        return self.path if activation <= 1 else self.path.with_name(f"{self.path.stem}_{activation}{self.path.suffix}")

    # --- lifecycle (executor) -------------------------------------------------------------------------

    def on_activate(self) -> None:
        """Open this activation's file, start the worker; write the parameters and the layouts held."""
        if self.path is None:
            return
        self.activations += 1
        path = self.file_for(self.activations)
        try:
            log = PlannerLog.open(path, node_name=self.node.get_fully_qualified_name(), on_error=self._on_error,
                                  topics=self._topics)
        except RecorderError as err:
            self._on_error(f"{err}; planning goes on without recording")
            return
        self.error = ""
        self.log = log
        with self._cond:
            self._closing, self._visuals = False, None
            self._generation += 1
        self._thread = threading.Thread(target=self._run, args=(self._generation,), name="mcap-recorder",
                                        daemon=True)
        self._thread.start()
        atexit.register(self.close)  # runs before the recorder's own atexit close (LIFO)
        self.node.get_logger().info(f"recording the flight log to {path}")
        self._recording = True
        self.record_parameters()
        self._enqueue(self._write_held_layouts)

    def on_deactivate(self) -> None:
        """Stop recording: write everything queued, then finalise the file (returns when it is closed, or
        after :data:`DEACTIVATE_TIMEOUT_S`: then the file is finalised once the write in progress ends)."""
        self._recording = False
        self._finish(DEACTIVATE_TIMEOUT_S, background=True)

    # --- executor side: take what is needed, queue it ---------------------------------------------

    def _now(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def _on_error(self, message: str) -> None:
        self.error = message
        self.node.get_logger().error(message)

    def _enqueue(self, job: Callable[[], Any]) -> bool:
        with self._cond:
            if self._closing:
                return False
            self._queue.append(job)
            self._cond.notify()
        return True

    @property
    def pending(self) -> int:
        """Jobs queued and not yet started."""
        return len(self._queue)

    def _on_parameters_set(self, _params: Any) -> None:
        self._inputs_changed_ns = time.monotonic_ns()  # a plan may follow: visuals wait for it
        self.record_parameters()

    def record_parameters(self) -> None:
        """Queue a snapshot of every parameter, taken now (while recording)."""
        log = self.log
        if log is not None and self._recording:
            params = self.node.get_parameters_by_prefix("")
            values, now = {name: p.value for name, p in params.items()}, self._now()
            self._enqueue(lambda: log.record_parameters(values, now))

    def on_message(self, record: Any) -> None:
        """Message hook: layouts in (exact bytes), diagnostics out; paths go with their plan. While not
        recording, layouts are only remembered (on the executor: no worker runs then)."""
        log = self.log
        if self.path is None:
            return
        name = self._default_names.get(record.topic, "")
        if record.inbound and name in T.LAYOUTS:
            self._inputs_changed_ns = time.monotonic_ns()  # a plan may follow: visuals wait for it
            data, time_ns = record.serialized, record.time_ns
            if not (self._recording and self._enqueue(lambda: self._write_layout(name, data, time_ns))):
                self._remember_layout(name, data, time_ns)
        elif log is None or not self._recording:
            return
        elif not record.inbound and name in T.RECORDED_AS_PUBLISHED:
            msg, time_ns = record.message, record.time_ns  # the published object (no round trip)
            self._enqueue(lambda: log.record_published(name, msg, time_ns))

    def on_plan(self, event: Any) -> None:
        """Plan listener: queue the plan (its bytes, core plan and layout); log time = now."""
        if self.log is None or not self._recording:
            return
        job = _PlanJob(
            sequence=int(event.sequence), plan=event.plan, layout=event.planner.radio.layout,
            path_cdr=event.path_cdr, waypoint_path_cdr=event.waypoint_path_cdr, mission_start_ns=int(event.mission_start_ns),
            output_period_s=float(self.node.settings.output_period), frame_id=event.frame_id,
            capacity=float(event.flown.capacity), outage=float(event.flown.outage), log_time_ns=self._now(),
            queued_ns=time.monotonic_ns(), continues=int(getattr(event, "continues", 0)),
        )
        self._enqueue(lambda: self._write_plan(job))

    # --- worker side ---------------------------------------------------------------------------------

    def _run(self, generation: int) -> None:
        self.worker_ident = threading.get_ident()
        while True:
            job = self._next_job(generation)
            if job is None:
                return  # closing, and everything is written
            try:
                job()
            except Exception as err:  # a recorder bug must not stop the recording of the rest
                self.node.get_logger().error(f"MCAP recorder job failed: {err!r}")

    def _next_job(self, generation: int) -> Callable[[], Any] | None:
        """The next queued record; else the newest plan's visuals once no plan is pending; None at the end
        (or for a worker of an older ``generation``)."""
        with self._cond:
            while True:
                if generation != self._generation:
                    return None
                if self._queue:
                    return self._queue.popleft()
                visuals = self._visuals
                if visuals is None:
                    if self._closing:
                        return None
                    self._cond.wait()
                    continue
                # A layout or parameter change after this plan: the node is about to plan (or
                # planning); visuals now would compete with it for the interpreter, and would be
                # superseded anyway. Wait for the new plan, at most VISUALS_HOLD_S.
                changed = self._inputs_changed_ns
                wait_s = (changed + VISUALS_HOLD_S * 1e9 - time.monotonic_ns()) / 1e9
                if self._closing or changed <= visuals.queued_ns or wait_s <= 0:
                    self._visuals = None
                    return lambda: self._write_visuals(visuals)
                self._cond.wait(wait_s)

    def _write_layout(self, topic: str, data: bytes, time_ns: int) -> None:
        """Record a received layout and remember its positions, to find the bytes a plan was made from."""
        assert self.log is not None
        self.log.record_layout(topic, data, time_ns)
        self._remember_layout(topic, data, time_ns)

    def _remember_layout(self, topic: str, data: bytes, time_ns: int) -> None:
        """Remember a received layout's positions (worker while recording, else executor)."""
        if topic == T.UE_STATE:
            try:
                state = ue_state_from_cdr(data, None, topic)
            except ScenarioError:
                return  # the node rejects it too
            self._ue_states.append((data, state.xy, state.velocity, state.stamp_ns, time_ns))
            return
        try:
            xy = decode_pose_array(data)[2][:, :2]  # numpy view of the bytes, no message objects
        except CdrError:
            return  # the node rejects it too: no plan is made from it
        self._layouts[topic].append((data, np.ascontiguousarray(xy, dtype=np.float64), time_ns))

    def _write_held_layouts(self) -> None:
        """At the start of a file: the layouts remembered (received before it), in the order received."""
        assert self.log is not None
        held = sorted([*((t, topic, data) for topic, entries in self._layouts.items() for data, _, t in entries),
                       *((t, T.UE_STATE, data) for data, _, _, _, t in self._ue_states)], key=lambda entry: entry[0])
        for time_ns, topic, data in held:
            self.log.record_layout(topic, data, time_ns)

    def _layout_bytes(self, topic: str, xy: np.ndarray) -> bytes:
        for data, candidate, _ in reversed(self._layouts[topic]):
            if candidate.shape == xy.shape and np.array_equal(candidate, xy):
                return data
        return b""  # not seen: --check will report the plan's layout as missing

    def _ue_state_bytes(self, layout: Any, mission_start_ns: int) -> bytes | None:
        """The bytes of the ue_state cloud a plan's UEs came from (they have velocities), else None."""
        if layout.ue_velocity is None:
            return None  # from a ue_layout PoseArray
        for data, xy, velocity, stamp_ns, _ in reversed(self._ue_states):
            if (xy.shape == layout.ue_xy.shape and np.array_equal(xy, layout.ue_xy)
                    and np.array_equal(velocity, layout.ue_velocity)
                    and (not layout.is_moving or layout_time_s(stamp_ns, mission_start_ns) == layout.time_s)):
                return data
        return b""  # not seen: --check will report the plan's ue_state as missing

    def _write_plan(self, job: _PlanJob) -> None:
        """Plan inputs and both paths now; the visuals go to the one-plan slot (replacing an older plan's)."""
        assert self.log is not None
        self.log.record_plan(
            plan=job.plan, planned_path=job.path_cdr, waypoint_path=job.waypoint_path_cdr,
            mission_start_ns=job.mission_start_ns, output_period_s=job.output_period_s, frame_id=job.frame_id,
            ue_layout=self._layout_bytes(T.UE_LAYOUT, job.layout.ue_xy),
            ue_state=self._ue_state_bytes(job.layout, job.mission_start_ns),
            mbs_layout=self._layout_bytes(T.MBS_LAYOUT, job.layout.mbs_xy), log_time_ns=job.log_time_ns,
            capacity=job.capacity, outage=job.outage, visuals=False, index=job.sequence, continues=job.continues,
        )
        with self._cond:
            if self._visuals is not None:
                self.visuals_skipped += 1  # superseded: this plan's visuals replace them
            self._visuals = job

    def _write_visuals(self, job: _PlanJob) -> None:
        assert self.log is not None
        self.log.record_visuals(job.plan.mission, job.layout, job.log_time_ns, job.frame_id)

    # --- status and shutdown -------------------------------------------------------------------------

    def diagnostics(self) -> list[Any]:
        """This adapter's entry on /diagnostics."""
        return [self.diagnostic_status()]

    def diagnostic_status(self) -> Any:
        log = self.log
        if log is not None and log.active and self._recording:
            level, message = DiagnosticStatus.OK, f"recording to {log.recorder.path}"
        elif self.error or (log is not None and log.recorder.error):
            level, message = DiagnosticStatus.WARN, self.error or log.recorder.error  # type: ignore[union-attr]
        elif self.path is None:
            level, message = DiagnosticStatus.OK, "recording disabled"
        elif log is not None:
            level, message = DiagnosticStatus.OK, f"not recording (node not active); {log.recorder.path} finalised"
        else:
            level, message = DiagnosticStatus.OK, f"not recording until the node is activated ({self.path})"
        values = [KeyValue(key="path", value=str(log.recorder.path) if log else ""),
                  KeyValue(key="plans_recorded", value=str(log.plans if log else 0)),
                  KeyValue(key="records_queued", value=str(self.pending)),
                  KeyValue(key="visuals_skipped", value=str(self.visuals_skipped))]
        return DiagnosticStatus(level=level, name=DIAGNOSTIC_NAME, message=message,
                                hardware_id=self.node.get_fully_qualified_name(), values=values)

    def close(self, timeout_s: float = CLOSE_TIMEOUT_S) -> None:
        """Write everything queued, then close the file (idempotent; node destruction, interpreter exit)."""
        self._recording = False
        self._finish(timeout_s)

    def _finish(self, timeout_s: float, background: bool = False) -> None:
        """Stop the worker once it has written everything queued, then finalise the file (idempotent).

        After ``timeout_s`` (s) the rest of the queue is dropped (reported); the file is closed now, or
        with ``background`` by a thread of its own once the worker's write in progress has ended."""
        with self._cond:
            self._closing = True
            self._cond.notify_all()
        thread, self._thread = self._thread, None
        log = self.log
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout_s)
            if thread.is_alive():
                with self._cond:
                    dropped = len(self._queue)
                    self._queue.clear()
                    self._generation += 1  # the worker ends after its write in progress
                    self._cond.notify_all()
                later = "; the file is finalised when the write in progress ends" if background else ""
                self._on_error(f"MCAP recorder still writing after {timeout_s:g} s; closing the file with "
                               f"{dropped} records not written{later}")
                if background:
                    atexit.unregister(self.close)
                    threading.Thread(target=self._close_after, args=(thread, log), name="mcap-close",
                                     daemon=True).start()
                    return
        with self._cond:
            self._queue.clear()  # not written in time (reported): a next file starts empty
        atexit.unregister(self.close)
        if log is not None:
            log.close()

    @staticmethod
    def _close_after(thread: threading.Thread, log: PlannerLog | None) -> None:
        """Finalise ``log`` once ``thread`` (a worker left writing by deactivate) has ended."""
        thread.join()
        if log is not None:
            log.close()
