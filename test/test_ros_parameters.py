"""Planner parameters: names, defaults, the params file, and validation of changes on a real node."""
from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
import yaml
from rclpy.parameter import Parameter

from uav_cell_planner.core import DEFAULT_MISSION, ScenarioError
from uav_cell_planner.ros.parameters import PLANNER_PARAMS, PLANNER_SPECS, params_yaml, settings_from_values
from uav_cell_planner.ros.layout_publisher import LAYOUT_PARAMS
from uav_cell_planner.ros.planner_node import PlannerNode

CONFIG = Path(__file__).resolve().parents[1] / "config" / "planner.yaml"

#: The names issue 3 asks for, in its words.
ISSUE_NAMES = {"objective", "area", "grid_step", "start", "goal", "duration", "delta", "v_max", "carrier_mhz",
               "uav_height", "uav_power_dbm", "mbs_height", "mbs_power_dbm", "ue_height", "outage_threshold",
               "smoothing", "output_period", "frame_id", "mission_start_time"}


def test_names_and_defaults_come_from_the_mission():
    assert ISSUE_NAMES <= set(PLANNER_SPECS)
    for name, value in DEFAULT_MISSION.to_dict().items():
        assert PLANNER_SPECS[name].default == value
    settings = settings_from_values({})
    assert settings.mission == DEFAULT_MISSION and settings.objective == "pf" and settings.smoothing == "bezier"
    assert settings.mission_start_ns is None and settings.frame_id == "map"


def test_config_file_starts_with_the_generated_planner_section_and_holds_every_default():
    # Adapters (MAVLink upload, ...) append their own parameters after the planner's.
    assert CONFIG.read_text().startswith(params_yaml()), (
        "regenerate the planner's section: python -m uav_cell_planner.ros.parameters")
    loaded = yaml.safe_load(CONFIG.read_text())["/**"]["ros__parameters"]
    assert {k: v for k, v in loaded.items() if k in PLANNER_SPECS} == {s.name: s.default for s in PLANNER_PARAMS}


def test_settings_refuse_an_infeasible_mission_with_the_core_message():
    with pytest.raises(ScenarioError, match="mission infeasible: duration 72 s"):
        settings_from_values({"duration": 72.0})


@pytest.fixture
def node(ros_context):
    n = PlannerNode(adapters=(), context=ros_context)
    yield n
    n.destroy_node()


def test_descriptors_have_descriptions_and_ranges(node):
    for spec in PLANNER_PARAMS:
        assert node.describe_parameter(spec.name).description == spec.description != ""
    grid = node.describe_parameter("grid_step")
    assert grid.floating_point_range[0].from_value == math.nextafter(0.0, 1.0)  # "> 0": the smallest positive double
    assert "pf" in node.describe_parameter("objective").additional_constraints
    assert node.describe_parameter("frame_id").read_only


def test_changes_are_validated_as_a_whole_and_never_applied_half_way(node):
    result = node.set_parameters_atomically([Parameter("duration", value=140.0), Parameter("delta", value=7.0)])
    assert result.successful, result.reason  # valid together ...
    assert node.settings.mission.n_steps == 20
    result = node.set_parameters_atomically([Parameter("duration", value=240.0), Parameter("delta", value=7.0)])
    assert not result.successful and "not a multiple of delta" in result.reason  # ... and not
    assert node.get_parameter("duration").value == 140.0 and node.settings.mission.duration == 140.0
    result = node.set_parameters_atomically([Parameter("objective", value="sum_rate"), Parameter("duration", value=56.0)])
    assert not result.successful and "infeasible" in result.reason
    assert node.get_parameter("objective").value == "pf", "the valid part of a refused change must not apply"


@pytest.mark.parametrize("parameter, fragment", [
    (Parameter("grid_step", value="abc"), "grid_step must be a number, got 'abc'"),
    (Parameter("area", value=[0.0, 0.0, 1000.0]), "area must be a list of 4 numbers"),
    (Parameter("objective", value="max_min"), "objective must be one of pf, sum_rate, p5"),
    (Parameter("output_period", value=0.0), "output_period must be > 0"),
    (Parameter("duration", type_=Parameter.Type.NOT_SET), "duration must be a number, got unset"),
    (Parameter("start", value=[50.0, 0.0]), "start"),
    (Parameter("frame_id", value="odom"), "read-only"),
])
def test_bad_values_are_refused_with_a_reason(node, parameter, fragment):
    before = node.settings
    [result] = node.set_parameters([parameter])
    assert not result.successful and fragment in result.reason
    assert node.settings is before


def test_integers_are_accepted_for_numbers(node):
    [result] = node.set_parameters([Parameter("duration", value=160)])
    assert result.successful and node.settings.mission.duration == 160.0


def test_parameters_of_adapters_are_left_to_their_own_callbacks(node):
    node.declare_parameter("mavlink_url", "")
    [result] = node.set_parameters([Parameter("mavlink_url", value="udpout:127.0.0.1:14550")])
    assert result.successful


def test_invalid_overrides_fail_the_start(ros_context):
    with pytest.raises(ScenarioError, match="infeasible"):
        PlannerNode(adapters=(), context=ros_context, parameter_overrides=[Parameter("duration", value=72.0)])


def test_every_parameter_is_documented_with_its_default():
    from uav_cell_planner.ros.layout_publisher import LAYOUT_PARAMS

    doc = (Path(__file__).resolve().parents[1] / "doc" / "ros.md").read_text()
    for spec in PLANNER_PARAMS + LAYOUT_PARAMS:
        assert f"| `{spec.name}` |" in doc and spec.description in doc, f"doc/ros.md misses parameter {spec.name}"


