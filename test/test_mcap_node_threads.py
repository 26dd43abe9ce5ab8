"""The MCAP recorder never works on the node's executor: it only queues; one worker writes, in order.

In-process planner node (real rclpy + DDS, real MCAP file): the recorder's heavy work is held up
on purpose (the layout markers wait on a gate) while the executor plans on; the plans go out
at once, every record is written on the worker thread, the log times are those of the events,
superseded plans lose only their visuals, and closing the node drains the queue.
"""
from __future__ import annotations

import threading
import time

import pytest
from geometry_msgs.msg import PoseArray
from rclpy.parameter import Parameter

from ros_helpers import Probe
from uav_cell_planner.core import DEFAULT_MISSION, random_layout
from uav_cell_planner.log import topics as T
from uav_cell_planner.ros.flight_log import visuals
from uav_cell_planner.ros.cdr import serialize_exact
from uav_cell_planner.ros.flight_log.check import check_log
from uav_cell_planner.log.reader import read_log
from uav_cell_planner.log.recorder import McapRecorder
from uav_cell_planner.ros import conversions as conv
from uav_cell_planner.ros.interfaces import LATCHED_QOS
from uav_cell_planner.ros.planner_node import PlannerNode
from uav_cell_planner.ros.adapters.recorder import NodeRecorder as RECORDER

pytestmark = pytest.mark.timeout(120)
TIMEOUT = 20.0
GATE_S = 15.0  # the longest a held-up visual waits (a regression shows as a replan this slow)


def test_cached_heat_map_bytes_equal_a_fresh_serialization_and_follow_the_mbs():
    cache = visuals.SirMapCache()
    layout = random_layout(3, 4, 30, DEFAULT_MISSION.area)
    for frame_id in ("map", "world"):  # frame ids of other lengths move map_load_time
        for stamp_ns in (0, 1_000_500_000_123, (2**31 - 1) * 10**9 + 999_999_999):
            expected = serialize_exact(visuals.sir_map(DEFAULT_MISSION, layout, stamp_ns, frame_id))
            assert cache.cdr(DEFAULT_MISSION, layout, stamp_ns, frame_id) == expected
    assert cache.computed == 2  # once per frame id, not per stamp
    other_ues = random_layout(4, 4, 50, DEFAULT_MISSION.area)
    same_mbs = type(layout)(mbs_xy=layout.mbs_xy, ue_xy=other_ues.ue_xy)
    cache.cdr(DEFAULT_MISSION, same_mbs, 5, "world")
    assert cache.computed == 2  # the map is of the MBSs only
    cache.cdr(DEFAULT_MISSION, other_ues, 5, "world")
    cache.cdr(DEFAULT_MISSION.replace(mbs_power_dbm=40.0), other_ues, 5, "world")
    assert cache.computed == 4
    with pytest.raises(ValueError, match="little-endian CDR"):
        visuals.restamp_sir_map(b"\x00\x00\x00\x00" + bytes(40), 1)
    with pytest.raises(ValueError, match="2\\*\\*31"):
        visuals.restamp_sir_map(cache.cdr(DEFAULT_MISSION, layout, 0), 2**31 * 10**9)


