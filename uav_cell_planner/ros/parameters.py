"""ROS parameters of the planner node: declared with descriptors, validated as a whole, turned into a Mission.

Names are the scenario-file keys of doc/model.md with nested keys joined by ``_``
(the :class:`~uav_cell_planner.core.Mission` field names), so a params file and
a scenario file say the same thing in the same words; mission defaults come
from :data:`~uav_cell_planner.core.DEFAULT_MISSION` and nowhere else.

Types: every parameter keeps the type it is declared with (``ros2 param
describe`` always shows it; rclpy's static typing guarantees it). An integer is
accepted where a double belongs, as ROS users type it (``-p duration:=160``,
``ros2 param set ... duration 160``; a list of integers for a list of doubles)
and stored as the double; any other type, or unsetting a parameter, is refused
with a reason naming the parameter, the expected type and the value. How: the
parameters are declared with dynamic typing (so that an integer override on the
command line reaches the validation below instead of rclpy's type error), the
start value is converted, then each descriptor is made static
(``set_descriptor``); at run time a pre-set callback converts integers and,
for a value it refuses (wrong type, out of bounds), hands rclpy the current
value instead and remembers the reason, which the on-set callback returns.

A change is validated by building the candidate settings from the current
values with the changed ones applied; an invalid or infeasible mission is
refused with the core's message as the ``SetParametersResult`` reason and
nothing is applied. ``set_parameters_atomically`` validates its whole list
together; plain ``set_parameters`` (``ros2 param set``) applies and validates
each parameter on its own, as everywhere in ROS.

``python -m uav_cell_planner.ros.parameters`` prints ``config/planner.yaml``.
"""
from __future__ import annotations

import json
import math
import sys
import threading
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from ..core import DEFAULT_MISSION, OBJECTIVES, SMOOTHING, Mission, ScenarioError
from ..core.replan_policy import DEFAULT_MIN_GAIN, DEFAULT_MIN_INTERVAL_S
from .interfaces import PLANNER_NODE

INF = math.inf

