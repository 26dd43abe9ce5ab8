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
from ..scenario_file import load_scenario
from .conversions import xy_to_pose_array
from .interfaces import LATCHED_QOS, LAYOUT_PUBLISHER_NODE, MBS_LAYOUT_TOPIC, UE_LAYOUT_TOPIC, UE_STATE_TOPIC
from .ue_state import ue_state_cloud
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
)


@dataclass(frozen=True, eq=False)
class LayoutSource:
    """The layout to publish, with the heights used as z, m."""

    layout: Layout
    mbs_height: float
    ue_height: float
    frame_id: str
    description: str


def layout_source(values: Mapping[str, Any]) -> LayoutSource:
    """The layout that parameter ``values`` name.

    :raises ScenarioError: unreadable or invalid scenario file, bad area or counts.
    """
    full = {s.name: s.default for s in LAYOUT_PARAMS} | dict(values)
    if not str(full["frame_id"]).strip():
        raise ScenarioError("parameter frame_id must not be empty")
    if full["scenario"]:
        scenario = load_scenario(full["scenario"])
        m = scenario.mission
        return LayoutSource(scenario.layout, m.mbs_height, m.ue_height, full["frame_id"],
                            f"scenario {full['scenario']}")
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


class LayoutPublisher(Node):
    """Publishes :func:`layout_source` of its parameters on the two layout topics, latched."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(LAYOUT_PUBLISHER_NODE, **node_kwargs)
        self._mbs_pub = self.create_publisher(PoseArray, MBS_LAYOUT_TOPIC, LATCHED_QOS)
        self._ue_pub = self.create_publisher(PoseArray, UE_LAYOUT_TOPIC, LATCHED_QOS)  # or PointCloud2 on ue_state
        self.params = ParameterSet(self, LAYOUT_PARAMS, layout_source, lambda source, _changed: self.publish(source))
        self.publish(self.params.settings)

    def publish(self, source: LayoutSource) -> None:
        """Publish ``source`` on both topics with one stamp, back to back (one burst for the planner);
        UEs with velocities on ``ue_state`` (stamp 0: at the mission start), else on ``ue_layout``."""
        stamp_ns = self.get_clock().now().nanoseconds
        lay = source.layout
        velocity = lay.ue_velocity
        moving = velocity is not None
        # Serialized first, so that the two messages leave within microseconds of each other.
        mbs = serialize_message(xy_to_pose_array(lay.mbs_xy, source.mbs_height, source.frame_id, stamp_ns))
        if velocity is not None:
            ues = serialize_message(ue_state_cloud(lay.ue_xy, velocity, source.frame_id, 0))
        else:
            ues = serialize_message(xy_to_pose_array(lay.ue_xy, source.ue_height, source.frame_id, stamp_ns))
        msg_type, topic = (PointCloud2, UE_STATE_TOPIC) if moving else (PoseArray, UE_LAYOUT_TOPIC)
        if self._ue_pub.msg_type is not msg_type:  # one UE publisher at a time (its latched sample goes with it)
            self.destroy_publisher(self._ue_pub)
            self._ue_pub = self.create_publisher(msg_type, topic, LATCHED_QOS)
        self._mbs_pub.publish(mbs)
        self._ue_pub.publish(ues)
        self.get_logger().info(f"published {source.description}: {lay.mbs_xy.shape[0]} MBSs on {MBS_LAYOUT_TOPIC}, "
                               f"{lay.ue_xy.shape[0]} UEs on {topic} (frame {source.frame_id!r})")


def main(args: list[str] | None = None) -> int:
    """Entry point of ``layout_publisher``: publish, then spin until SIGINT/SIGTERM (exit 0)."""
    return run_node(LayoutPublisher, "layout_publisher", args)


if __name__ == "__main__":
    sys.exit(main())
