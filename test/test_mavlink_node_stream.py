"""A stream of moving UEs through the node on ArduCopter SITL (issue 19 item 2): random-waypoint UEs at
1.5 m/s published as ``ue_state`` once a second of mission time for the whole flight (T = 320 s). The
flight arrives within 2 % of T and never stops where the plan flies, the rests written are counted and
bounded by the replanning policy (one per ``replan_min_interval`` at most), and the flight as flown is
scored on the true motion (the recorded stream) beside planning once and the ideal switch
(``uav-cell-reproduce score-flight``). Skipped where the SITL is absent (sitl_support.py)."""
from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from nav_msgs.msg import Path as PathMsg
from sensor_msgs.msg import PointCloud2

from ros_helpers import Probe
from sitl_support import sitl_or_skip
from test_mavlink_node_flight import _fly_through_the_node
from uav_cell_planner.core import DEFAULT_MISSION
from uav_cell_planner.core.ue_motion import random_waypoint_network
from uav_cell_planner.ros.flight_log.flown import score_log
from uav_cell_planner.ros.interfaces import LATCHED_QOS, UE_STATE_TOPIC
from uav_cell_planner.ros.ue_state import ue_state_cloud

pytestmark = pytest.mark.sitl

DURATION_S = 320.0
INTERVAL_S = 10.0  # replan_min_interval's default


def test_a_stream_of_moving_ues_is_followed_within_the_policy_and_scored(ros_context, tmp_path: Path) -> None:
    sitl_or_skip()
    truth = random_waypoint_network(1, 4, 100, DEFAULT_MISSION.area, 1.5)  # its t = 0 is the layout published
    stream: dict[str, Any] = {"next": 1, "start_ns": None, "sent": 0}

    def each(probe: Probe, sitl_url: str, flight: list, progress: list) -> dict:
        if "pub" not in stream:
            stream["pub"] = probe.node.create_publisher(PointCloud2, UE_STATE_TOPIC, LATCHED_QOS)
            stream["paths"] = probe.collect(PathMsg, "planned_path", LATCHED_QOS)
        if stream["start_ns"] is None and stream["paths"]:
            stamp = stream["paths"][-1].poses[0].header.stamp
            stream["start_ns"] = stamp.sec * 1_000_000_000 + stamp.nanosec  # the mission start
        if stream["start_ns"] is None or not progress:
            return stream
        t = progress[-1].data[0]
        while stream["next"] <= min(t, DURATION_S):  # once a second of mission time
            k = stream["next"]
            xy, v = truth.state_at(float(k))
            stream["pub"].publish(ue_state_cloud(xy, v, "map", stream["start_ns"] + k * 1_000_000_000))
            stream["next"], stream["sent"] = k + 1, stream["sent"] + 1
        return stream

    # At 5x, as the short node flight: every item a rest writes restarts ArduCopter's leg, and at 10x a
    # 35-item rest spans 1.5 s of vehicle time (two CI flights at 10x stalled at 0.3-0.5 m/s leaving a hover).
    run = _fly_through_the_node(ros_context, tmp_path, duration_s=DURATION_S, each=each, speedup=5)
    final = [f for f in run["flight"] if f["status"] in ("finished", "failed")][-1]
    assert final["status"] == "finished", (final, run["output"][-3000:])
    assert stream["sent"] >= 300, stream["sent"]
    told = [line for line in run["output"].splitlines() if "flight:" in line or "in flight" in line]
    assert abs(float(final["arrival_error_pct"])) <= 2.0, (final, "\n".join(told))
    rests = re.findall(r"in flight: the rest from step (\d+)", run["output"])
    swaps = int(final["switches"])
    flown_s = DURATION_S - 1.0
    assert 1 <= swaps <= len(rests) <= flown_s / INTERVAL_S + 1, (swaps, len(rests))
    # No stop where the plan flies (>= 3 m/s for the 3 s before: not the second it leaves a hover, which the
    # vehicle follows from rest a moment later); planned_pose and flight_progress are published together.
    n = min(len(run["planned"]), len(run["progress"]))
    t = np.array([m.data[0] for m in run["progress"][:n]])
    ground = np.array([m.data[8] for m in run["progress"][:n]])
    planned = np.array([(p.pose.position.x, p.pose.position.y) for p in run["planned"][:n]])
    keep = np.concatenate([[True], np.diff(t) > 0.05])
    t, ground, planned = t[keep], ground[keep], planned[keep]
    plan_speed = np.concatenate([[0.0], np.hypot(*np.diff(planned, axis=0).T) / np.diff(t)])
    flies = np.array([bool((plan_speed[(t >= tk - 3.0) & (t <= tk)] >= 3.0).all()) for tk in t]) & (t <= DURATION_S)
    assert flies.any() and float(ground[flies].min()) >= 1.0, (float(ground[flies].min()),
                                                               float(t[flies][np.argmin(ground[flies])]))
    score = score_log(run["mcap"], every_s=INTERVAL_S)
    rows = {name: (r.capacity, r.outage, r.objective_value) for name, r in score.rows.items()}
    per_minute = 60.0 * len(rests) / DURATION_S
    print("stream flight:", {k: final[k] for k in final if "error" in k or "arrival" in k},
          f"rests planned {len(rests)}, swapped {swaps} ({per_minute:.1f} a minute), clouds {stream['sent']}",
          "scored (capacity, outage, J):", rows, file=sys.__stderr__)
    assert {"flown", "once", "ideal"} <= set(rows), rows
    assert all(np.isfinite(v).all() for v in rows.values()), rows
