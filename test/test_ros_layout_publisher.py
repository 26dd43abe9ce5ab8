"""layout_publisher: seeded random layouts or a scenario file's layout, latched, republished on change."""
from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import PoseArray
from rclpy.parameter import Parameter

from ros_helpers import Probe
from uav_cell_planner.core import DEFAULT_MISSION, Scenario, ScenarioError, random_layout
from uav_cell_planner.ros import conversions as conv
from uav_cell_planner.ros.interfaces import LATCHED_QOS, MBS_LAYOUT_TOPIC, UE_LAYOUT_TOPIC
from uav_cell_planner.ros.layout_publisher import LayoutPublisher, layout_source
from uav_cell_planner.scenario_file import save_scenario

TIMEOUT = 20.0


def test_random_layout_is_the_cores_for_the_seed():
    source = layout_source({"seed": 9, "mbs": 5, "ues": 30})
    assert source.layout == random_layout(9, 5, 30, DEFAULT_MISSION.area)
    assert (source.mbs_height, source.ue_height, source.frame_id) == (30.0, 2.0, "map")


def test_scenario_file_layout_and_heights(tmp_path):
    mission = DEFAULT_MISSION.replace(mbs_height=25.0, ue_height=1.5)
    layout = random_layout(4, 3, 12, mission.area)
    save_scenario(Scenario(mission, layout), tmp_path / "s.yaml")
    source = layout_source({"scenario": str(tmp_path / "s.yaml")})
    assert source.layout == layout and (source.mbs_height, source.ue_height) == (25.0, 1.5)


@pytest.mark.parametrize("values, fragment", [
    ({"scenario": "/nonexistent/s.yaml"}, "cannot read scenario file /nonexistent/s.yaml"),
    ({"area": [0.0, 0.0, -5.0, 10.0]}, "x_max > x_min"),
    ({"frame_id": " "}, "frame_id must not be empty"),
])
def test_bad_sources_are_refused(values, fragment):
    with pytest.raises(ScenarioError, match=fragment):
        layout_source(values)


def test_publishes_latched_and_republishes_on_a_parameter_change(ros_context):
    probe = Probe(ros_context)
    node = LayoutPublisher(context=ros_context, parameter_overrides=[Parameter("seed", value=3)])
    try:
        probe.executor.add_node(node)
        ues = probe.collect(PoseArray, UE_LAYOUT_TOPIC, LATCHED_QOS)  # subscribes after the publication
        mbs = probe.collect(PoseArray, MBS_LAYOUT_TOPIC, LATCHED_QOS)
        assert probe.spin_until(lambda: ues and mbs, TIMEOUT)
        expected = random_layout(3, 4, 100, DEFAULT_MISSION.area)
        np.testing.assert_array_equal(conv.layout_xy(ues[0], "map", UE_LAYOUT_TOPIC), expected.ue_xy)
        np.testing.assert_array_equal(conv.layout_xy(mbs[0], "map", MBS_LAYOUT_TOPIC), expected.mbs_xy)

        assert node.set_parameters_atomically([Parameter("seed", value=8), Parameter("ues", value=20)]).successful
        assert probe.spin_until(lambda: len(ues) >= 2, TIMEOUT)
        np.testing.assert_array_equal(conv.layout_xy(ues[-1], "map", UE_LAYOUT_TOPIC),
                                      random_layout(8, 4, 20, DEFAULT_MISSION.area).ue_xy)
        refused = node.set_parameters([Parameter("scenario", value="/nonexistent.yaml")])[0]
        assert not refused.successful and "cannot read scenario file" in refused.reason
        refused = node.set_parameters([Parameter("mbs", value=0)])[0]
        assert not refused.successful
    finally:
        probe.executor.remove_node(node)
        node.destroy_node()
        probe.close()