_KIND_TEXT = {
    "double": "a number",
    "double_array": "a list of {n} numbers",
    "integer": "an integer",
    "string": "a string",
}
_ACCEPTED_TYPES = {
    "double": (Parameter.Type.DOUBLE, Parameter.Type.INTEGER),
    "double_array": (Parameter.Type.DOUBLE_ARRAY, Parameter.Type.INTEGER_ARRAY),
    "integer": (Parameter.Type.INTEGER,),
    "string": (Parameter.Type.STRING,),
}
#: The declared (stored) type of each kind.
_DECLARED_TYPE = {
    "double": Parameter.Type.DOUBLE,
    "double_array": Parameter.Type.DOUBLE_ARRAY,
    "integer": Parameter.Type.INTEGER,
    "string": Parameter.Type.STRING,
}


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, default, description, unit and the bounds that apply.

    :param description: what ``ros2 param describe`` shows; names the unit and the bounds.
    :param kind: ``double``, ``double_array``, ``integer`` or ``string``.
    :param unit: unit of a number (``m``, ``s``, ``m/s``, ``MHz``, ``dBm``, ``bps/Hz``; ``count`` for
        counts, ``none`` for a seed); written in the description. Empty for strings.
    :param minimum: lower bound (numbers), inclusive unless ``exclusive_minimum``.
    :param maximum: upper bound (numbers), inclusive.
    :param choices: allowed strings (empty: any).
    """

    name: str
    default: Any
    description: str
    kind: str
    unit: str = ""
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    choices: tuple[str, ...] = ()
    read_only: bool = False

    @property
    def declared_type(self) -> Parameter.Type:
        """The type the parameter is declared with and always keeps."""
        return _DECLARED_TYPE[self.kind]

    def parameter(self, value: Any) -> Parameter:
        """``value`` (as :meth:`coerce` returns it) as a Parameter of the declared type."""
        return Parameter(self.name, self.declared_type, value)

    def declaration_descriptor(self) -> ParameterDescriptor:
        """The descriptor to declare with: dynamic typing, no range, writable, so that every start
        value (an integer for a double too) reaches the validation; :meth:`static_descriptor` replaces it."""
        return ParameterDescriptor(description=self.description, dynamic_typing=True)

    def descriptor(self) -> ParameterDescriptor:
        """A descriptor for declaring the parameter directly (adapters), as before :class:`ParameterSet`:
        dynamic typing (an integer for a double reaches the adapter's own validation), inclusive bounds.
        :class:`ParameterSet` uses :meth:`static_descriptor`, which keeps the declared type."""
        d = self._constraints(ParameterDescriptor(description=self.description, dynamic_typing=True,
                                                  read_only=self.read_only), exact=False)
        return d

    def static_descriptor(self) -> ParameterDescriptor:
        """The descriptor :class:`ParameterSet` gives the parameter: its declared type (static), the
        description with the unit, read-only, choices, and a range equal to the bounds; a "> 0" bound
        is ``from_value`` = the smallest positive double, since FloatingPointRange bounds are inclusive."""
        return self._constraints(ParameterDescriptor(description=self.description, type=self.declared_type.value,
                                                     read_only=self.read_only), exact=True)

    def _constraints(self, d: ParameterDescriptor, exact: bool) -> ParameterDescriptor:
        if self.choices:
            d.additional_constraints = f"one of: {', '.join(self.choices)}"
        elif self.kind == "double_array":
            d.additional_constraints = f"{len(self.default)} numbers"
        if self.kind == "double" and (self.minimum is not None or self.maximum is not None):
            low = -INF if self.minimum is None else float(self.minimum)
            if exact and self.exclusive_minimum:
                low = math.nextafter(low, INF)
            high = INF if self.maximum is None else float(self.maximum)
            d.floating_point_range = [FloatingPointRange(from_value=low, to_value=high, step=0.0)]
        if self.kind == "integer" and (self.minimum is not None or self.maximum is not None):
            low = -(2**63) if self.minimum is None else int(self.minimum)
            if exact and self.exclusive_minimum:
                low += 1
            high = 2**63 - 1 if self.maximum is None else int(self.maximum)
            d.integer_range = [IntegerRange(from_value=low, to_value=high, step=1)]
        return d

    def coerce(self, param: Parameter) -> Any:
        """The Python value of ``param`` for this spec (float, list of float, int, str).

        :raises ScenarioError: wrong type, wrong length, out of bounds or not a choice; naming the value.
        """
        expected = _KIND_TEXT[self.kind].format(n=len(self.default) if self.kind == "double_array" else 0)
        if param.type_ not in _ACCEPTED_TYPES[self.kind]:
            shown = ("unset" if param.type_ == Parameter.Type.NOT_SET
                     else f"{param.value!r} ({param.type_.name.lower()})")
            raise ScenarioError(f"parameter {self.name} must be {expected}, got {shown}")
        value = param.value
        if self.kind == "double":
            value = float(value)
        elif self.kind == "double_array":
            value = [float(v) for v in value]
            if len(value) != len(self.default):
                raise ScenarioError(f"parameter {self.name} must be {expected}, got {value}")
        elif self.kind == "integer":
            value = int(value)
        self._check_bounds(value)
        return value

    def _check_bounds(self, value: Any) -> None:
        if self.choices and value not in self.choices:
            raise ScenarioError(f"parameter {self.name} must be one of {', '.join(self.choices)}, got {value!r}")
        if self.kind in ("double", "integer"):
            if not math.isfinite(value):
                raise ScenarioError(f"parameter {self.name} must be finite, got {value!r}")
            low = self.minimum
            if low is not None and (value <= low if self.exclusive_minimum else value < low):
                raise ScenarioError(f"parameter {self.name} must be {'>' if self.exclusive_minimum else '>='} {low:g}, got {value!r}")
            if self.maximum is not None and value > self.maximum:
                raise ScenarioError(f"parameter {self.name} must be <= {self.maximum:g}, got {value!r}")


# --- the planner's parameters ------------------------------------------------------------------

#: Description, unit and lower bound (value, exclusive) of each Mission field: the bounds the
#: Mission checks (relations between fields, such as uav_height > ue_height, it checks itself).
_MISSION_DOCS: dict[str, tuple[str, str, float | None, bool]] = {
    "area": ("mission area [x_min, y_min, x_max, y_max], m, map frame (ENU: x east, y north)", "m", None, False),
    "grid_step": ("spacing of the decision grid, m (> 0)", "m", 0.0, True),
    "start": ("start L_s [x, y], m, map frame; must be a grid point", "m", None, False),
    "goal": ("goal L_f [x, y], m, map frame; must be a grid point", "m", None, False),
    "duration": ("mission duration T (the deadline), s (> 0); a multiple of delta", "s", 0.0, True),
    "delta": ("decision interval of the dynamic programme, s (> 0)", "s", 0.0, True),
    "v_max": ("UAV speed limit, m/s (>= 0)", "m/s", 0.0, False),
    "carrier_mhz": ("carrier frequency f_c, MHz (> 0)", "MHz", 0.0, True),
    "uav_height": ("UAV flight height H above ground, m (> 0, above ue_height; z of every planned pose)", "m",
                   0.0, True),
    "uav_power_dbm": ("UAV transmit power, dBm", "dBm", None, False),
    "mbs_height": ("macro base station antenna height, m (> 0, above ue_height)", "m", 0.0, True),
    "mbs_power_dbm": ("macro base station transmit power, dBm", "dBm", None, False),
    "ue_height": ("user equipment height, m (> 0)", "m", 0.0, True),
    "outage_threshold": ("a UE is in outage below this rate, bps/Hz (>= 0)", "bps/Hz", 0.0, False),
}
if set(_MISSION_DOCS) != set(DEFAULT_MISSION.to_dict()):  # a new Mission field must get a parameter
    raise ImportError(f"parameters.py is out of date with Mission: {sorted(set(_MISSION_DOCS) ^ set(DEFAULT_MISSION.to_dict()))}")


def _mission_spec(name: str, default: Any) -> ParamSpec:
    description, unit, minimum, exclusive = _MISSION_DOCS[name]
    kind = "double_array" if isinstance(default, list) else "double"
    return ParamSpec(name, default, description, kind, unit=unit, minimum=minimum, exclusive_minimum=exclusive)


#: Mission parameters, in Mission field order, defaults from DEFAULT_MISSION.
MISSION_PARAMS: tuple[ParamSpec, ...] = tuple(_mission_spec(k, v) for k, v in DEFAULT_MISSION.to_dict().items())

#: The objective maximised by default (the paper's proportional fair).
DEFAULT_OBJECTIVE = "pf"

#: Planner parameters that are not part of the Mission.
NODE_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("objective", DEFAULT_OBJECTIVE, "reward maximised by the DP: pf (proportional fair), sum_rate, "
              "p5 (5th-percentile spectral efficiency)", "string", choices=tuple(OBJECTIVES)),
    ParamSpec("smoothing", SMOOTHING[0], "flown trajectory: bezier (the paper's Bezier curve over the DP "
              "waypoints) or none (straight DP legs)", "string", choices=tuple(SMOOTHING)),
    ParamSpec("output_period", 1.0, "sampling period of planned_path, s (> 0); the last pose is always at "
              "mission start + duration", "double", unit="s", minimum=0.0, exclusive_minimum=True),
    ParamSpec("frame_id", "map", "frame of the layouts (required) and of the paths (set on every pose) "
              "(read-only)", "string", read_only=True),
    ParamSpec("mission_start_time", 0.0, "ROS time of the mission start, s since the clock's epoch (>= 0); "
              "0 = the time of planning", "double", unit="s", minimum=0.0),
    ParamSpec("coalesce_delay", 0.02, "replanning waits this long after the last change so that a burst of "
              "changes gives one plan, s (0 to 1; read-only)", "double", unit="s", minimum=0.0, maximum=1.0,
              read_only=True),
    ParamSpec("replan_margin", 4.0, "in flight, a replan takes over at the first step boundary at least this "
              "long after the mission time of the change (time to build and upload the rest), s (0 to 60)",
              "double", unit="s", minimum=0.0, maximum=60.0),
    ParamSpec("replan_min_gain", DEFAULT_MIN_GAIN, "in flight, a change of the inputs rewrites the rest only if "
              "the rest's objective over the remainder beats the flown plan's, both on the new layout, by more "
              "than this fraction of it, fraction (0 to 1e6; 0 = any rest better than the flown plan, 0.001 = "
              "0.1 %; doc/ros.md, Replanning policy)",
              "double", unit="fraction", minimum=0.0, maximum=1e6),
    ParamSpec("replan_min_interval", DEFAULT_MIN_INTERVAL_S, "in flight, at most one rewrite of the rest every "
              "this much mission time, s (0 to 3600; 0 = no limit); a change inside it is judged again, with "
              "the latest inputs, once it has passed (doc/ros.md, Replanning policy)",
              "double", unit="s", minimum=0.0, maximum=3600.0),
    ParamSpec("ue_snapshot_steps", 1, "moving UEs (ue_state): decision steps per snapshot of the UE positions "
              "in the time-varying rewards, count (1 to 1000000); 1 = a snapshot every step (exact); r > 1 "
              "computes about 1/r of the rewards, an approximation (doc/model.md, Reward schedules); a static "
              "layout ignores it",
              "integer", unit="count", minimum=1, maximum=1_000_000),
    ParamSpec("ue_cell_stride", 1, "moving UEs (ue_state): grid cells between the knots each UE snapshot's "
              "rewards are computed at, count (1 to 1000000); 1 = every cell (exact); c > 1 computes about "
              "1/c^2 of them and interpolates the others bilinearly, an approximation (doc/model.md, Reward "
              "schedules); a static layout ignores it",
              "integer", unit="count", minimum=1, maximum=1_000_000),
)

PLANNER_PARAMS: tuple[ParamSpec, ...] = NODE_PARAMS + MISSION_PARAMS
PLANNER_SPECS: dict[str, ParamSpec] = {s.name: s for s in PLANNER_PARAMS}


@dataclass(frozen=True)
class PlannerSettings:
    """Everything the node plans with, validated.

    :param mission: the validated (feasible) mission.
    :param output_period: sampling period of ``planned_path``, s.
    :param mission_start_time: ROS time of the mission start, s; 0 = the time of planning.
    :param coalesce_delay: delay of a replan after the last change, s.
    :param replan_margin: in flight, the least time between the mission time of a replan and its switch, s.
    :param replan_min_gain: in flight, the least relative gain of a rest over the flown plan for a rewrite, fraction.
    :param replan_min_interval: in flight, the least mission time between two rewrites, s.
    :param ue_snapshot_steps: moving UEs: decision steps per UE-position snapshot of the rewards (1: exact).
    :param ue_cell_stride: moving UEs: grid cells between the knots of each snapshot (1: exact).
    """

    mission: Mission
    objective: str
    smoothing: str
    output_period: float
    frame_id: str
    mission_start_time: float
    coalesce_delay: float
    replan_margin: float = 4.0
    replan_min_gain: float = DEFAULT_MIN_GAIN
    replan_min_interval: float = DEFAULT_MIN_INTERVAL_S
    ue_snapshot_steps: int = 1
    ue_cell_stride: int = 1

    @property
    def mission_start_ns(self) -> int | None:
        """Mission start, ROS time ns, or None for "the time of planning"."""
        return None if self.mission_start_time == 0.0 else int(round(self.mission_start_time * 1e9))


#: Most poses of ``planned_path`` (duration / output_period + 1); 100,000 poses are a message of about 7 MB.
MAX_PATH_POSES = 100_000
#: Latest ROS time a stamp can hold, s: ``builtin_interfaces/Time.sec`` is an int32.
MAX_STAMP_S = 2**31 - 1


def settings_from_values(values: Mapping[str, Any]) -> PlannerSettings:
    """Validated settings from coerced parameter values (missing names take their defaults).

    Besides each value's own bounds and the Mission's checks, the path must be buildable:
    at most :data:`MAX_PATH_POSES` poses, and its last stamp (mission start + duration) at most
    :data:`MAX_STAMP_S`.

    :raises ScenarioError: (or InfeasibleMissionError) naming the bad value.
    """
    full = {s.name: s.default for s in PLANNER_PARAMS} | dict(values)
    if not str(full["frame_id"]).strip():
        raise ScenarioError("parameter frame_id must not be empty")
    mission = Mission(**{s.name: full[s.name] for s in MISSION_PARAMS})
    settings = PlannerSettings(mission=mission, **{s.name: full[s.name] for s in NODE_PARAMS})
    poses = mission.duration / settings.output_period + 1
    if not poses <= MAX_PATH_POSES * (1 + 1e-9):  # (the rounding of an exact fit passes)
        raise ScenarioError(f"parameter output_period {settings.output_period!r} s gives {poses:.3g} poses over the "
                            f"duration {mission.duration:g} s, more than {MAX_PATH_POSES} in planned_path")
    if settings.mission_start_time + mission.duration > MAX_STAMP_S:
        raise ScenarioError(f"parameter mission_start_time {settings.mission_start_time!r} s: the mission ends past "
                            f"{MAX_STAMP_S} s (duration {mission.duration:g} s), the latest ROS time "
                            "(builtin_interfaces/Time sec is an int32)")
    return settings


#: Key of the params file's section: every node that loads the file, under any namespace and node
#: name (``-r __ns:=/uav1``, ``-r __node:=planner_b``, a launch file's ``namespace=``); a key with the
#: node's name (``uav_cell_planner:``) would match only ``/uav_cell_planner`` and be silently ignored
#: elsewhere. Give each node its own file (launch: ``parameters=[file]``) to keep them apart.
PARAMS_FILE_KEY = "/**"


def params_yaml(node_name: str = PLANNER_NODE, specs: Sequence[ParamSpec] = PLANNER_PARAMS,
                key: str = PARAMS_FILE_KEY) -> str:
    """A ROS params file of ``specs`` with their defaults and descriptions (``--params-file``), keyed ``key``."""
    lines = [f"# Parameters of the {node_name} node, with their defaults.",
             "# Generated by `python -m uav_cell_planner.ros.parameters`; names follow the scenario-file keys.",
             f"# Key {key}: applies to the node under any namespace and name (-r __ns:=/uav1).",
             f"{key}:", "  ros__parameters:"]
    for spec in specs:
        lines.append(f"    # {spec.description}")
        lines.append(f"    {spec.name}: {_yaml_value(spec.default)}")
    return "\n".join(lines) + "\n"


def _yaml_value(value: Any) -> str:
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, list):
        return "[" + ", ".join(_yaml_value(v) for v in value) + "]"
    if isinstance(value, str):
        return json.dumps(value)
    return str(value)


# --- declaring and guarding them on a node ---------------------------------------------------------

class ParameterSet:
    """Declares ``specs`` on ``node`` and refuses every change that ``build`` cannot turn into settings.

    The last valid settings are in :attr:`settings`; ``on_change(settings, changed_names)`` is called
    after each applied change of a value (from the post-set-parameters callback). Every parameter keeps
    its declared type (see the module docstring). Parameters that are not in ``specs`` (declared by
    adapters) are left to their own callbacks.

    :raises ScenarioError: the initial values (defaults + overrides) are invalid.
    """

    def __init__(self, node: Node, specs: Sequence[ParamSpec], build: Callable[[Mapping[str, Any]], Any],
                 on_change: Callable[[Any, list[str]], None] | None = None) -> None:
        self._node = node
        self._specs = {s.name: s for s in specs}
        self._build = build
        self._on_change = on_change
        self._ready = False
        self._refused = threading.local()  # name -> reason of the values the pre-set callback replaced
        node.add_pre_set_parameters_callback(self._normalize)
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._applied)
        for spec in specs:
            node.declare_parameter(spec.name, spec.default, spec.declaration_descriptor())
        for spec in specs:  # now the declared type (an integer start value becomes its double), ranges, read-only
            value = spec.coerce(node.get_parameter(spec.name))
            node.set_descriptor(spec.name, spec.static_descriptor(), spec.parameter(value).get_parameter_value())
        self._values = self.values()  # as of the last applied change, to tell a real change from a no-op
        self.settings = build(self._values)
        self._ready = True

    def values(self) -> dict[str, Any]:
        """Current coerced values of the parameters of this set."""
        return {name: spec.coerce(self._node.get_parameter(name)) for name, spec in self._specs.items()}

    def _normalize(self, params: list[Parameter]) -> list[Parameter]:
        """Pre-set callback: an accepted value in its declared type; a refused one replaced by the current value.

        The replaced parameter passes rclpy's own type and range checks unchanged, and
        :meth:`_validate` refuses the whole request with the remembered reason, so no refused
        value can ever be stored, and the reason is ours (it names the value).
        """
        refused: dict[str, str] = {}
        self._refused.reasons = refused
        out = []
        for param in params:
            spec = self._specs.get(param.name)
            if spec is None:
                out.append(param)
                continue
            try:
                out.append(spec.parameter(spec.coerce(param)))
            except ScenarioError as err:
                refused[param.name] = str(err)
                out.append(self._node.get_parameter(param.name))
        return out

    def _validate(self, params: list[Parameter]) -> SetParametersResult:
        mine = [p for p in params if p.name in self._specs]
        if not mine:
            return SetParametersResult(successful=True)
        refused: dict[str, str] = getattr(self._refused, "reasons", {})
        self._refused.reasons = {}
        for p in mine:
            if p.name in refused:
                return SetParametersResult(successful=False, reason=refused[p.name])
        try:
            changed = {p.name: self._specs[p.name].coerce(p) for p in mine}
            if self._ready:  # while declaring, the other parameters do not exist yet
                self._build(self.values() | changed)
        except ScenarioError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _applied(self, params: list[Parameter]) -> None:
        """Post-set callback: new settings and ``on_change`` only if a value really changed.

        Setting a parameter to the value it has (``duration`` 160 -> 160.0, or 160 again) is
        accepted and changes nothing: no new settings, no ``on_change`` (so the node does not replan).
        """
        if not self._ready or not any(p.name in self._specs for p in params):
            return
        values = self.values()
        changed = [name for name, value in values.items() if value != self._values.get(name)]
        self._values = values
        if changed:
            self.settings = self._build(values)
            if self._on_change is not None:
                self._on_change(self.settings, changed)


if __name__ == "__main__":
    sys.stdout.write(params_yaml())
