"""Inputs in range that the planner cannot work with are refused up front, naming the parameter.

Found by the bad-ROS-input fuzz (test_ros_fuzz.py). Before: ``duration 1e7`` was accepted and the
node planned for minutes on 1.2 GB; ``output_period 1e-6`` ran out of memory building 240 million
poses; ``duration 1e300`` and ``carrier_mhz``/``uav_power_dbm``/``uav_height 1e300`` were accepted and
the next plan raised ValueError or OverflowError out of the node; ``mbs_power_dbm -5000`` gave NaN
rewards; a ``mission_start_time`` past 2^31 s wrapped the int32 seconds of every stamp.
"""
import re

import pytest

from uav_cell_planner.core import DEFAULT_MISSION, Planner, ScenarioError, random_layout
from uav_cell_planner.core.mission import MAX_DP_VALUES
from uav_cell_planner.ros.parameters import MAX_PATH_POSES, MAX_STAMP_S, settings_from_values


@pytest.mark.parametrize("changes", [
    {"duration": 1e7},  # 1.25 million steps x 121 cells
    {"duration": 1e300},
    {"area": (0.0, 0.0, 1e9, 1e9)},
    {"area": (0.0, 0.0, 1e300, 1e6)},
    {"grid_step": 1.0, "area": (0.0, 0.0, 10000.0, 10000.0), "goal": (10.0, 10.0)},
])
def test_a_dynamic_programme_too_large_to_build_is_refused_with_its_size(changes):
    with pytest.raises(ScenarioError, match=r"mission too large to plan: .* values, more than 2e\+07"):
        DEFAULT_MISSION.replace(**changes)


def test_the_largest_accepted_programme_plans():
    # 101 x 101 cells (grid_step 10 m) for 1,920 s in 8 s steps: 2.5 million values, well within the limit
    mission = DEFAULT_MISSION.replace(grid_step=10.0, duration=1920.0)
    assert (mission.n_steps + 1) * mission.grid.nx * mission.grid.ny < MAX_DP_VALUES
    plan = Planner(mission, random_layout(3, 3, 20, mission.area)).plan("pf")
    assert plan.cells.shape == (mission.n_steps + 1, 2)


@pytest.mark.parametrize("name, value, link", [
    ("carrier_mhz", 1e300, "UAV"), ("carrier_mhz", 1e-300, "UAV"),
    ("uav_power_dbm", 1e300, "UAV"), ("uav_power_dbm", 5000.0, "UAV"), ("uav_power_dbm", -1e300, "UAV"),
    ("uav_height", 1e300, "UAV"), ("uav_height", 1e30, "UAV"),
    ("mbs_power_dbm", -5000.0, "MBS"), ("mbs_power_dbm", 1e300, "MBS"), ("mbs_height", 1e300, "MBS"),
])
def test_a_link_budget_outside_float64_is_refused_naming_the_parameters(name, value, link):
    with pytest.raises(ScenarioError, match=f"the {link} link is outside the radio model") as err:
        DEFAULT_MISSION.replace(**{name: value})
    assert name in str(err.value)


def test_plausible_radio_parameters_are_accepted():
    for changes in ({"carrier_mhz": 150.0}, {"carrier_mhz": 6000.0}, {"uav_power_dbm": -30.0},
                    {"mbs_power_dbm": 60.0}, {"uav_height": 1000.0}, {"mbs_height": 300.0}):
        mission = DEFAULT_MISSION.replace(**changes)
        Planner(mission, random_layout(4, 3, 20, mission.area)).plan("pf")


@pytest.mark.parametrize("values, fragment", [
    ({"output_period": 1e-3}, "parameter output_period 0.001 s gives 2.4e+05 poses"),
    ({"output_period": 5e-324}, "gives inf poses"),
    ({"mission_start_time": 2.2e9}, "parameter mission_start_time 2200000000.0 s: the mission ends past 2147483647"),
    ({"mission_start_time": float(MAX_STAMP_S) - 100.0}, "parameter mission_start_time"),  # 240 s mission
])
def test_a_path_too_long_or_stamped_past_int32_is_refused(values, fragment):
    with pytest.raises(ScenarioError, match=re.escape(fragment)):
        settings_from_values(values)


def test_path_limits_leave_room_for_every_ordinary_setting():
    settings = settings_from_values({"output_period": 240.0 / (MAX_PATH_POSES - 1),
                                     "mission_start_time": float(MAX_STAMP_S) - 240.0})
    assert settings.mission.duration == 240.0
