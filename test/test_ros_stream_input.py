"""Bad input in a ``ue_state`` stream during a flight (issue 19): a cloud with NaN, one 10 km away, one
stamped before the state held, and 20 messages in a second of mission time are each refused by name (or,
the burst, judged by the replanning policy) and never interrupt the flight: the plan flown stays the one
continued, and the next good message is planned as its rest. Real rclpy and DDS; the flight is an adapter
in the vehicle adapter's FlightClock role (test_ros_replan_policy.py)."""
from __future__ import annotations

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import PointCloud2

from ros_helpers import PlannerGraph, Probe
from test_ros_replan_policy import MISSION, START_NS, TIMEOUT, Decisions, flying_planner, walking_ues
from uav_cell_planner.core import random_layout
from uav_cell_planner.ros import conversions as conv
from uav_cell_planner.ros.interfaces import LATCHED_QOS, UE_STATE_TOPIC
from uav_cell_planner.ros.ue_state import ue_state_cloud

pytestmark = pytest.mark.timeout(240)

S = 1_000_000_000  # ns per s


@pytest.fixture
def probe(ros_context):
    p = Probe(ros_context)
    yield p
    p.close()


def test_bad_clouds_in_a_stream_are_refused_by_name_and_the_flight_goes_on(probe, tmp_path):
    graph = PlannerGraph(probe)
    decisions = Decisions(graph)
    pub = probe.node.create_publisher(PointCloud2, UE_STATE_TOPIC, LATCHED_QOS)
    mbs = random_layout(3, 4, 10, MISSION.area).mbs_xy
    stream = walking_ues(7, 40, 80)
    with flying_planner(probe, tmp_path / "bad.mcap", replan_min_gain=0.0) as (node, flight, events):
        graph.mbs_pub.publish(conv.xy_to_pose_array(mbs, 30.0, "map", 0))
        xy, v = stream[0]
        pub.publish(ue_state_cloud(xy, v, "map", START_NS))
        assert probe.spin_until(lambda: events, TIMEOUT)
        flight.t_s = 40.0
        xy, v = stream[40]
        pub.publish(ue_state_cloud(xy, v, "map", START_NS + 40 * S))
        assert probe.spin_until(lambda: any(e.continues for e in events), TIMEOUT)
        flown, plans = flight.flying, len(events)

        def refused(cloud: PointCloud2, fragment: str) -> DiagnosticStatus:
            since = len(graph.diagnostics)
            pub.publish(cloud)
            status = graph.wait_status(since, DiagnosticStatus.WARN, fragment)
            assert "layout rejected, keeping the last good one" in status.message, status.message
            return status

        flight.t_s = 45.0
        bad = stream[45][0].copy()
        bad[3, 0] = np.nan
        refused(ue_state_cloud(bad, stream[45][1], "map", START_NS + 45 * S), "non-finite position")
        far = stream[46][0] + np.array([10_000.0, 0.0])
        refused(ue_state_cloud(far, stream[46][1], "map", START_NS + 46 * S), "outside")
        refused(ue_state_cloud(stream[30][0], stream[30][1], "map", START_NS + 30 * S),
                "is before that of the UE state held")
        probe.spin_for(0.3)
        assert len(events) == plans and flight.flying == flown  # nothing planned, the flight goes on
        # 20 messages within one second of mission time: at most one rewrite (the policy's interval).
        for k in range(20):
            flight.t_s = 51.0 + k / 20
            xy, v = stream[51]
            pub.publish(ue_state_cloud(xy + k * 0.05, v, "map", START_NS + 51 * S + k * (S // 20)))
            probe.spin_for(0.02)
        probe.spin_for(1.0)  # (messages that arrive within one replan tick are judged together)
        assert decisions.count() > 2, decisions.all()
        rests = [e for e in events[plans:] if e.continues]
        assert len(rests) <= 1, [e.plan.first_step for e in rests]
        assert all(e.continues for e in events[plans:])  # never a whole mission from step 0 in flight
        reasons = {d["reason"] for n, d in decisions.all().items() if n > 2}
        assert reasons <= {"interval", "gain", "below_gain"}, reasons


def test_a_rest_identical_to_the_one_being_written_is_not_written_again(probe, tmp_path):
    """A change while the last rest is still on its way to the vehicle (the flight has not taken it over)
    is judged against that rest, the one the vehicle will fly: in the stream SITL flight two more copies of
    the same rest were written within 20 s of mission time (each write restarts ArduCopter's leg: the vehicle
    slowed to 3.5 m/s and fell 126 m behind). Here the second change (a UE moved 0.5 m) gives the same rest:
    skipped, gain 0 over the rest being written, where it was written again (its gain over the flown plan)."""
    graph = PlannerGraph(probe)
    decisions = Decisions(graph)
    pub = probe.node.create_publisher(PointCloud2, UE_STATE_TOPIC, LATCHED_QOS)
    mbs = random_layout(3, 4, 10, MISSION.area).mbs_xy
    stream = walking_ues(7, 40, 80)
    with flying_planner(probe, tmp_path / "same.mcap", replan_min_gain=0.0, replan_min_interval=0.0) as (
            node, flight, events):
        graph.mbs_pub.publish(conv.xy_to_pose_array(mbs, 30.0, "map", 0))
        pub.publish(ue_state_cloud(*stream[0], "map", START_NS))
        assert probe.spin_until(lambda: events, TIMEOUT)
        flight.t_s = 40.0
        pub.publish(ue_state_cloud(*stream[40], "map", START_NS + 40 * S))
        assert probe.spin_until(lambda: any(e.continues for e in events), TIMEOUT)
        first = next(e for e in events if e.continues)
        flight.flying = 1  # the flight has not taken the rest over yet (it is still being written)
        flight.t_s = 40.0  # (the same switch step)
        moved = stream[40][0].copy()
        moved[0] += 0.5
        before = decisions.count()
        pub.publish(ue_state_cloud(moved, stream[40][1], "map", START_NS + 40 * S + 1))
        assert probe.spin_until(lambda: decisions.count() > before, TIMEOUT)
        probe.spin_for(0.3)
        last = decisions.all()[decisions.count()]
        assert [e for e in events if e.continues] == [first], "the same rest was written again"
        assert last["outcome"] == "skipped" and last["reason"] == "below_gain", last
        assert "+0.0000%" in last["message"], last["message"]
