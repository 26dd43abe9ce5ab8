"""The planner node flies on PX4 SITL (SIH): ``mavlink_mission:=vehicle``, ``~/start_mission``, and
the UE layout replaced in flight: the node plans the rest, the session writes it as PX4 takes it
(the whole list, no item marked current: PX4 has no MISSION_WRITE_PARTIAL_LIST) and the vehicle
goes on without a stop and meets T. Skipped where PX4 SITL is absent."""
from __future__ import annotations

from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from px4_support import FAST_PARAMS, PX4_HOME, px4_or_skip, running_px4
from ros_helpers import NodeProcess, Probe, executable
from uav_cell_planner.core import DEFAULT_MISSION, random_layout
from uav_cell_planner.ros import conversions as conv
from uav_cell_planner.log import topics as T
from uav_cell_planner.ros.interfaces import (DIAGNOSTICS_QOS, FLIGHT_DIAGNOSTIC, LATCHED_QOS, MBS_LAYOUT_TOPIC,
                                             PLANNER_NODE, UE_LAYOUT_TOPIC)

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(400)]


# Each replacing UE layout is one whose rest gains over the flown plan (the replanning policy writes no
# rest that does not): in the far case, two steps before T, seed 9's rest is the flown plan (gain 0).
@pytest.mark.parametrize("duration_s, replace_at_s, plan_flies, dist_1wp_m, other_seed",
                         [(120.0, 30.0, True, None, 9), (120.0, 70.0, True, 300.0, 14), (240.0, 100.0, False, None, 9)],
                         ids=["short", "far", "paper"])
def test_node_replans_in_flight_on_px4(ros_context, tmp_path: Path, duration_s: float, replace_at_s: float,
                                       plan_flies: bool, dist_1wp_m: float | None, other_seed: int) -> None:
    """What ArduCopter's node test asserts, on PX4: the short mission (T = 120 s) replaced at t = 30 s
    while it flies at speed, and at t = 70 s with MIS_DIST_1WP set to 300 m, farther than that from
    the mission's first waypoint (PX4 would refuse the rest and loiter if it were left there), the paper's
    (T = 240 s) at t = 100 s, where its plan hovers. The full
    rewrite keeps the items the vehicle flies, so PX4 goes on to the same waypoint: no stop where
    the plan flies (measured: no dip at all, unlike ArduCopter's restarted leg) and no turn back."""
    px4_or_skip()
    probe = Probe(ros_context, "px4_flight_probe")
    node = probe.node
    flight: list[dict[str, str]] = []
    node.create_subscription(DiagnosticArray, T.DIAGNOSTICS, lambda m: flight.extend(
        conv.diagnostic_values(s) | {"message": s.message} for s in m.status if s.name == FLIGHT_DIAGNOSTIC),
        DIAGNOSTICS_QOS)
    progress = probe.collect(Float64MultiArray, "flight_progress", 10)
    pubs = {t: node.create_publisher(PoseArray, t, LATCHED_QOS) for t in (UE_LAYOUT_TOPIC, MBS_LAYOUT_TOPIC)}
    lay = random_layout(1, 4, 100, DEFAULT_MISSION.area)
    pubs[MBS_LAYOUT_TOPIC].publish(conv.xy_to_pose_array(lay.mbs_xy, 30.0, "map", 0))
    pubs[UE_LAYOUT_TOPIC].publish(conv.xy_to_pose_array(lay.ue_xy, 2.0, "map", 0))
    start = node.create_client(Trigger, f"/{PLANNER_NODE}/start_mission")
    replaced: list[float] = []
    try:
        # At 5x: a rest is a whole-list upload, whose wall time PX4 sometimes stretches to 5-12 s; at 10x
        # that is 50-120 s of the flight, past the waypoints the rest keeps (then it is cancelled).
        with running_px4(tmp_path, {**FAST_PARAMS, **({"MIS_DIST_1WP": dist_1wp_m} if dist_1wp_m else {})},
                         speedup=5) as px4, NodeProcess(
                [executable("planner"), "--ros-args", "-p", f"mavlink_url:={px4.url}", "-p", "mavlink_mission:=vehicle",
                 "-p", f"duration:={duration_s}", "-p", f"origin_lat:={PX4_HOME[0]}", "-p", f"origin_lon:={PX4_HOME[1]}",
                 "-p", f"origin_alt:={PX4_HOME[2]}"], tmp_path) as planner:
            assert start.wait_for_service(20.0), planner.output()
            response = None
            for _ in range(60):
                # It answers once the vehicle is in AUTO.MISSION: PX4 arms after ~30 s and takes off at
                # MPC_TKO_SPEED / MPC_Z_V_AUTO_UP (1.5-3 m/s) to 120 m first; PX4's lockstep slows down on
                # a loaded machine, where that took more than 20 s of wall time (3 of 3 runs once).
                response = probe.result(start.call_async(Trigger.Request()), 120.0)
                if response.success or "NO_MISSION" not in response.message:
                    break
                probe.spin_until(lambda: False, 0.5)
            assert response is not None and response.success, (response, planner.output())

            def done() -> bool:
                if not replaced and progress and progress[-1].data[0] >= replace_at_s:
                    other = random_layout(other_seed, 4, 100, DEFAULT_MISSION.area)
                    pubs[UE_LAYOUT_TOPIC].publish(conv.xy_to_pose_array(other.ue_xy, 2.0, "map", 0))
                    replaced.append(progress[-1].data[0])
                return any(f["status"] in ("finished", "failed") for f in flight)

            assert probe.spin_until(done, 360.0), (flight[-1:], planner.output())
            assert planner.stop() == 0
            output = planner.output()
    finally:
        probe.close()
    assert replaced, output
    final = [f for f in flight if f["status"] in ("finished", "failed")][-1]
    told = [line for line in output.splitlines() if "in flight" in line or "replanned rest" in line]
    figures = {k: final[k] for k in final if "switch" in k or k.startswith("arrival") or k.startswith("error")}
    print(f"\nPX4 node replanning: {figures}\n" + "\n".join(told))
    assert final["status"] == "finished", (final, output)
    assert final["switches"] == "1" and "in flight: the rest from step" in output, output
    assert abs(float(final["arrival_error_pct"])) <= 2.0, (figures, told)
    assert float(final["error_median_m"]) <= 10.0, (dict(final), told)
    assert float(final["error_median_after_switch_m"]) <= 10.0, (figures, told)
    if plan_flies:
        assert float(final["planned_speed_min_after_switch_mps"]) > 5.0, figures
        assert float(final["speed_min_after_switch_mps"]) >= 1.0, figures
    assert float(final["turn_max_after_switch_deg"]) <= float(final["planned_turn_max_after_switch_deg"]) + 45.0, \
        figures
