"""Bad ROS inputs, fuzzed (issue 10, the ROS part of the bounded fuzz suite).

The running ``planner`` (a subprocess, real DDS) gets seeded random bad inputs: layouts with NaN,
inf, huge or out-of-area positions, empty ones, another frame_id, undecodable bytes; parameter
sets of wrong types and out-of-range values (including values that would overflow the radio
model or make the DP, the path or its stamps too large to build); a burst of ``~/replan`` calls.
Each has a named outcome: a rejected layout gives a WARN on /diagnostics naming the reason and
the last good plan stays; a refused parameter names itself and nothing changes or replans; valid
but odd layouts (duplicate positions) are planned; every replan call is answered. Throughout: no
traceback, the node answers, SIGINT ends it with 0. ``UAV_FUZZ_SEED`` picks another seed.
"""
from __future__ import annotations

import math
import os
import random
import signal
import struct
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from std_srvs.srv import Trigger

from ros_helpers import NodeProcess, PlannerGraph, Probe, executable
from uav_cell_planner.core import DEFAULT_MISSION, random_layout
from uav_cell_planner.ros import conversions as conv
from uav_cell_planner.ros.interfaces import PLANNER_NODE

pytestmark = pytest.mark.timeout(180)

SEED = int(os.environ.get("UAV_FUZZ_SEED", "2026"))
START_S = 1000.5
TIMEOUT = 20.0
AREA = DEFAULT_MISSION.area
LAYOUTS = 40  # bad layouts sent
PARAMETER_SETS = 40  # bad parameter sets sent
REPLANS = 40  # ~/replan calls in one burst
BURST_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=REPLANS, reliability=ReliabilityPolicy.RELIABLE)
WRONG_FRAMES = ["odom", "", "MAP", "map ", "/map", "base_link", "карта"]


@pytest.fixture
def probe(ros_context):
    p = Probe(ros_context, "fuzz_probe")
    yield p
    p.close()


def _pose_array(xy: np.ndarray, frame_id: str = "map") -> bytes:
    return serialize_message(conv.xy_to_pose_array(np.asarray(xy, dtype=float).reshape(-1, 2), 2.0, frame_id, 0))


def bad_layout(rng: random.Random, good: np.ndarray) -> tuple[str, bytes, str]:
    """(kind, serialized PoseArray or bytes, fragment of the WARN that must name it)."""
    xy = good.copy()
    i = rng.randrange(len(xy))
    kind = rng.choice(["nan", "inf", "huge", "outside", "empty", "frame", "undecodable"])
    if kind in ("nan", "inf"):
        xy[i, rng.randrange(2)] = math.nan if kind == "nan" else rng.choice([math.inf, -math.inf])
        return kind, _pose_array(xy), f"pose {i} has a non-finite position"
    if kind in ("huge", "outside"):
        axis, low = rng.randrange(2), rng.random() < 0.5
        edge = AREA[axis] if low else AREA[axis + 2]
        beyond = rng.choice([1e300, 1e20, 1e6]) if kind == "huge" else rng.uniform(1.0, 500.0)
        xy[i, axis] = edge - beyond if low else edge + beyond
        return kind, _pose_array(xy), "outside the area"
    if kind == "empty":
        return kind, _pose_array(np.zeros((0, 2))), "empty PoseArray"
    if kind == "frame":
        frame = rng.choice(WRONG_FRAMES)
        return kind, _pose_array(xy, frame), "is not the planning frame"
    data = bytearray(_pose_array(xy))
    how = rng.choice(["cut", "count", "garbage", "header"])
    if how == "cut":
        data = data[:rng.randrange(1, len(data) - 1)]
    elif how == "count":  # a pose count larger than the message
        count_at = 4 + 8 + 4 + 4  # CDR header, stamp, frame_id length, "map\0"
        struct.pack_into("<I", data, count_at, rng.randrange(len(xy) + 1, 2**32))
    elif how == "garbage":
        data = bytearray(rng.randbytes(rng.randrange(0, 64)))
    else:
        data[0:2] = b"\x00\x00"  # big-endian CDR
    return f"undecodable ({how})", bytes(data), "PoseArray"  # every CdrError names what it read


