"""score-flight on a log the planner node itself recorded: the whole chain, with no autopilot simulator.

``layout_publisher`` streams random-waypoint UEs on ``ue_state`` (1 Hz, stamped on the mission clock the
planner is given, ``mission_start_time`` = ``stream_start_time``); the ``planner`` executable plans on every
cloud, uploads to a MAVLink vehicle (the tests' ArduCopter-style responder) and records its MCAP log; the
vehicle reports, in GLOBAL_POSITION_INT, the position of the latest ``planned_path`` at the current mission
time (this test moves it, 20 times a second), which the node publishes and logs as ``/vehicle_pose``. No flight
is started (the responder refuses GUIDED), so the log has no ``/flight_progress``: the mission clock is the
pose stamps - mission start. Real processes, real DDS, real MAVLink telemetry, the node's real recorder.
"""
from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
from nav_msgs.msg import Path

from mavlink_peers import ready_copter
from ros_helpers import NodeProcess, Probe, executable
from uav_cell_planner.core import DEFAULT_MISSION
from uav_cell_planner.core.ue_motion import RandomWaypointUes, random_waypoint_network
from uav_cell_planner.log import read_log
from uav_cell_planner.mavlink.geodesy import DEFAULT_ORIGIN, map_to_geodetic
from uav_cell_planner.ros import conversions as conv
from uav_cell_planner.ros.flight_log.flown import flight_inputs
from uav_cell_planner.ros.interfaces import LATCHED_QOS, PLANNED_PATH_TOPIC
from uav_cell_planner.study.flight_score import sampled, step_times

T_S = 56.0  # N = 7 steps: 4 diagonal moves and 3 to spare (room to replan)
AREA = "[0.0, 0.0, 400.0, 400.0]"


def test_a_node_log_of_a_streamed_network_is_scored(ros_context, tmp_path):
    start_s = time.time() + 8.0  # mission time 0, ROS time (start-up and the first plans before it)
    mcap = tmp_path / "run.mcap"
    peer = ready_copter()
    probe = Probe(ros_context, "score_probe")
    paths = probe.collect(Path, PLANNED_PATH_TOPIC, LATCHED_QOS)
    commanded: list[tuple[float, float, float]] = []  # (mission time s, x m, y m) the vehicle reported
    planner_args = ["-p", f"mcap_path:={mcap}", "-p", f"mavlink_url:={peer.url}", "-p", f"duration:={T_S}",
                    "-p", f"area:={AREA}", "-p", "start:=[0.0, 0.0]", "-p", "goal:=[400.0, 400.0]",
                    "-p", f"mission_start_time:={start_s!r}"]
    stream_args = ["-p", "ue_motion:=random_waypoint", "-p", "seed:=5", "-p", "mbs:=3", "-p", "ues:=30",
                   "-p", f"area:={AREA}", "-p", "ue_speed:=1.5", "-p", "ue_pause:=3.0", "-p", "stream_rate:=1.0",
                   "-p", f"stream_duration:={T_S}", "-p", f"stream_start_time:={start_s!r}"]
    try:
        with NodeProcess([executable("planner"), "--ros-args", *planner_args], tmp_path) as planner, \
                NodeProcess([executable("layout_publisher"), "--ros-args", *stream_args], tmp_path) as publisher:
            assert probe.spin_until(lambda: paths, 40.0), planner.output() + publisher.output()
            while time.time() < start_s + T_S + 2.0:
                probe.spin_for(0.05)
                path = paths[-1]
                times = (conv.path_stamps_ns(path) - int(round(start_s * 1e9))) / 1e9
                xy = conv.path_xy(path)
                t = time.time() - start_s
                x, y = np.interp(t, times, xy[:, 0]), np.interp(t, times, xy[:, 1])
                lat, lon, _ = map_to_geodetic(np.array([[x, y]]), DEFAULT_ORIGIN)
                peer.position = (int(round(lat[0] * 1e7)), int(round(lon[0] * 1e7)), 30_000)
                commanded.append((t, x, y))
            assert planner.stop() == 0, planner.output()
            assert "stream ended: 57 clouds" in publisher.output(), publisher.output()
    finally:
        probe.close()
        peer.close()

    inputs = flight_inputs(read_log(mcap))
    mission = inputs.mission
    assert (mission.duration, mission.area) == (T_S, (0.0, 0.0, 400.0, 400.0))
    assert any("fewer than two /flight_progress" in n for n in inputs.notes)
    # the logged track is where the vehicle was at each step time (lag: telemetry at 10 Hz, poses at 5 Hz)
    times = step_times(mission)
    c = np.array(commanded)
    expected = np.column_stack([np.interp(times, c[:, 0], c[:, 1]), np.interp(times, c[:, 0], c[:, 2])])
    flown = sampled(inputs.track_times_s, inputs.track_xy, times, "vehicle_pose", 2.0).xy_m
    assert np.abs(flown - expected).max() < 10.0, np.abs(flown - expected).max()
    # the stream the node received is the random-waypoint model at each cloud's mission time, bit for bit
    stream = inputs.stream
    assert stream is not None and stream.times_s[-1] == T_S and stream.times_s.size >= 50
    net = random_waypoint_network(5, 3, 30, (0.0, 0.0, 400.0, 400.0), 1.5, 3.0)
    assert isinstance(net, RandomWaypointUes)
    for t, xy in zip(stream.times_s, stream.ue_xy):
        np.testing.assert_array_equal(xy, net.ue_positions_at(float(t)))
    np.testing.assert_array_equal(stream.mbs_xy, net.mbs_xy)

    out = subprocess.run([sys.executable, "-m", "uav_cell_planner.cli.reproduce", "score-flight", str(mcap),
                          "--json", "--every", "8"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    rows = json.loads(out.stdout)["rows"]
    assert set(rows) == {"flown", "planned", "once", "every", "ideal"}
    assert rows["ideal"]["replans"] + rows["ideal"]["refused"] <= mission.n_steps - 1
    assert rows["every"]["replans"] >= 1 and rows["ideal"]["replans"] >= 1  # rests were flown: not a vacuous table
    assert all(0.0 < r["capacity"] and 0.0 <= r["outage"] <= 1.0 for r in rows.values())
    assert DEFAULT_MISSION.delta == mission.delta
