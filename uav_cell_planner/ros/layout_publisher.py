"""The ``layout_publisher`` node: a network layout on ``mbs_layout`` and ``ue_layout``, latched.

The layout is a seeded random one (``-p seed:=1 -p mbs:=4 -p ues:=100``, uniform in ``area``)
or the layout of a scenario file (``-p scenario:=path.yaml``). Both PoseArrays are in ``frame_id``
(``map``), z = the antenna/UE height. Changing a parameter at run time publishes the new layout.
The node keeps spinning: a transient-local publisher serves late joiners only while it lives.

A scenario file with UE velocities (``ues.velocities``), or a random layout with ``ue_speed`` > 0
(every UE at that speed in a direction of :func:`~uav_cell_planner.core.layout.random_ue_velocities`
of the seed), is published on ``ue_state`` instead of
``ue_layout``: a ``sensor_msgs/PointCloud2`` with FLOAT64 fields x, y, vx, vy (:mod:`.ue_state`),
``header.stamp`` 0 = the positions hold at the mission start, as in the file. The node has one UE
publisher at a time: switching between a static and a moving layout destroys the other one, so
that a late joiner never gets both an old PoseArray and a newer cloud (or the reverse).

``ue_motion:=random_waypoint`` streams instead: the UEs of the random layout (or of the scenario file)
move by the random-waypoint model (:mod:`uav_cell_planner.core.ue_motion`, ``ue_speed`` > 0, ``ue_pause``,
destinations from the seed), and a cloud of their positions and velocities at mission time
``t_i = i / stream_rate`` goes on ``ue_state`` stamped ``stream_start_time + t_i`` (0: the time the stream
starts) until ``stream_duration`` (:mod:`.ue_state_stream`); the MBSs once, on ``mbs_layout``.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Any, Mapping

from rclpy.node import Node
from rclpy.serialization import serialize_message
from geometry_msgs.msg import PoseArray
from sensor_msgs.msg import PointCloud2

from ..core import DEFAULT_MISSION, Layout, ScenarioError, random_layout
from ..core.layout import random_ue_velocities
from ..core.ue_motion import RandomWaypointUes
from ..scenario_file import load_scenario
from .conversions import xy_to_pose_array
from .interfaces import LATCHED_QOS, LAYOUT_PUBLISHER_NODE, MBS_LAYOUT_TOPIC, UE_LAYOUT_TOPIC, UE_STATE_TOPIC
from .ue_state import ue_state_cloud
from .ue_state_stream import StreamTiming, UeStateStream
from .parameters import MISSION_PARAMS, ParameterSet, ParamSpec
from .runner import run_node

_AREA = next(s for s in MISSION_PARAMS if s.name == "area")

#: Parameters of the layout publisher.
LAYOUT_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("seed", 1, "seed of the random layout (numpy default_rng), unit none (0 to 2^32 - 1)", "integer",
              unit="none", minimum=0, maximum=2**32 - 1),
    ParamSpec("mbs", 4, "number of macro base stations of the random layout, count (1 to 10000)", "integer",
              unit="count", minimum=1, maximum=10_000),
    ParamSpec("ues", 100, "number of user equipments of the random layout, count (1 to 1000000)", "integer",
              unit="count", minimum=1, maximum=1_000_000),
    ParamSpec("area", _AREA.default, "area of the random layout [x_min, y_min, x_max, y_max], m, map frame",
              "double_array", unit="m"),
    ParamSpec("ue_speed", 0.0, "speed of every UE of the random layout, each in a random direction, m/s (>= 0); "
              "above 0 the UEs go on ue_state with their velocities, 0: static UEs on ue_layout", "double",
              unit="m/s", minimum=0.0),
    ParamSpec("scenario", "", "scenario file (YAML/JSON) whose layout to publish instead of a random one; "
              "empty: random", "string"),
    ParamSpec("frame_id", "map", "frame_id of the published PoseArrays", "string"),
    ParamSpec("ue_motion", "constant", "how the UEs move: constant (ue_speed 0: static on ue_layout, above 0: "
              "constant velocity on ue_state, one cloud) or random_waypoint (a stream of ue_state clouds)", "string",
              choices=("constant", "random_waypoint")),
    ParamSpec("ue_pause", 0.0, "random_waypoint: pause of a UE at each destination, s (>= 0)", "double", unit="s",
              minimum=0.0),
    ParamSpec("stream_rate", 1.0, "random_waypoint: ue_state clouds per second of mission time, Hz (> 0, <= 100)",
              "double", unit="Hz", minimum=0.0, exclusive_minimum=True, maximum=100.0),
    ParamSpec("stream_duration", DEFAULT_MISSION.duration, "random_waypoint: the last mission time streamed, s (> 0)",
              "double", unit="s", minimum=0.0, exclusive_minimum=True, maximum=1.0e7),
    ParamSpec("stream_start_time", 0.0, "random_waypoint: ROS time of mission time 0, s since the clock's epoch "
              "(>= 0; the planner's mission_start_time); 0 = when the stream starts", "double", unit="s",
              minimum=0.0),
)


@dataclass(frozen=True, eq=False)
class LayoutSource:
    """The layout to publish, with the heights used as z, m."""

    layout: Layout
    mbs_height: float
    ue_height: float
    frame_id: str
    description: str
    #: ``ue_motion:=random_waypoint``: the UEs' motion and the stream's timing (else None).
    motion: RandomWaypointUes | None = None
    timing: StreamTiming | None = None


def layout_source(values: Mapping[str, Any]) -> LayoutSource:
    """The layout that parameter ``values`` name.

    :raises ScenarioError: unreadable or invalid scenario file, bad area or counts.
    """
    full = {s.name: s.default for s in LAYOUT_PARAMS} | dict(values)
    if not str(full["frame_id"]).strip():
        raise ScenarioError("parameter frame_id must not be empty")
    if full["ue_motion"] == "random_waypoint":
        return _random_waypoint_source(full)
    if full["scenario"]:
        scenario = load_scenario(full["scenario"])
        m = scenario.mission
        return LayoutSource(scenario.layout, m.mbs_height, m.ue_height, full["frame_id"],
                            f"scenario {full['scenario']}")
    return _random_source(full)


def _random_source(full: Mapping[str, Any]) -> LayoutSource:
    """The seeded random layout of the parameters (``ue_speed`` > 0: with constant velocities)."""
    x_min, y_min, x_max, y_max = full["area"]
    if not (x_max > x_min and y_max > y_min):
        raise ScenarioError(f"parameter area must be [x_min, y_min, x_max, y_max] with x_max > x_min and "
                            f"y_max > y_min, got {full['area']}")
    layout = random_layout(full["seed"], full["mbs"], full["ues"], tuple(full["area"]))
    speed = float(full["ue_speed"])
    if speed > 0.0:  # random_ue_velocities' own stream: the positions stay those of the seed
        layout = Layout(mbs_xy=layout.mbs_xy, ue_xy=layout.ue_xy,
                        ue_velocity=random_ue_velocities(full["seed"], full["ues"], speed))
    return LayoutSource(layout, DEFAULT_MISSION.mbs_height, DEFAULT_MISSION.ue_height, full["frame_id"],
                        f"random layout seed {full['seed']}" + (f", UEs at {speed:g} m/s" if speed > 0.0 else ""))


def _random_waypoint_source(full: Mapping[str, Any]) -> LayoutSource:
    """``ue_motion:=random_waypoint``: random-waypoint UEs from the random layout or the scenario file's."""
    speed = float(full["ue_speed"])
    if speed <= 0.0:
        raise ScenarioError(f"parameter ue_speed must be > 0 m/s with ue_motion random_waypoint, got {speed!r}")
    if full["scenario"]:
        scenario = load_scenario(full["scenario"])
        start, area = scenario.layout, scenario.mission.area
        heights, what = (scenario.mission.mbs_height, scenario.mission.ue_height), f"scenario {full['scenario']}"
    else:
        start = _random_source(full).layout
        x_min, y_min, x_max, y_max = (float(v) for v in full["area"])
        area = (x_min, y_min, x_max, y_max)
        heights, what = (DEFAULT_MISSION.mbs_height, DEFAULT_MISSION.ue_height), f"random layout seed {full['seed']}"
    motion = RandomWaypointUes(mbs_xy=start.mbs_xy, start_xy=start.ue_xy, area=area, speed_mps=speed,
                               pause_s=float(full["ue_pause"]), seed=int(full["seed"]))
    start_time = float(full["stream_start_time"])
    timing = StreamTiming(rate_hz=float(full["stream_rate"]), duration_s=float(full["stream_duration"]),
                          start_ns=None if start_time == 0.0 else int(round(start_time * 1e9)))
    return LayoutSource(motion.layout_at(0.0), *heights, full["frame_id"],
                        f"{what}, random-waypoint UEs at {speed:g} m/s (pause {motion.pause_s:g} s, seed "
                        f"{motion.seed}) streamed at {timing.rate_hz:g} Hz for {timing.duration_s:g} s",
                        motion=motion, timing=timing)