def test_recorder_only_queues_on_the_executor_and_the_worker_writes_everything(ros_context, tmp_path, monkeypatch):
    executor_thread = threading.get_ident()  # the probe's executor spins in this thread
    threads: dict[str, set[int]] = {"write": set(), "markers": set(), "sir_map": set()}
    gate, held = threading.Event(), threading.Event()

    real_write, real_markers, real_sir_map = McapRecorder.write, visuals.layout_markers, visuals.sir_map

    def write(self, *args, **kwargs):
        threads["write"].add(threading.get_ident())
        return real_write(self, *args, **kwargs)

    def markers(*args, **kwargs):
        threads["markers"].add(threading.get_ident())
        if not held.is_set():  # hold up the first plan's visuals
            held.set()
            gate.wait(GATE_S)
        return real_markers(*args, **kwargs)

    def sir_map(*args, **kwargs):
        threads["sir_map"].add(threading.get_ident())
        return real_sir_map(*args, **kwargs)

    monkeypatch.setattr(McapRecorder, "write", write)
    monkeypatch.setattr(visuals, "layout_markers", markers)
    monkeypatch.setattr(visuals, "sir_map", sir_map)

    out = tmp_path / "threads.mcap"
    probe = Probe(ros_context, "threads_probe")
    recorders: list = []
    node = PlannerNode(adapters=[lambda n: recorders.append(RECORDER(n)) or recorders[-1]], context=ros_context,
                       parameter_overrides=[Parameter("mcap_path", value=str(out)),
                                            Parameter("mission_start_time", value=1000.5)])
    events = []
    try:
        probe.executor.add_node(node)
        node.plan_listeners.append(events.append)
        layout = random_layout(7, 4, 40, DEFAULT_MISSION.area)
        pubs = {t: probe.node.create_publisher(PoseArray, t, LATCHED_QOS) for t in (T.MBS_LAYOUT, T.UE_LAYOUT)}
        pubs[T.MBS_LAYOUT].publish(conv.xy_to_pose_array(layout.mbs_xy, 30.0, "map", 0))
        pubs[T.UE_LAYOUT].publish(conv.xy_to_pose_array(layout.ue_xy, 2.0, "map", 0))
        assert probe.spin_until(lambda: events and held.is_set(), TIMEOUT), "no plan, or its visuals never began"

        # The worker is stuck in plan 1's markers; the executor must plan on regardless.
        windows = []
        for _ in range(2):
            before = node.get_clock().now().nanoseconds
            began = time.monotonic()
            ok, message = node.replan()
            windows.append((before, node.get_clock().now().nanoseconds))
            assert ok, message
            assert time.monotonic() - began < GATE_S / 3  # the listener did not wait for the worker
        assert not gate.is_set() and len(events) == 3
        probe.spin_for(0.3)  # executor work (diagnostics) meanwhile
        gate.set()
    finally:
        gate.set()
        probe.executor.remove_node(node)
        node.destroy_node()  # the recorder drains its queue and closes the file
        probe.close()

    # Everything heavy ran on one other thread: the recorder's worker.
    assert len(threads["write"]) == 1 and executor_thread not in threads["write"]
    assert threads["markers"] == threads["sir_map"] == threads["write"]
    # The recorder took the published bytes: no PlanEvent was deserialized.
    assert all("path" not in e.__dict__ and "waypoint_path" not in e.__dict__ for e in events)

    contents = read_log(out)
    assert not contents.truncated  # closed properly
    report = check_log(contents)
    assert report.ok and len(report.plans) == 3, report.problems
    assert [m.data for m in contents.on(T.PLANNED_PATH)] == [e.path_cdr for e in events]  # bytes as published
    assert [m.data for m in contents.on(T.WAYPOINT_PATH)] == [e.waypoint_path_cdr for e in events]
    # log times are the events' (taken on the executor), not when the held-up worker wrote them
    plan_times = [m.log_time_ns for m in contents.on(T.PLAN_INPUTS)]
    for t, (before, after) in zip(plan_times[1:], windows):
        assert before <= t <= after
    # plan 2 was superseded by plan 3 before the worker reached it: only its visuals are skipped
    assert len(contents.on(T.LAYOUT_MARKERS)) == len(contents.on(T.SIR_MAP)) == 2
    assert [m.log_time_ns for m in contents.on(T.SIR_MAP)] == [plan_times[0], plan_times[2]]
    assert recorders[0].log.sir_maps.computed == 1  # one planner: one heat-map computation


