"""The replanning policy through the planner node, over real rclpy + DDS and a real MCAP file: a ``ue_state``
stream at 1 Hz of mission time during a flight gives at most one rewrite per ``replan_min_interval``, every
decision is on /diagnostics and in the MCAP log with its reason, a change skipped for the interval is
planned once it has passed, a change worth less than ``replan_min_gain`` is skipped with the figure, and bad
thresholds are refused by name. The flight is an adapter in the vehicle adapter's FlightClock role whose
mission clock the test sets, and which takes each published rest over at once, as a verified swap would."""
from __future__ import annotations

import math
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import PointCloud2

from ros_helpers import PlannerGraph, Probe, SilentAdapter
from uav_cell_planner.core import DEFAULT_MISSION, Layout, random_layout
from uav_cell_planner.core.replan_policy import REASONS, flown_remainder_value, relative_gain
from uav_cell_planner.log import topics as T
from uav_cell_planner.log.reader import read_log
from uav_cell_planner.ros import conversions as conv
from uav_cell_planner.ros.adapters.recorder import NodeRecorder
from uav_cell_planner.ros.flight_log.summary import summary_lines
from uav_cell_planner.ros.interfaces import LATCHED_QOS, PLANNER_NODE, REPLAN_DIAGNOSTIC, UE_STATE_TOPIC
from uav_cell_planner.ros.planner_node import PlannerNode
from uav_cell_planner.ros.ue_state import ue_state_cloud

pytestmark = pytest.mark.timeout(240)

MISSION = DEFAULT_MISSION
START_S = 1000.5  # mission_start_time, s (exact in binary)
START_NS = 1_000_500_000_000
TIMEOUT = 20.0


@pytest.fixture
def probe(ros_context):
    p = Probe(ros_context)
    yield p
    p.close()


class SwappingFlight(SilentAdapter):
    """A flight on its mission clock at ``t_s`` (None: no flight) that takes each published rest over at once
    (the plan it flies is the newest rest, as after a verified swap)."""

    def __init__(self, node):
        self.t_s: float | None = None
        self.flying = 1

    def on_plan(self, event):
        if event.continues:
            self.flying = event.sequence

    def flight_clock(self):
        return None if self.t_s is None else (self.t_s, self.flying, 0.0)


@contextmanager
def flying_planner(probe, mcap: Path, **params) -> Iterator[tuple[PlannerNode, SwappingFlight, list]]:
    """A recording planner (``mcap``) with a :class:`SwappingFlight` on the probe's executor, mission start
    START_S, ``params`` as overrides: yields (node, its flight, the plan events)."""
    flights: list[SwappingFlight] = []

    def flight(node):
        flights.append(SwappingFlight(node))
        return flights[-1]

    overrides = [Parameter("mission_start_time", value=START_S), Parameter("mcap_path", value=str(mcap))]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    node = PlannerNode(adapters=[NodeRecorder, flight], context=probe.node.context, parameter_overrides=overrides)
    try:
        probe.executor.add_node(node)
        events: list = []
        node.plan_listeners.append(events.append)
        yield node, flights[0], events
    finally:
        probe.executor.remove_node(node)
        node.destroy_node()


class Decisions:
    """The replanning decisions seen on /diagnostics: decision number -> its key/values (and message)."""

    def __init__(self, graph: PlannerGraph) -> None:
        self.graph = graph

    def all(self) -> dict[int, dict[str, str]]:
        return decisions_of(self.graph.diagnostics)

    def count(self) -> int:
        return max(self.all(), default=0)


def decisions_of(arrays: list) -> dict[int, dict[str, str]]:
    """Decision number -> values of the ``uav_cell_planner: replanning`` statuses of DiagnosticArrays."""
    out: dict[int, dict[str, str]] = {}
    for array in arrays:
        for status in array.status:
            if status.name == REPLAN_DIAGNOSTIC:
                values = conv.diagnostic_values(status) | {"message": status.message}
                if int(values["decision"]) > 0:
                    out[int(values["decision"])] = values
    return out


