"""The vehicle adapter's parameters (:data:`MAVLINK_PARAMS` and the booleans of :data:`BOOL_PARAMS`),
validated as a whole into one :class:`MavlinkConfig` (:func:`config_from_values`; a change is
refused with the reason, :func:`refusal`), and their block of ``config/planner.yaml``
(:func:`params_yaml_block`). Units and frames are in each description.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any, Mapping

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.parameter import Parameter

from ...core import ScenarioError
from ...mavlink.build import MISSION_KINDS, BuildOptions
from ...mavlink.flyable import DEFAULT_FLY_TOLERANCE_M, LEG_KINDS
from ...mavlink.flight import FlightOptions
from ...mavlink.geodesy import DEFAULT_ORIGIN, GeoOrigin
from ...mavlink.mission import DEFAULT_TOLERANCE_M
from ...mavlink.signing import read_signing_key
from ...mavlink.transfer import (DEFAULT_HEARTBEAT_TIMEOUT_S, DEFAULT_ITEM_TIMEOUT_S, DEFAULT_RETRIES,
                                 DEFAULT_TIMEOUT_S, MissionTransfer)
from ...mavlink.urls import check_url
from ..parameters import ParamSpec

#: ``mavlink_upload``: on every new plan, or only on ``~/upload_mission``.
MODES = ("on_plan", "on_service")
#: A vehicle-timed mission is uploaded with this many times its items (spare copies of its last
#: waypoint), so that the rest replanned in flight fits over its tail.
SPARE_ITEMS_FACTOR = 2
#: ``mavlink_resume_margin`` default: vehicle time between ``~/start_mission`` after an override and
#: the resumed rest's start, s (as ``uav-cell-mission --resume-margin``).
RESUME_MARGIN_S = 10.0

_HOME_ITEM = "mavlink_home_item"
#: Boolean parameters (declared apart: ParamSpec has no bool): name -> (default, description).
BOOL_PARAMS: dict[str, tuple[bool, str]] = {
    _HOME_ITEM: (True, "item 0 is home (ArduPilot's convention); false for PX4"),
    "mavlink_closed_loop": (True, "correct the speed in flight from the schedule error (~/start_mission)"),
    "mavlink_autostart": (False, "start flying each verified vehicle-timed mission by itself, AUTO at the "
                                 "mission start time minus the run-up"),
}

#: The adapter's parameters.
MAVLINK_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("mavlink_url", "", "pymavlink connection string of the autopilot (udpout:HOST:PORT, udpin:HOST:PORT, "
              "tcp:HOST:PORT, tcpin:HOST:PORT); empty disables uploading", "string"),
    ParamSpec("mavlink_upload", MODES[0], "when to upload: on_plan (every new plan) or on_service (only when "
              "~/upload_mission is called)", "string", choices=MODES),
    ParamSpec("origin_lat", DEFAULT_ORIGIN.lat_deg, "latitude of the map frame origin, deg north (WGS-84)", "double",
              minimum=-90.0, maximum=90.0),
    ParamSpec("origin_lon", DEFAULT_ORIGIN.lon_deg, "longitude of the map frame origin, deg east (WGS-84)", "double",
              minimum=-180.0, maximum=180.0),
    ParamSpec("origin_alt", DEFAULT_ORIGIN.alt_m, "WGS-84 ellipsoidal height of the map frame origin (the ground), m",
              "double", minimum=-1000.0, maximum=10000.0),
    ParamSpec("mavlink_tolerance", DEFAULT_TOLERANCE_M, "largest distance of the mission from the plan at any "
              "time when merging legs, m", "double", minimum=0.0, maximum=100.0),
    ParamSpec("mavlink_timeout", DEFAULT_TIMEOUT_S, "mission protocol timeout per operation (clear, count, "
              "request list, silence between requests), s", "double", minimum=0.0, maximum=60.0,
              exclusive_minimum=True),
    ParamSpec("mavlink_item_timeout", DEFAULT_ITEM_TIMEOUT_S, "per-item re-request timeout of the read-back, s",
              "double", minimum=0.0, maximum=10.0, exclusive_minimum=True),
    ParamSpec("mavlink_retries", DEFAULT_RETRIES, "re-sends per awaited answer before an upload fails", "integer",
              minimum=0, maximum=100),
    ParamSpec("mavlink_heartbeat_timeout", DEFAULT_HEARTBEAT_TIMEOUT_S, "how long to wait for the autopilot's "
              "heartbeat before NO_HEARTBEAT, s", "double", minimum=0.0, maximum=60.0, exclusive_minimum=True),
    ParamSpec("mavlink_mission", MISSION_KINDS[0], "the mission uploaded: auto (vehicle where the vehicle reports "
              "its waypoint limits, else point_mass with a warning), point_mass (timed for instant speed changes) "
              "or vehicle (built for the vehicle's waypoint limits, read over the link; what ~/start_mission "
              "and a ground station's Start Mission fly on time)", "string", choices=MISSION_KINDS),
    ParamSpec("mavlink_fly_tolerance", DEFAULT_FLY_TOLERANCE_M, "space-time simplification tolerance of a "
              "vehicle-timed mission, m", "double", minimum=0.0, maximum=100.0),
    ParamSpec("mavlink_legs", LEG_KINDS[0], "legs of a vehicle-timed mission: auto (splines for a smoothed "
              "plan, straight legs for the raw DP path), spline or waypoint (straight)",
              "string", choices=LEG_KINDS),
    ParamSpec("mavlink_link_loss_limit", FlightOptions.link_loss_limit_s, "vehicle time without telemetry after "
              "which a flight stops commanding and leaves the vehicle to its mission and its own failsafe, s; a "
              "shorter outage is waited out (link lost since t) and the closed loop resumes", "double",
              minimum=FlightOptions.link_gap_s, maximum=3600.0),
    ParamSpec("mavlink_resume_margin", RESUME_MARGIN_S, "~/start_mission after a pilot took over (overridden): "
              "vehicle time from the call before the resumed rest starts (planning, upload, read-back), s", "double",
              minimum=0.0, maximum=600.0),
    ParamSpec("mavlink_signing_key_file", "", "file holding the MAVLink 2 signing key of the vehicle (64 hex "
              "digits, 32 raw bytes or a passphrase, as MAVProxy and QGroundControl take it): everything sent "
              "on the link is signed and only messages signed with it are accepted; empty: unsigned. The key "
              "itself is never logged, published or recorded", "string"),
)
#: The parameter specs by name.
SPECS = {s.name: s for s in MAVLINK_PARAMS}
_LINK_FIELDS = ("url", "timeout_s", "item_timeout_s", "retries", "heartbeat_timeout_s", "home_item", "signing_key")


def is_mine(name: str) -> bool:
    return name in SPECS or name in BOOL_PARAMS


@dataclass(frozen=True)
class MavlinkConfig:
    """The validated parameters (see :data:`MAVLINK_PARAMS` for units)."""

    url: str
    mode: str
    origin: GeoOrigin
    home_item: bool
    tolerance_m: float
    timeout_s: float
    item_timeout_s: float
    retries: int
    heartbeat_timeout_s: float
    mission: str = "auto"
    fly_tolerance_m: float = DEFAULT_FLY_TOLERANCE_M
    legs: str = "auto"
    closed_loop: bool = True
    autostart: bool = False
    link_loss_limit_s: float = FlightOptions.link_loss_limit_s
    resume_margin_s: float = RESUME_MARGIN_S
    #: The 32-byte signing key read from ``mavlink_signing_key_file``, or None (never in a repr).
    signing_key: bytes | None = field(default=None, repr=False)

    @property
    def enabled(self) -> bool:
        return bool(self.url)

    @property
    def link_key(self) -> tuple:
        """What the uploader is made with: a change needs a new one."""
        return tuple(getattr(self, f) for f in _LINK_FIELDS)

    @property
    def session_key(self) -> tuple:
        """What the :class:`~uav_cell_planner.mavlink.session.VehicleSession` (its link) is opened with."""
        return self.url, self.signing_key

    def upload_options(self) -> dict[str, Any]:
        """The :class:`~uav_cell_planner.mavlink.transfer.MissionTransfer` options of every upload
        (the session adds the heartbeat timeout and what it decides itself)."""
        return {"timeout_s": self.timeout_s, "item_timeout_s": self.item_timeout_s, "retries": self.retries}

    def flight_options(self) -> FlightOptions:
        """How ``~/start_mission`` flies: with the closed loop or not, and the link-loss limit."""
        return FlightOptions(closed_loop=self.closed_loop, link_loss_limit_s=self.link_loss_limit_s)

    def build_options(self) -> BuildOptions:
        """How the session builds this node's missions (vehicle-timed: with spare items for a rest)."""
        return BuildOptions(kind=self.mission, origin=self.origin, home_item=self.home_item,
                            tolerance_m=self.tolerance_m, fly_tolerance_m=self.fly_tolerance_m, legs=self.legs,
                            holds=not self.closed_loop, spare_factor=SPARE_ITEMS_FACTOR)


