"""The planner node flies on the shared ArduCopter SITL: ``mavlink_mission:=vehicle``, a verified
vehicle-timed upload, ``~/start_mission``, ``vehicle_pose`` / ``planned_pose`` / ``flight_progress``
published, the flight's figures on /diagnostics, all of it in the MCAP log, and
``uav-cell-replay --summary`` reporting the flight. Skipped where the SITL is absent."""
from __future__ import annotations

import contextlib
import re
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray, PoseStamped
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from mavlink_relay import OutageRelay
from ros_helpers import NodeProcess, Probe, executable
from sitl_support import SPEEDUP, running_sitl, sitl_or_skip
from uav_cell_planner.core import DEFAULT_MISSION, random_layout
from uav_cell_planner.log import topics as T
from uav_cell_planner.log.reader import read_log
from uav_cell_planner.cli.replay import main as replay_main
from uav_cell_planner.ros.adapters.flight import PROGRESS_FIELDS
from uav_cell_planner.ros.flight_log.flown import score_log
from uav_cell_planner.ros import conversions as conv
from uav_cell_planner.ros.interfaces import (DIAGNOSTICS_QOS, FLIGHT_DIAGNOSTIC, LATCHED_QOS, MBS_LAYOUT_TOPIC,
                                             PLANNER_NODE, UE_LAYOUT_TOPIC)

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(240)]

DURATION_S = 120.0


def _fly_through_the_node(ros_context, tmp_path: Path, replace_at_s: float | None = None,
                          duration_s: float = DURATION_S, params: tuple[str, ...] = (),
                          during: Any = None, speedup: int = SPEEDUP,
                          outage: tuple[float, float] | None = None, replace_in_outage: bool = False,
                          sitl_params: dict[str, float] | None = None, each: Any = None, other_seed: int = 9) -> dict:
    """Start a planner on a fresh SITL, publish the paper layout, ~/start_mission, wait for the end;
    with ``replace_at_s``, publish another UE layout when the mission clock passes it; ``params``:
    more ``name:=value`` parameters of the node; ``during(probe)`` is called once at t = 10 s of the
    flight, its result in ``run["during"]``; ``speedup``: the SITL's; ``outage``: (start after AUTO,
    length) of a telemetry outage, vehicle time, s, through a loopback relay (mavlink_relay.py);
    ``replace_in_outage``: publish the other UE layout once the node says the link is lost;
    ``sitl_params``: the SITL's parameters; ``each(probe, sitl_url, flight, progress)``: called on
    every spin until the flight ends (what it returns last is ``run["each"]``); ``other_seed``: the seed of
    the replacing UE layout (the MBSs stay)."""
    probe = Probe(ros_context, "flight_probe")
    node = probe.node
    flight: list[dict[str, str]] = []
    node.create_subscription(DiagnosticArray, T.DIAGNOSTICS, lambda m: flight.extend(
        conv.diagnostic_values(s) | {"message": s.message} for s in m.status if s.name == FLIGHT_DIAGNOSTIC),
        DIAGNOSTICS_QOS)
    poses = probe.collect(PoseStamped, "vehicle_pose", 10)
    planned = probe.collect(PoseStamped, "planned_pose", 10)
    progress = probe.collect(Float64MultiArray, "flight_progress", 10)
    pubs = {t: node.create_publisher(PoseArray, t, LATCHED_QOS) for t in (UE_LAYOUT_TOPIC, MBS_LAYOUT_TOPIC)}
    lay = random_layout(1, 4, 100, DEFAULT_MISSION.area)
    pubs[MBS_LAYOUT_TOPIC].publish(conv.xy_to_pose_array(lay.mbs_xy, 30.0, "map", 0))
    pubs[UE_LAYOUT_TOPIC].publish(conv.xy_to_pose_array(lay.ue_xy, 2.0, "map", 0))
    start = node.create_client(Trigger, f"/{PLANNER_NODE}/start_mission")
    mcap = tmp_path / "flight.mcap"
    replaced: list[float] = []
    done_during: list[Any] = []
    each_result: list[Any] = []
    try:
        with running_sitl(tmp_path, sitl_params, speedup=speedup) as sitl_url, contextlib.ExitStack() as stack:
            url = sitl_url
            if outage is not None:
                relay = stack.enter_context(OutageRelay(sitl_url))
                relay.outage(*outage)
                url = relay.url
            planner = stack.enter_context(NodeProcess(
                [executable("planner"), "--ros-args", "-p", f"mavlink_url:={url}", "-p", "mavlink_mission:=vehicle",
                 "-p", f"duration:={duration_s}", "-p", f"mcap_path:={mcap}",
                 *[a for p in params for a in ("-p", p)]], tmp_path))
            assert start.wait_for_service(20.0), planner.output()
            # Before the upload is verified the start is refused by name.
            began = time.monotonic()
            while True:
                response = probe.result(start.call_async(Trigger.Request()), 20.0)
                if response.success or "NO_MISSION" not in response.message or time.monotonic() - began > 30:
                    break
                time.sleep(0.5)
            assert response.success, (response.message, planner.output())

            def done() -> bool:
                if replace_in_outage and not replaced and flight and "link lost since" in flight[-1]["message"]:
                    other = random_layout(other_seed, 4, 100, DEFAULT_MISSION.area)
                    pubs[UE_LAYOUT_TOPIC].publish(conv.xy_to_pose_array(other.ue_xy, 2.0, "map", 0))
                    replaced.append(progress[-1].data[0])
                if replace_at_s is not None and not replaced and progress and progress[-1].data[0] >= replace_at_s:
                    other = random_layout(other_seed, 4, 100, DEFAULT_MISSION.area)
                    pubs[UE_LAYOUT_TOPIC].publish(conv.xy_to_pose_array(other.ue_xy, 2.0, "map", 0))
                    replaced.append(progress[-1].data[0])
                if during is not None and not done_during and progress and progress[-1].data[0] >= 10.0:
                    done_during.append(during(probe))
                if each is not None:
                    each_result[:] = [each(probe, sitl_url, flight, progress)]
                return any(f["status"] in ("finished", "failed") for f in flight)

            assert probe.spin_until(done, 60.0 + duration_s), (flight[-1:], planner.output())
            assert planner.stop() == 0
            output = planner.output()
    finally:
        probe.close()
    return {"flight": flight, "poses": poses, "planned": planned, "progress": progress, "mcap": mcap,
            "replaced": replaced, "output": output, "during": done_during[0] if done_during else None,
            "each": each_result[0] if each_result else None}