def logged_decisions(mcap: Path) -> dict[int, dict[str, str]]:
    return decisions_of([deserialize_message(m.data, DiagnosticArray) for m in read_log(mcap).on(T.DIAGNOSTICS)])


def walking_ues(seed: int, n: int, steps: int, speed_mps: float = 1.5):
    """(positions, velocities) of ``n`` UEs every second for ``steps`` s: random-waypoint-like walkers at
    ``speed_mps`` that pick a new heading at random (a fifth of them every second), reflected at the area's edges."""
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = MISSION.area
    lo, hi = np.array([x0, y0]), np.array([x1, y1])
    xy = rng.uniform(lo + 50, hi - 50, size=(n, 2))
    v = np.zeros((n, 2))
    out = []
    for k in range(steps):
        turn = (rng.random(n) < 0.2) | (k == 0)
        heading = rng.uniform(0, 2 * math.pi, int(turn.sum()))
        v[turn] = speed_mps * np.column_stack([np.cos(heading), np.sin(heading)])
        out.append((xy.copy(), v.copy()))
        xy = xy + v
        below, above = xy < lo, xy > hi
        xy = np.where(below, 2 * lo - xy, np.where(above, 2 * hi - xy, xy))
        v = np.where(below | above, -v, v)
    return out


def test_a_ue_state_stream_in_flight_gives_at_most_one_rewrite_per_interval_and_every_decision_is_recorded(
        probe, tmp_path):
    """60 ue_state messages, one per second of mission time (t = 40..99 s), during a flight: today every
    message planned and published a rest (until their switches, each after the last, passed T: far more than
    7); with replan_min_interval 10 s at most 7 (t = 40, 50, ..., 100 at the most), each message gets a decision at its mission time, every decision (numbered) is on
    /diagnostics and in the MCAP log with its reason, the counters add up, and ``--summary`` reports them."""
    mcap = tmp_path / "stream.mcap"
    graph = PlannerGraph(probe)
    decisions = Decisions(graph)
    state_pub = probe.node.create_publisher(PointCloud2, UE_STATE_TOPIC, LATCHED_QOS)
    mbs = random_layout(3, 4, 10, MISSION.area).mbs_xy
    stream = walking_ues(5, 60, 100)
    with flying_planner(probe, mcap, replan_min_gain=0.0) as (node, flight, events):
        graph.mbs_pub.publish(conv.xy_to_pose_array(mbs, 30.0, "map", 0))
        xy, v = stream[0]
        state_pub.publish(ue_state_cloud(xy, v, "map", START_NS))
        assert probe.spin_until(lambda: events and decisions.count() >= 1, TIMEOUT)
        assert decisions.all()[1]["reason"] == "no_flight"  # before the flight: a whole mission, as before
        per_message: list[dict[str, str]] = []
        for t in range(40, 100):
            flight.t_s = float(t)
            before = decisions.count()
            xy, v = stream[t]
            state_pub.publish(ue_state_cloud(xy, v, "map", START_NS + t * 1_000_000_000))
            assert probe.spin_until(lambda: any(
                float(d.get("mission_time_s") or -1) == t for n, d in decisions.all().items() if n > before),
                TIMEOUT), (t, decisions.all().get(decisions.count()))
            per_message.append(next(d for n, d in sorted(decisions.all().items())
                                    if n > before and float(d.get("mission_time_s") or -1) == t))
        probe.spin_for(0.5)  # the last diagnostics reach the probe and the recorder
        rests = [e for e in events if e.continues]
        seen = decisions.all()
    logged = logged_decisions(mcap)
    assert len(rests) <= 7, [e.plan.first_step for e in rests]  # today: one per message
    assert len(rests) >= 5  # min_gain 0: the interval is what bounds them (t = 40, 50, ..., 90)
    assert all(d["outcome"] in ("replanned", "skipped") and d["reason"] in REASONS for d in per_message)
    written = [d for d in per_message if d["outcome"] == "replanned"]
    times = [float(d["mission_time_s"]) for d in written]
    assert all(b - a >= 10.0 for a, b in zip(times, times[1:])), times
    for d in per_message:
        if d["reason"] == "interval":
            assert 0 < float(d["interval_left_s"]) <= 10.0 and "between rewrites left" in d["message"], d
    assert sorted(seen) == list(range(1, max(seen) + 1)), "a decision missing on /diagnostics"
    assert sorted(logged) == sorted(seen), "the MCAP log holds other decisions than /diagnostics"
    for number, values in seen.items():
        assert logged[number]["reason"] == values["reason"] and logged[number]["message"] == values["message"]
    last = seen[max(seen)]
    assert int(last["rewrites"]) == len(rests) == sum(int(last[f"count_{r}"]) for r in ("gain", "mission_changed",
                                                                                           "requested"))
    assert int(last["decisions"]) == max(seen) == sum(int(last[f"count_{r}"]) for r in REASONS)
    assert int(last["count_interval"]) >= 60 - 7 - int(last["count_below_gain"])
    # uav-cell-replay --summary tells the counters from the log.
    told = [line for line in summary_lines(read_log(mcap)) if line.startswith("replanning:")]
    assert told and told[0].startswith(f"replanning: {max(seen)} decisions, {len(rests)} rests written in flight"), told
    assert f"interval {last['count_interval']}" in told[0], told