def test_visuals_wait_while_a_plan_is_pending_and_the_next_plan_replaces_them(ros_context, tmp_path, monkeypatch):
    from uav_cell_planner.ros.flight_log.planner_log import PlannerLog

    built: list[int] = []  # log times of the visuals built
    real_visuals, real_record_plan = PlannerLog.record_visuals, PlannerLog.record_plan
    hold_record, release_record = threading.Event(), threading.Event()

    def record_visuals(self, mission, layout, log_time_ns, frame_id="map"):
        built.append(log_time_ns)
        return real_visuals(self, mission, layout, log_time_ns, frame_id)

    def record_plan(self, **kwargs):
        if hold_record.is_set():  # keep the worker on this plan's record while the test changes a parameter
            release_record.wait(GATE_S)
        return real_record_plan(self, **kwargs)

    monkeypatch.setattr(PlannerLog, "record_visuals", record_visuals)
    monkeypatch.setattr(PlannerLog, "record_plan", record_plan)
    out = tmp_path / "hold.mcap"
    probe = Probe(ros_context, "hold_probe")
    node = PlannerNode(adapters=[RECORDER], context=ros_context,
                       parameter_overrides=[Parameter("mcap_path", value=str(out))])
    events = []
    try:
        probe.executor.add_node(node)
        node.plan_listeners.append(events.append)
        layout = random_layout(8, 4, 40, DEFAULT_MISSION.area)
        pubs = {t: probe.node.create_publisher(PoseArray, t, LATCHED_QOS) for t in (T.MBS_LAYOUT, T.UE_LAYOUT)}
        pubs[T.MBS_LAYOUT].publish(conv.xy_to_pose_array(layout.mbs_xy, 30.0, "map", 0))
        pubs[T.UE_LAYOUT].publish(conv.xy_to_pose_array(layout.ue_xy, 2.0, "map", 0))
        assert probe.spin_until(lambda: events and built, TIMEOUT), "no plan, or its visuals never built"

        hold_record.set()
        assert node.replan()[0]  # plan 2, queued; the worker stops in its record
        assert node.set_parameters([Parameter("objective", value="p5")])[0].successful  # a plan 3 is due
        release_record.set()
        time.sleep(0.5)  # executor idle: plan 3 not made yet, so plan 2's visuals must wait
        assert len(built) == 1
        assert probe.spin_until(lambda: len(events) == 3 and len(built) == 2, TIMEOUT)
        assert events[2].plan.objective == "p5"
    finally:
        release_record.set()
        probe.executor.remove_node(node)
        node.destroy_node()
        probe.close()
    contents = read_log(out)
    plan_times = [m.log_time_ns for m in contents.on(T.PLAN_INPUTS)]
    assert check_log(contents).ok and len(plan_times) == 3
    assert built == [m.log_time_ns for m in contents.on(T.SIR_MAP)] == [plan_times[0], plan_times[2]]


def test_deactivate_returns_within_its_bound_while_a_write_is_stuck_and_the_file_is_finalised_after(
        ros_context, tmp_path):
    """Issue 20 defect 3 (the recorder): deactivate waited up to 30 s for the worker to write what is
    queued. Here a write is stuck (another thread holds the MCAP writer's lock for 8 s, as a stalled disk
    would): deactivate returns within DEACTIVATE_TIMEOUT_S, saying so, and the file is finalised once the
    write in progress ends."""
    from uav_cell_planner.ros.adapters.recorder import DEACTIVATE_TIMEOUT_S

    out = tmp_path / "stuck.mcap"
    probe = Probe(ros_context, "stuck_probe")
    recorders: list = []
    node = PlannerNode(adapters=[lambda n: recorders.append(RECORDER(n)) or recorders[-1]], context=ros_context,
                       parameter_overrides=[Parameter("mcap_path", value=str(out))])
    holding, release = threading.Event(), threading.Event()
    try:
        probe.executor.add_node(node)
        events = []
        node.plan_listeners.append(events.append)
        layout = random_layout(8, 4, 40, DEFAULT_MISSION.area)
        pubs = {t: probe.node.create_publisher(PoseArray, t, LATCHED_QOS) for t in (T.MBS_LAYOUT, T.UE_LAYOUT)}
        pubs[T.MBS_LAYOUT].publish(conv.xy_to_pose_array(layout.mbs_xy, 30.0, "map", 0))
        pubs[T.UE_LAYOUT].publish(conv.xy_to_pose_array(layout.ue_xy, 2.0, "map", 0))
        assert probe.spin_until(lambda: events and recorders[0].pending == 0, TIMEOUT)
        probe.spin_for(0.5)
        writer_lock = recorders[0].log.recorder._lock

        def stall() -> None:
            with writer_lock:
                holding.set()
                release.wait(8.0)

        threading.Thread(target=stall, daemon=True).start()
        assert holding.wait(5.0)
        ok, message = node.replan()  # plan 2: its records wait for the stuck writer
        assert ok, message
        began = time.monotonic()
        node.trigger_deactivate()
        took = time.monotonic() - began
        assert took <= min(DEACTIVATE_TIMEOUT_S, 5.0) + 1.0, f"deactivate took {took:.1f} s"
        assert "still writing" in recorders[0].error, recorders[0].error
        release.set()
        deadline = time.monotonic() + TIMEOUT
        while read_log(out).truncated and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not read_log(out).truncated, "the file was never finalised"
    finally:
        release.set()
        probe.executor.remove_node(node)
        node.destroy_node()
        probe.close()