def _published_and_logged(run: dict, capsys) -> None:
    """What a flight through the node shows: ``vehicle_pose``, ``planned_pose`` and
    ``flight_progress`` published and recorded with the MAVLink records, and ``uav-cell-replay
    --summary`` reporting the flight with its figures."""
    flight, poses, planned, progress, mcap = (run[k] for k in ("flight", "poses", "planned", "progress", "mcap"))
    assert any(f["status"] == "flying" and "late_s" in f for f in flight)
    assert len(poses) > 20 and all(p.header.frame_id == "map" for p in poses)
    # At the flight height (the second half of the poses: ArduCopter may descend after the mission's end,
    # which the last pose caught in one run, 112.5 m, 0.6 s of wall time after the vehicle stopped).
    assert abs(float(np.median([p.pose.position.z for p in poses[len(poses) // 2:]])) - DEFAULT_MISSION.uav_height) < 5.0
    assert planned and progress and len(progress[0].data) == len(PROGRESS_FIELDS)
    assert progress[0].layout.dim[0].label == ",".join(PROGRESS_FIELDS)
    contents = read_log(mcap)
    for topic in (T.VEHICLE_POSE, T.PLANNED_POSE, T.FLIGHT_PROGRESS, T.MAVLINK_MISSION):
        assert contents.on(topic), f"nothing recorded on {topic}"
    capsys.readouterr()
    assert replay_main([str(mcap), "--summary"]) == 0
    out = capsys.readouterr().out
    assert "flights: 1" in out and ": finished" in out and "arrival_error_pct=" in out, out


# The short flight asserts the speed floor at the switch: at 10x the rewrite's items reach the vehicle
# over twice the simulated time they take at 5x, and each item written restarts ArduCopter's leg (one
# CI run on a loaded machine dipped to 1.4 m/s at 10x), so it flies at 5x (12 s more).
# Each replacing layout is one whose rest gains over the flown plan (the replanning policy writes no
# rest that does not: seed 9 loses 0.12 % in the short one). The paper case also flies at 5x: at 10x one CI
# run's rest was on the vehicle only 16.6 s after the change (median 10.6 m after the switch; the cause
# was not confirmed, a rest's items span twice the vehicle time there).
# The median error after the switch is the 10 m but in the short one: there the rest flies at
# 14-17.7 m/s, the vehicle's top speed, right after the switch, and the 4 s that ArduCopter's restart at
# the write costs (doc/mavlink.md) are only caught up by t = 80 s: 17 m measured (with the kept-waypoints
# rule before, 8 m, but the rest took over at t = 64 s and the flight recovered 3 % of the J the ideal
# switch buys; now 96 %, asserted for every case below).
@pytest.mark.parametrize("duration_s, replace_at_s, plan_flies, speedup, other_seed, median_after_m",
                         [(120.0, 30.0, True, 5, 7, 25.0), (240.0, 100.0, False, 5, 9, 10.0),
                          (320.0, 100.0, False, 5, 9, 10.0), (240.0, 16.0, True, 5, 9, 10.0),
                          (320.0, 2.0, True, 5, 9, 10.0)],
                         ids=["short", "paper", "hover", "run", "cut"])
def test_node_replans_in_flight_without_stopping(ros_context, tmp_path: Path, capsys, duration_s: float,
                                                 replace_at_s: float, plan_flies: bool, speedup: int,
                                                 other_seed: int, median_after_m: float) -> None:
    """The node flies the plan through ``~/start_mission`` on schedule and publishes and logs the flight
    (:func:`_published_and_logged`); the UE layout is replaced in flight (the short mission at t = 30 s,
    flying at 9.7 m/s; the paper's T = 240 s at t = 100 s, 10 s before its hold ends; T = 320 s at
    t = 100 s, in a hold that lasts to t = 194 s; T = 240 s at t = 16 s, in its first run at 12 m/s; T = 320 s
    at t = 2 s, on its first leg at 12.5 m/s, 15.5 s before its waypoint: the rest cuts that leg):
    the node plans the rest from the flown state (in the long hold: from where the vehicle holds) and
    it takes over within 2 delta + replan_margin = 20 s of the change (issue 19 item 1); the vehicle gets
    it without a stop or a turn back, follows it, still meets T, and flies most of what the switch buys."""
    sitl_or_skip()
    run = _fly_through_the_node(ros_context, tmp_path, replace_at_s=replace_at_s, duration_s=duration_s,
                                speedup=speedup, other_seed=other_seed)
    assert run["replaced"], run["output"]
    final = [f for f in run["flight"] if f["status"] in ("finished", "failed")][-1]
    assert final["status"] == "finished", (final, run["output"])
    assert final["switches"] == "1" and "in flight: the rest from step" in run["output"], run["output"]
    figures = {k: final[k] for k in final if "switch" in k or "plan_flies" in k or k.startswith("arrival")}
    told = [line for line in run["output"].splitlines() if "in flight" in line or "replanned rest" in line
            or "hold at" in line or "write waited" in line]
    score = score_log(run["mcap"])
    gains = {name: g["objective_value"] for name, g in score.gains().items()}
    print("in-flight replan figures:", {k: final[k] for k in final if "error" in k or "arrival" in k or "skips" in k},
          figures, "J gained over plan-once:", gains, *told, sep="\n", file=sys.__stderr__)
    assert abs(float(final["arrival_error_pct"])) <= 2.0, (figures, told)
    assert float(final["error_median_m"]) <= 10.0, (dict(final), told)  # the whole flight, against the joined plan
    assert float(final["error_median_after_switch_m"]) <= median_after_m, (figures, told)
    rest_from = [float(m.group(1)) for m in re.finditer(r"in flight: the rest from step \d+, t = ([\d.]+) s",
                                                         run["output"])]
    with capsys.disabled():
        print(f"\nlatency: changed at t = {run['replaced'][0]:.1f} s, the rest from t = {rest_from[0]:g} s")
    # Issue 19 item 1: the rest takes over within 2 delta + replan_margin = 20 s, flying or holding.
    assert rest_from[0] - run["replaced"][0] <= 20.0, (rest_from, run["replaced"], told)
    # ... and the flight buys most of what switching at once buys (scored on the new layout).
    assert gains["ideal"] > 0 and gains["flown"] >= 0.5 * gains["ideal"], (gains, told)
    # Where the plan flies (>= 3 m/s) after the switch: never below 1 m/s, never over 90 degrees off its course.
    slowest, off = (float(final[k]) for k in ("speed_min_where_plan_flies_mps", "heading_off_max_where_plan_flies_deg"))
    assert slowest >= 1.0 and off <= 90.0, (figures, told)
    if plan_flies:
        assert float(final["planned_speed_min_after_switch_mps"]) > 5.0, figures
        assert float(final["speed_min_after_switch_mps"]) >= 1.0, figures
    # No turn back: within 20 s of the switch the vehicle turns no more than the plan does (+ 45 deg).
    assert float(final["turn_max_after_switch_deg"]) <= float(final["planned_turn_max_after_switch_deg"]) + 45.0, \
        figures
    with capsys.disabled():
        print(f"\nswitch figures: {figures}")
    _published_and_logged(run, capsys)
    contents = read_log(run["mcap"])
    assert len(contents.on(T.PLAN_INPUTS)) >= 2  # both plans recorded
    capsys.readouterr()
    assert replay_main([str(run["mcap"]), "--check"]) == 0  # the rest re-planned offline from its record
    out = capsys.readouterr().out
    assert "2 of 2 plans reproduced exactly" in out, out


def test_open_loop_flies_by_the_missions_holds_and_refuses_a_raw_rest_in_flight(ros_context, tmp_path: Path) -> None:
    """mavlink_closed_loop:=false built the mission with holds but flew it with the closed loop, whose
    pause and continue at a hover made ArduCopter hold twice: the raw paper mission reached L_f 91 s
    (+38 %) late. Now it is flown by its holds and speed items alone (+3.9 % measured). A replanned rest
    of a raw path is refused in flight without the loop (it was 38 s late), by name, and the mission
    flown stays."""
    sitl_or_skip()

    def new_url(probe: Probe) -> Any:  # the link the flight flies on cannot change under it
        params = AsyncParameterClient(probe.node, f"/{PLANNER_NODE}")
        assert params.wait_for_services(10.0)
        return probe.result(params.set_parameters([Parameter("mavlink_url", value="udpout:127.0.0.1:9")]),
                            10.0).results[0]

    run = _fly_through_the_node(ros_context, tmp_path, replace_at_s=30.0, duration_s=240.0,
                                params=("smoothing:=none", "mavlink_closed_loop:=false"), during=new_url)
    refused = run["during"]
    assert refused is not None and not refused.successful, run["output"]
    assert "the MAVLink link cannot change during a flight" in refused.reason, refused.reason
    assert run["replaced"], run["output"]
    final = [f for f in run["flight"] if f["status"] in ("finished", "failed")][-1]
    assert final["status"] == "finished", (final, run["output"])
    assert abs(float(final["arrival_error_pct"])) <= 6.0, final  # open loop, raw corners: +3.9 %
    assert final["switches"] == "0" and final["speed_commands"] == "0" and final["pauses"] == "0", final
    assert "refused: a replanned rest of the raw DP path (smoothing none) is flown in flight only with the " \
           "closed loop (mavlink_closed_loop: true)" in run["output"], run["output"]


def test_a_20_s_outage_through_the_node_is_flown_through_and_shown(ros_context, tmp_path: Path) -> None:
    """The node's link goes silent for 20 s of vehicle time 60 s after AUTO: the flight goes on
    (the vehicle flies its mission), /diagnostics says ``link lost since t`` (WARN) until the link is
    back, the closed loop resumes, and the flight arrives on time; the outage is in the MCAP log. A
    new UE layout during the outage is planned but its rest is refused by name, not written."""
    sitl_or_skip()
    run = _fly_through_the_node(ros_context, tmp_path, duration_s=240.0, outage=(60.0, 20.0), replace_in_outage=True)
    final = [f for f in run["flight"] if f["status"] in ("finished", "failed")][-1]
    assert final["status"] == "finished", (final, run["output"])
    assert final["link_gaps"] == "1" and float(final["link_gap_max_s"]) >= 19.0, final
    assert abs(float(final["arrival_error_pct"])) <= 2.0, final
    assert float(final["error_median_m"]) <= 10.0 and float(final["error_max_m"]) <= 30.0, final
    lost = [f for f in run["flight"] if "link lost since t = " in f["message"]]
    assert lost and all(f["status"] == "flying" for f in lost), run["flight"][-5:]
    assert "flight: link lost since t = " in run["output"] and "flight: link back at t = " in run["output"]
    # A layout change during the outage: its rest is not written (nothing half-written), by name.
    assert run["replaced"] and "a rest is not written during a telemetry outage" in run["output"], run["output"]
    assert final["switches"] == "0", final
    recorded = [s for m in read_log(run["mcap"]).on(T.DIAGNOSTICS) for s in deserialize_message(m.data, DiagnosticArray).status
                if s.name == FLIGHT_DIAGNOSTIC and "link lost since t = " in s.message]
    assert recorded, "the outage is not in the MCAP log"
    print("node outage flight:", {k: final[k] for k in final if "error" in k or "arrival" in k or "link" in k},
          file=sys.__stderr__)


def test_a_pilot_override_through_the_node_then_start_mission_resumes_on_time(ros_context, tmp_path: Path) -> None:
    """A pilot's ground station switches the vehicle to LOITER 60 s into the node's flight: the
    flight ends ``overridden`` and the node commands nothing. ``~/start_mission`` then resumes:
    with a margin that leaves no time before T it is refused by name and nothing is commanded;
    with the default margin the rest, replanned from where the vehicle hovers, arrives within 2 % of T."""
    sitl_or_skip()
    from test_mavlink_sitl_outage import COPTER_LOITER, centre_sticks, serial1, set_mode_from

    state: dict[str, Any] = {"stage": "flying"}

    def each(probe: Probe, sitl_url: str, flight: list, progress: list) -> dict:
        if state["stage"] == "flying" and progress and progress[-1].data[0] >= 60.0:
            centre_sticks(serial1(sitl_url))
            set_mode_from(serial1(sitl_url), COPTER_LOITER)
            state["stage"] = "overridden"
        elif state["stage"] == "overridden" and flight and flight[-1]["status"] == "overridden":
            params = AsyncParameterClient(probe.node, f"/{PLANNER_NODE}")
            assert params.wait_for_services(10.0)
            start = probe.node.create_client(Trigger, f"/{PLANNER_NODE}/start_mission")
            set_margin = [Parameter("mavlink_resume_margin", value=600.0)]
            assert probe.result(params.set_parameters(set_margin), 10.0).results[0].successful
            state["refused"] = probe.result(start.call_async(Trigger.Request()), 60.0)
            set_margin = [Parameter("mavlink_resume_margin", value=10.0)]
            assert probe.result(params.set_parameters(set_margin), 10.0).results[0].successful
            state["resumed"] = probe.result(start.call_async(Trigger.Request()), 120.0)
            state["stage"] = "resumed"
        return state

    run = _fly_through_the_node(ros_context, tmp_path, duration_s=240.0, sitl_params={"RC_OVERRIDE_TIME": -1},
                                each=each)
    refused, resumed = state.get("refused"), state.get("resumed")
    assert refused is not None and not refused.success, (state, run["output"])
    assert "RESUME_REFUSED" in refused.message and "resume refused" in refused.message, refused.message
    assert resumed is not None and resumed.success and "resumed" in resumed.message, (resumed, run["output"])
    assert any(f["status"] == "overridden" for f in run["flight"])
    final = [f for f in run["flight"] if f["status"] in ("finished", "failed")][-1]
    assert final["status"] == "finished", (final, run["output"])
    assert abs(float(final["arrival_error_pct"])) <= 2.0, final
    assert float(final["error_median_m"]) <= 10.0 and float(final["error_max_m"]) <= 30.0, final
    print("node resumed flight:", {k: final[k] for k in final if "error" in k or "arrival" in k or "resumed" in k},
          file=sys.__stderr__)