def _static(ue_xy: np.ndarray, mbs_xy: np.ndarray) -> Layout:
    return Layout(mbs_xy=mbs_xy, ue_xy=ue_xy)


def test_a_change_inside_the_interval_is_planned_once_it_has_passed_with_the_latest_layout(probe, tmp_path):
    """A change at t = 52 s, 2 s after a rewrite: today planned and written at once; now skipped (8 s left) and
    judged again, with the layout held then (a third one, received at t = 55 s), once the flight's clock has
    passed t = 60 s, without any further message."""
    graph = PlannerGraph(probe)
    decisions = Decisions(graph)
    layouts = [random_layout(seed, 4, 60, MISSION.area) for seed in (11, 12, 13, 17)]
    with flying_planner(probe, tmp_path / "pending.mcap", replan_min_gain=0.0) as (node, flight, events):
        graph.publish(layouts[0])
        assert probe.spin_until(lambda: len(events) == 1, TIMEOUT)
        flight.t_s = 50.0
        graph.ue_pub.publish(conv.xy_to_pose_array(layouts[1].ue_xy, 2.0, "map", 0))
        assert probe.spin_until(lambda: len(events) == 2 and decisions.count() == 2, TIMEOUT)
        assert events[1].continues == 1 and decisions.all()[2]["outcome"] == "replanned"
        for t, lay in ((52.0, layouts[2]), (55.0, layouts[3])):
            flight.t_s = t
            before = decisions.count()
            graph.ue_pub.publish(conv.xy_to_pose_array(lay.ue_xy, 2.0, "map", 0))
            assert probe.spin_until(lambda: decisions.count() > before, TIMEOUT)
            skipped = decisions.all()[decisions.count()]
            assert (skipped["reason"], skipped["pending"]) == ("interval", "true"), skipped
            assert float(skipped["interval_left_s"]) == pytest.approx(60.0 - t)
        probe.spin_for(1.0)
        assert len(events) == 2, "a change inside the interval was written"
        flight.t_s = 60.5  # the interval has passed; no message
        assert probe.spin_until(lambda: len(events) == 3, 5.0), decisions.all()[decisions.count()]
        rest = events[2]
        np.testing.assert_array_equal(rest.planner.layout.ue_xy, layouts[3].ue_xy)  # the latest layout
        assert rest.continues == 2 and rest.plan.first_step == math.ceil((60.5 + node.settings.replan_margin) / 8)
        probe.spin_for(0.3)
        last = decisions.all()[decisions.count()]
        assert last["outcome"] == "replanned" and last["pending"] == "false" and last["plan"] == str(rest.sequence)
        assert int(last["count_interval"]) == 2 and int(last["rewrites"]) == 2