def test_every_parameter_keeps_its_declared_type(ros_context):
    """Issue 10 item 2: with dynamic typing an integer set made `duration` an integer, a refused string a string."""
    overrides = [Parameter("duration", value=160), Parameter("coalesce_delay", value=0),
                 Parameter("area", value=[0, 0, 1000, 1000])]
    node = PlannerNode(adapters=(), context=ros_context, parameter_overrides=overrides)
    try:
        for spec in PLANNER_PARAMS:  # static types, integer start values stored as their doubles
            descriptor = node.describe_parameter(spec.name)
            assert descriptor.type == spec.declared_type.value and not descriptor.dynamic_typing, spec.name
            assert node.get_parameter(spec.name).type_ == spec.declared_type, spec.name
        assert node.get_parameter("duration").value == 160.0 and node.settings.mission.duration == 160.0
        assert node.get_parameter("coalesce_delay").value == 0.0

        [accepted] = node.set_parameters([Parameter("duration", value=240)])  # `ros2 param set ... duration 240`
        assert accepted.successful, accepted.reason
        assert node.get_parameter("duration").type_ == Parameter.Type.DOUBLE
        assert node.get_parameter("duration").value == 240.0
        [accepted] = node.set_parameters([Parameter("start", value=[100, 0])])
        assert accepted.successful and node.get_parameter("start").type_ == Parameter.Type.DOUBLE_ARRAY

        for value, expected in [("abc", "parameter duration must be a number, got 'abc' (string)"),
                                (True, "parameter duration must be a number, got True (bool)"),
                                ([1.0, 2.0], "parameter duration must be a number, got")]:
            [refused] = node.set_parameters([Parameter("duration", value=value)])
            assert not refused.successful and expected in refused.reason
            assert node.describe_parameter("duration").type == Parameter.Type.DOUBLE.value
            assert node.get_parameter("duration").type_ == Parameter.Type.DOUBLE
            assert node.get_parameter("duration").value == 240.0
        [refused] = node.set_parameters([Parameter("objective", value=3)])
        assert not refused.successful and refused.reason == "parameter objective must be a string, got 3 (integer)"
        assert node.describe_parameter("objective").type == Parameter.Type.STRING.value
        # a refused member refuses the whole atomic change, and nothing drifts
        refused = node.set_parameters_atomically([Parameter("duration", value=160), Parameter("delta", value="x")])
        assert not refused.successful and "delta must be a number" in refused.reason
        assert node.get_parameter("duration").value == 240.0
        assert node.describe_parameter("delta").type == Parameter.Type.DOUBLE.value
    finally:
        node.destroy_node()


def test_a_string_start_value_is_refused_by_name(ros_context):
    with pytest.raises(Exception, match="parameter duration must be a number, got 'abc'"):
        PlannerNode(adapters=(), context=ros_context, parameter_overrides=[Parameter("duration", value="abc")])


NUMBER_KINDS = ("double", "double_array", "integer")


@pytest.mark.parametrize("spec", PLANNER_PARAMS + LAYOUT_PARAMS, ids=lambda s: s.name)
def test_ranges_agree_with_descriptions_and_every_number_shows_its_unit(spec):
    """Issue 10 item 8 / issue 11 item 6: `ros2 param describe` showed "min 0.0" where the text says "> 0",
    and no unit for some parameters."""
    d = spec.static_descriptor()
    if spec.kind in NUMBER_KINDS:  # the unit, as a word of the description
        assert spec.unit and re.search(rf"(?<![\w/]){re.escape(spec.unit)}(?![\w/])", d.description), spec.name
    if "(> 0" in d.description or "(>= 0" in d.description:
        assert spec.minimum == 0 and spec.exclusive_minimum == ("(> 0" in d.description), spec.name
    if spec.minimum is not None:
        said = (f"> {spec.minimum:g}" if spec.exclusive_minimum
                else f"{spec.minimum:g} to " if spec.maximum is not None else f">= {spec.minimum:g}")
        assert f"({said}" in d.description, spec.name
    if spec.kind == "double" and spec.minimum is not None:  # the range is exactly what the node accepts
        low = d.floating_point_range[0].from_value
        assert low == (math.nextafter(spec.minimum, math.inf) if spec.exclusive_minimum else spec.minimum)
        spec.coerce(Parameter(spec.name, value=low))
        with pytest.raises(ScenarioError, match=f"parameter {spec.name} must be >"):
            spec.coerce(Parameter(spec.name, value=math.nextafter(low, -math.inf)))
    if spec.name in DEFAULT_MISSION.to_dict() and spec.minimum is not None:  # and what the core refuses
        relation = ">" if spec.exclusive_minimum else ">="
        below = spec.minimum if spec.exclusive_minimum else math.nextafter(spec.minimum, -math.inf)
        with pytest.raises(ScenarioError, match=f"{spec.name} must be {relation} 0"):
            DEFAULT_MISSION.replace(**{spec.name: below})


def test_descriptors_on_the_node_are_the_static_ones(node):
    for spec in PLANNER_PARAMS:
        d, expected = node.describe_parameter(spec.name), spec.static_descriptor()
        assert (d.description, d.type, d.read_only, d.additional_constraints) == (
            expected.description, expected.type, expected.read_only, expected.additional_constraints)
        assert list(d.floating_point_range) == list(expected.floating_point_range)