def bad_parameter(rng: random.Random) -> tuple[str, Parameter, str]:
    """(kind, a parameter set the node must refuse, fragment of the reason)."""
    cases = [
        ("type", lambda: Parameter("duration", value=rng.choice(["abc", "", "160s"])), "duration"),
        ("type", lambda: Parameter("objective", value=rng.choice([3, 1.5, True])), "objective"),
        ("type", lambda: Parameter("smoothing", value=rng.choice([1.5, False, [1, 2]])), "smoothing"),
        ("type", lambda: Parameter("grid_step", value=rng.choice([True, "100", [100.0]])), "grid_step"),
        ("type", lambda: Parameter("output_period", value=rng.choice([[1.0, 2.0], "1", False])), "output_period"),
        ("type", lambda: Parameter("area", value=rng.choice(["x", 5.0, [0.0, 0.0, 1000.0]])), "area"),
        ("type", lambda: Parameter("start", value=rng.choice([[1.0], "0,0", 0.0])), "start"),
        ("type", lambda: Parameter("v_max", value=rng.choice(["fast", [17.7]])), "v_max"),
        ("type", lambda: Parameter("mission_start_time", value=rng.choice(["now", True])), "mission_start_time"),
        ("choice", lambda: Parameter("objective", value=rng.choice(["max", "PF", ""])), "objective"),
        ("choice", lambda: Parameter("smoothing", value=rng.choice(["spline", "BEZIER"])), "smoothing"),
        ("range", lambda: Parameter("duration", value=rng.choice([-1.0, 0.0, math.nan, math.inf, -math.inf])),
         "duration"),
        ("range", lambda: Parameter("delta", value=rng.choice([0.0, -8.0, math.nan])), "delta"),
        ("range", lambda: Parameter("v_max", value=rng.choice([-1.0, -math.inf, math.nan])), "v_max"),
        ("range", lambda: Parameter("grid_step", value=rng.choice([0.0, -100.0, math.inf])), "grid_step"),
        ("range", lambda: Parameter("output_period", value=rng.choice([0.0, -1.0, math.nan])), "output_period"),
        ("range", lambda: Parameter("ue_height", value=rng.choice([0.0, 30.0, 1e300])), "ue_height"),
        ("range", lambda: Parameter("replan_margin", value=rng.choice([-1.0, 61.0, 1e9])), "replan_margin"),
        ("range", lambda: Parameter("mission_start_time", value=rng.choice([-1.0, math.nan])), "mission_start_time"),
        ("read-only", lambda: Parameter("coalesce_delay", value=0.5), "coalesce_delay"),
        ("read-only", lambda: Parameter("frame_id", value="odom"), "frame_id"),
        # values in range that the planner cannot work with: too large to plan, stamps past int32, overflow
        ("too large", lambda: Parameter("duration", value=rng.choice([1e7, 8e9, 1e300])), "duration"),
        ("too large", lambda: Parameter("output_period", value=rng.choice([1e-4, 1e-7, 5e-324])), "output_period"),
        ("too large", lambda: Parameter("area", value=[0.0, 0.0, rng.choice([1e6, 1e9, 1e300]), 1e6]), "area"),
        ("too large", lambda: Parameter("mission_start_time", value=rng.choice([2.2e9, 1e18, 1e300])),
         "mission_start_time"),
        ("overflow", lambda: Parameter("carrier_mhz", value=rng.choice([1e300, 1e-300])), "carrier_mhz"),
        ("overflow", lambda: Parameter("uav_power_dbm", value=rng.choice([1e300, -1e300, 5000.0])), "uav_power_dbm"),
        ("overflow", lambda: Parameter("mbs_power_dbm", value=rng.choice([1e300, -1e300, -5000.0])), "mbs_power_dbm"),
        ("overflow", lambda: Parameter("uav_height", value=rng.choice([1e300, 1e30])), "uav_height"),
        ("overflow", lambda: Parameter("mbs_height", value=rng.choice([1e300, 1e30])), "mbs_height"),
    ]
    kind, make, fragment = rng.choice(cases)
    return kind, make(), fragment