def test_a_change_worth_less_than_the_threshold_is_skipped_with_the_figure(probe, tmp_path):
    """20 of 100 UEs moved 100 m east at t = 100 s: the rest gains 0.05 % over the flown plan on the new layout;
    today it was planned and written; now, with replan_min_gain 0.1 %, skipped, its gain on /diagnostics and in the log, equal
    to the core's figure, and no plan published. A whole new layout is then worth it (above the threshold)."""
    mcap = tmp_path / "gain.mcap"
    graph = PlannerGraph(probe)
    decisions = Decisions(graph)
    base = random_layout(21, 4, 100, MISSION.area)
    nudged = base.ue_xy.copy()
    nudged[:20, 0] = np.minimum(nudged[:20, 0] + 100.0, MISSION.area[2])
    with flying_planner(probe, mcap, replan_min_gain=0.001) as (node, flight, events):
        graph.publish(base)
        assert probe.spin_until(lambda: len(events) == 1, TIMEOUT)
        flight.t_s = 100.0
        before = decisions.count()
        graph.ue_pub.publish(conv.xy_to_pose_array(nudged, 2.0, "map", 0))
        assert probe.spin_until(lambda: decisions.count() > before, TIMEOUT)
        probe.spin_for(0.5)
        assert len(events) == 1, "a rest worth less than replan_min_gain was written"
        skipped = decisions.all()[decisions.count()]
        # The core's figure: the rest on the nudged layout against the flown plan on it, from the switch step.
        from uav_cell_planner.core import Planner
        planner = Planner(MISSION, _static(nudged, base.mbs_xy))
        flown = events[0].plan
        rest = planner.replan(flown, 100.0, node.settings.replan_margin)
        gain = relative_gain(rest.objective_value, flown_remainder_value(planner, flown, rest.first_step, "pf",
                                                                         MISSION))
        assert 0 < gain < node.settings.replan_min_gain, gain
        assert (skipped["outcome"], skipped["reason"]) == ("skipped", "below_gain"), skipped
        assert float(skipped["gain"]) == pytest.approx(gain, abs=1e-12) and int(skipped["switch_step"]) == rest.first_step
        assert f"{gain:+.4%}" in skipped["message"] and "not above replan_min_gain 0.1000%" in skipped["message"]
        flight.t_s = 101.0
        other = random_layout(22, 4, 100, MISSION.area)
        graph.ue_pub.publish(conv.xy_to_pose_array(other.ue_xy, 2.0, "map", 0))
        assert probe.spin_until(lambda: len(events) == 2, TIMEOUT)
        probe.spin_for(0.5)
        written = decisions.all()[decisions.count()]
        assert written["reason"] == "gain" and float(written["gain"]) >= node.settings.replan_min_gain
    logged = logged_decisions(mcap)
    assert logged[int(skipped["decision"])]["gain"] == skipped["gain"]
    assert logged[int(written["decision"])]["outcome"] == "replanned"


@pytest.mark.parametrize("name, value, fragment", [
    ("replan_min_gain", -0.01, "parameter replan_min_gain must be >= 0"),
    ("replan_min_gain", float("nan"), "parameter replan_min_gain must be finite"),
    ("replan_min_interval", -1.0, "parameter replan_min_interval must be >= 0"),
    ("replan_min_interval", "10", "parameter replan_min_interval must be a number"),
])
def test_bad_thresholds_are_refused_by_name_and_a_threshold_change_plans_nothing(probe, tmp_path, name, value,
                                                                                fragment):
    graph = PlannerGraph(probe)
    with flying_planner(probe, tmp_path / "params.mcap") as (node, flight, events):
        graph.publish(random_layout(31, 4, 40, MISSION.area))
        assert probe.spin_until(lambda: len(events) == 1, TIMEOUT)
        client = AsyncParameterClient(probe.node, PLANNER_NODE)
        assert client.wait_for_services(TIMEOUT)
        [result] = probe.result(client.set_parameters([Parameter(name, value=value)]), TIMEOUT).results
        assert not result.successful and fragment in result.reason, result.reason
        [result] = probe.result(client.set_parameters([Parameter(name, value=3.0)]), TIMEOUT).results
        assert result.successful and getattr(node.settings, name) == 3.0
        probe.spin_for(0.3)
        assert len(events) == 1  # the policy's thresholds judge the next change: nothing is replanned