class LayoutPublisher(Node):
    """Publishes :func:`layout_source` of its parameters on the two layout topics, latched."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(LAYOUT_PUBLISHER_NODE, **node_kwargs)
        self._mbs_pub = self.create_publisher(PoseArray, MBS_LAYOUT_TOPIC, LATCHED_QOS)
        self._ue_pub = self.create_publisher(PoseArray, UE_LAYOUT_TOPIC, LATCHED_QOS)  # or PointCloud2 on ue_state
        self._stream: UeStateStream | None = None
        self._stream_timer: Any = None
        self._frame_id = "map"  # of the stream's clouds
        self.params = ParameterSet(self, LAYOUT_PARAMS, layout_source, lambda source, _changed: self.publish(source))
        self.publish(self.params.settings)

    def _stop_stream(self) -> None:
        if self._stream_timer is not None:
            self.destroy_timer(self._stream_timer)
        self._stream, self._stream_timer = None, None

    def publish(self, source: LayoutSource) -> None:
        """Publish ``source`` on both topics with one stamp, back to back (one burst for the planner);
        UEs with velocities on ``ue_state`` (stamp 0: at the mission start), else on ``ue_layout``;
        a random-waypoint source starts its stream (a running one is replaced)."""
        self._stop_stream()
        stamp_ns = self.get_clock().now().nanoseconds
        lay = source.layout
        velocity = lay.ue_velocity
        moving = velocity is not None
        if source.motion is not None and source.timing is not None:
            self._use_ue_publisher(PointCloud2, UE_STATE_TOPIC)
            self._mbs_pub.publish(xy_to_pose_array(lay.mbs_xy, source.mbs_height, source.frame_id, stamp_ns))
            self._stream = UeStateStream(source.motion, source.timing, stamp_ns)
            self.get_logger().info(f"streaming {source.description}: {lay.mbs_xy.shape[0]} MBSs on "
                                   f"{MBS_LAYOUT_TOPIC}, {lay.ue_xy.shape[0]} UEs on {UE_STATE_TOPIC}, mission start "
                                   f"{self._stream.start_ns / 1e9:.3f} s of ROS time (frame {source.frame_id!r})")
            self._frame_id = source.frame_id
            self._stream_timer = self.create_timer(min(0.1, 0.25 / source.timing.rate_hz), self._tick)
            self._tick()
            return
        # Serialized first, so that the two messages leave within microseconds of each other.
        mbs = serialize_message(xy_to_pose_array(lay.mbs_xy, source.mbs_height, source.frame_id, stamp_ns))
        if velocity is not None:
            ues = serialize_message(ue_state_cloud(lay.ue_xy, velocity, source.frame_id, 0))
        else:
            ues = serialize_message(xy_to_pose_array(lay.ue_xy, source.ue_height, source.frame_id, stamp_ns))
        msg_type, topic = (PointCloud2, UE_STATE_TOPIC) if moving else (PoseArray, UE_LAYOUT_TOPIC)
        self._use_ue_publisher(msg_type, topic)
        self._mbs_pub.publish(mbs)
        self._ue_pub.publish(ues)
        self.get_logger().info(f"published {source.description}: {lay.mbs_xy.shape[0]} MBSs on {MBS_LAYOUT_TOPIC}, "
                               f"{lay.ue_xy.shape[0]} UEs on {topic} (frame {source.frame_id!r})")


    def _use_ue_publisher(self, msg_type: Any, topic: str) -> None:
        """One UE publisher at a time (its latched sample goes with it)."""
        if self._ue_pub.msg_type is not msg_type:
            self.destroy_publisher(self._ue_pub)
            self._ue_pub = self.create_publisher(msg_type, topic, LATCHED_QOS)

    def _tick(self) -> None:
        """Send the stream's newest due cloud; stop the timer after the last."""
        stream = self._stream
        if stream is None:
            return
        due = stream.due(self.get_clock().now().nanoseconds)
        if due is not None:
            index, xy, velocity, stamp_ns = due
            self._ue_pub.publish(ue_state_cloud(xy, velocity, self._frame_id, stamp_ns))
            self.get_logger().debug(f"ue_state cloud {index} (t = {(stamp_ns - stream.start_ns) / 1e9:g} s)")
        if stream.done:
            self.get_logger().info(f"stream ended: {stream.last + 1} clouds on {UE_STATE_TOPIC} (the last stays latched)")
            self._stop_stream()


def main(args: list[str] | None = None) -> int:
    """Entry point of ``layout_publisher``: publish, then spin until SIGINT/SIGTERM (exit 0)."""
    return run_node(LayoutPublisher, "layout_publisher", args)


if __name__ == "__main__":
    sys.exit(main())