def odd_layouts(good_mbs: np.ndarray, good_ue: np.ndarray) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Valid but odd layouts (duplicates, edges, one UE): each must be planned."""
    x_min, y_min, x_max, y_max = AREA
    corner = np.array([[x_min, y_min], [x_max, y_max], [x_min, y_max], [x_max, y_min]])
    return [
        ("every UE at one point", good_mbs, np.repeat(good_ue[:1], len(good_ue), axis=0)),
        ("duplicate MBSs", np.repeat(good_mbs[:1], 3, axis=0), good_ue),
        ("UEs exactly at the MBSs", good_mbs, np.vstack([good_mbs, good_mbs])),
        ("one UE", good_mbs, good_ue[:1]),
        ("everything at the corners", corner, np.repeat(corner, 5, axis=0)),
    ]


def test_bad_ros_inputs_have_named_outcomes_and_never_a_traceback(probe, tmp_path):
    rng = random.Random(SEED)
    began = time.monotonic()
    graph = PlannerGraph(probe)
    layout = random_layout(SEED % 1000, 4, 60, AREA)
    graph.publish(layout)
    command = [executable("planner"), "--ros-args", "-p", f"mission_start_time:={START_S}",
               "-p", "coalesce_delay:=0.05"]
    with NodeProcess(command, tmp_path) as planner:
        graph.wait_paths(1)
        good = conv.path_xy(graph.paths[-1])
        seen = f"seed {SEED}"

        # --- bad layouts: logged and a WARN on /diagnostics naming the reason, the plan kept, nothing replanned
        rejected = "layout rejected, keeping the last good one: "

        def rejections() -> list[str]:
            return [line.split(rejected, 1)[1] for line in planner.output().splitlines() if rejected in line]
        for n in range(LAYOUTS):
            topic_pub = rng.choice([graph.ue_pub, graph.mbs_pub])
            kind, data, fragment = bad_layout(rng, layout.ue_xy if topic_pub is graph.ue_pub else layout.mbs_xy)
            since, logged = len(graph.diagnostics), len(rejections())
            topic_pub.publish(data)
            assert probe.spin_until(lambda: len(rejections()) > logged, TIMEOUT), (seen, n, kind, "not rejected")
            reason = rejections()[logged]
            assert reason.startswith(topic_pub.topic_name.lstrip("/") + ":") and fragment in reason, \
                (seen, n, kind, reason)
            graph.wait_status(since, DiagnosticStatus.WARN, reason)  # this very reason, as a WARN: a plan is held
        probe.spin_for(0.2)
        assert len(graph.paths) == 1 and np.array_equal(conv.path_xy(graph.paths[-1]), good), seen

        # --- bad parameter sets: refused naming the parameter, nothing changed, no replan
        client = AsyncParameterClient(probe.node, PLANNER_NODE)
        assert client.wait_for_services(TIMEOUT)
        names = ["duration", "delta", "v_max", "grid_step", "output_period", "area", "start", "objective",
                 "smoothing", "mission_start_time", "carrier_mhz", "uav_power_dbm", "mbs_power_dbm",
                 "uav_height", "mbs_height", "ue_height", "replan_margin", "coalesce_delay", "frame_id"]
        before = probe.result(client.get_parameters(names), TIMEOUT).values
        for n in range(PARAMETER_SETS):
            kind, param, fragment = bad_parameter(rng)
            answer = probe.result(client.set_parameters([param]), TIMEOUT).results[0]
            assert not answer.successful, (seen, n, kind, param.name, param.value)
            assert fragment in answer.reason, (seen, n, kind, param.name, param.value, answer.reason)
            assert planner.alive, (seen, n, kind, param.name, param.value, planner.output()[-2000:])
        after = probe.result(client.get_parameters(names), TIMEOUT).values
        assert list(after) == list(before), f"{seen}: a refused parameter set changed a value"
        probe.spin_for(0.2)
        assert len(graph.paths) == 1, f"{seen}: a refused parameter replanned"

        # --- odd but valid layouts are planned (finite J, inside the area); then the good one again
        for kind, mbs, ue in odd_layouts(layout.mbs_xy, layout.ue_xy):
            count, since = len(graph.paths), len(graph.diagnostics)
            graph.mbs_pub.publish(_pose_array(mbs))
            graph.ue_pub.publish(_pose_array(ue))
            status = graph.wait_status(since, DiagnosticStatus.OK, f"plan {count + 1}")
            assert math.isfinite(float(conv.diagnostic_values(status)["J"])), (kind, status.message)
            graph.wait_paths(count + 1)
            xy = conv.path_xy(graph.paths[-1])
            assert np.isfinite(xy).all() and (xy >= np.array(AREA[:2]) - 1e-6).all() \
                and (xy <= np.array(AREA[2:]) + 1e-6).all(), kind
        count = len(graph.paths)
        graph.publish(layout)
        graph.wait_paths(count + 1)
        assert np.array_equal(conv.path_xy(graph.paths[-1]), good), f"{seen}: the good layout planned differently"

        # --- a burst of ~/replan calls: every one answered with its own plan, the last one latched
        # (the client keeps every answer: the default service QoS keeps the last 10, dropping a burst's others)
        replan = probe.node.create_client(Trigger, f"/{PLANNER_NODE}/replan", qos_profile=BURST_QOS)
        assert replan.wait_for_service(TIMEOUT)
        last = int(conv.diagnostic_values(graph.planner_statuses()[-1])["plans"])
        futures = [replan.call_async(Trigger.Request()) for _ in range(REPLANS)]
        assert probe.spin_until(lambda: all(f.done() for f in futures), 2 * TIMEOUT), \
            f"{sum(not f.done() for f in futures)} of {REPLANS} replan calls unanswered"
        answers = [f.result() for f in futures]
        assert all(a.success for a in answers), [a.message for a in answers if not a.success][:3]
        numbers = sorted(int(a.message.split(":")[0].removeprefix("plan ")) for a in answers)
        assert numbers[0] > last and numbers == list(range(numbers[0], numbers[0] + REPLANS)), numbers
        graph.wait_status(0, DiagnosticStatus.OK, f"plan {numbers[-1]}:")
        assert np.array_equal(conv.path_xy(graph.paths[-1]), good)

        # --- still answering, and no traceback anywhere
        assert probe.result(client.get_parameters(["duration"]), TIMEOUT).values[0].double_value == 240.0
        assert planner.stop(signal.SIGINT) == 0
        output = planner.output()
        assert "Traceback" not in output, output[-3000:]
    assert time.monotonic() - began < 60.0, f"the fuzz took {time.monotonic() - began:.1f} s"