def config_from_values(values: Mapping[str, Any]) -> MavlinkConfig:
    """Validated config from coerced parameter values (missing names take their defaults).

    :raises ValueError: a malformed URL or an invalid option, naming the value.
    """
    v = {s.name: s.default for s in MAVLINK_PARAMS} | {k: d for k, (d, _) in BOOL_PARAMS.items()} | dict(values)
    url = str(v["mavlink_url"]).strip()
    if url:
        check_url(url)
    key_file = str(v["mavlink_signing_key_file"]).strip()
    key = read_signing_key(key_file) if key_file else None  # ValueError names the file, never the key
    config = MavlinkConfig(
        url=url, mode=v["mavlink_upload"],
        origin=GeoOrigin(float(v["origin_lat"]), float(v["origin_lon"]), float(v["origin_alt"])),
        home_item=bool(v[_HOME_ITEM]), tolerance_m=float(v["mavlink_tolerance"]),
        timeout_s=float(v["mavlink_timeout"]), item_timeout_s=float(v["mavlink_item_timeout"]),
        retries=int(v["mavlink_retries"]), heartbeat_timeout_s=float(v["mavlink_heartbeat_timeout"]),
        mission=str(v["mavlink_mission"]), fly_tolerance_m=float(v["mavlink_fly_tolerance"]),
        legs=str(v["mavlink_legs"]), closed_loop=bool(v["mavlink_closed_loop"]),
        autostart=bool(v["mavlink_autostart"]), link_loss_limit_s=float(v["mavlink_link_loss_limit"]),
        resume_margin_s=float(v["mavlink_resume_margin"]),
        signing_key=key)
    MissionTransfer(None, (), heartbeat_timeout_s=config.heartbeat_timeout_s, home_item=config.home_item,
                    **config.upload_options())  # raises ValueError for a bad option
    return config


def params_yaml_block() -> str:
    """This extension's lines of ``config/planner.yaml`` (under ``ros__parameters``), with the defaults."""
    lines = ["    # --- MAVLink link: upload and flight (uav_cell_planner.ros.adapters.vehicle) ---"]
    for spec in MAVLINK_PARAMS:
        value = json.dumps(spec.default) if isinstance(spec.default, str) else repr(spec.default)
        lines += [f"    # {spec.description}", f"    {spec.name}: {value}"]
    for name, (default, description) in BOOL_PARAMS.items():
        lines += [f"    # {description}", f"    {name}: {str(default).lower()}"]
    return "\n".join(lines) + "\n"


def declare_parameters(node: Any) -> None:
    """Declare this adapter's parameters on ``node`` (with their descriptions and ranges)."""
    for spec in MAVLINK_PARAMS:
        node.declare_parameter(spec.name, spec.default, spec.descriptor())
    for name, (default, description) in BOOL_PARAMS.items():
        node.declare_parameter(name, default, ParameterDescriptor(
            description=description, type=ParameterType.PARAMETER_BOOL))


def current_values(node: Any, changed: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The coerced values of this adapter's parameters on ``node``, with ``changed`` over them."""
    values = {name: spec.coerce(node.get_parameter(name)) for name, spec in SPECS.items()}
    for name in BOOL_PARAMS:
        values[name] = node.get_parameter(name).value
    return values | dict(changed or {})


def refusal(node: Any, params: list, config: MavlinkConfig, flying: bool) -> str:
    """Why the change ``params`` (rclpy Parameters) is refused, or '' (others' parameters pass): the
    values as a whole must make a valid config, and neither the link nor ``mavlink_mission`` may change
    during a flight."""
    mine = [p for p in params if is_mine(p.name)]
    if not mine:
        return ""
    try:
        changed = {}
        for p in mine:
            if p.name in BOOL_PARAMS:
                if p.type_ != Parameter.Type.BOOL:
                    raise ScenarioError(f"parameter {p.name} must be true or false, got {p.value!r}")
                changed[p.name] = p.value
            else:
                changed[p.name] = SPECS[p.name].coerce(p)
        new = config_from_values(current_values(node, changed))
        if new.link_key != config.link_key and flying:
            raise ScenarioError(f"parameter {', '.join(p.name for p in mine)}: the MAVLink link cannot change "
                                "during a flight (it flies on this link); wait for the flight to end or "
                                "deactivate the node first")
        if new.mission != config.mission and flying:
            raise ScenarioError(f"parameter mavlink_mission: cannot change during a flight (the rests planned in "
                                f"flight are built as the flown {config.mission} mission); wait for the flight "
                                "to end or deactivate the node first")
    except (ScenarioError, ValueError) as err:
        return str(err)
    return ""
