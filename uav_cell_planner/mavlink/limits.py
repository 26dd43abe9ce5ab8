"""How fast a vehicle's waypoint controller may fly: its limits, and the S-curve kinematics they imply.

ArduCopter (and PX4's multicopter auto mode) fly each waypoint leg along a jerk-limited S-curve:
acceleration ramps at most at ``jerk``, is at most ``accel``, and the speed at most ``speed``.
From rest to speed v that takes :func:`accel_time` and covers :func:`accel_distance`.

Parameters read from the vehicle (:func:`read_limits`; the table is each
:class:`~.autopilot.Autopilot`'s ``limit_params``):

============== ================= ===================== ========================
limit          ArduCopter        PX4                   unit on the wire
============== ================= ===================== ========================
speed          WPNAV_SPEED       MPC_XY_VEL_MAX        cm/s (ArduPilot), m/s
accel          WPNAV_ACCEL       MPC_ACC_HOR           cm/s^2 (ArduPilot), m/s^2
jerk           WPNAV_JERK        MPC_JERK_AUTO         m/s^3
lean angle     ANGLE_MAX         MPC_TILTMAX_AIR       cdeg (ArduPilot), deg
waypoint radius WPNAV_RADIUS     NAV_ACC_RAD           cm (ArduPilot), m
============== ================= ===================== ========================
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .autopilot import AUTOPILOT_ARDUPILOT, AUTOPILOT_PX4, autopilot_for

__all__ = ["AUTOPILOT_ARDUPILOT", "AUTOPILOT_PX4", "GRAVITY", "VehicleLimits", "accel_time", "read_limits"]
#: Standard gravity, m/s^2.
GRAVITY = 9.80665


@dataclass(frozen=True)
class VehicleLimits:
    """Limits of a vehicle's waypoint controller, SI units.

    :param speed_mps: horizontal waypoint speed limit, m/s.
    :param accel_mps2: horizontal waypoint acceleration, m/s^2.
    :param jerk_mps3: horizontal jerk, m/s^3.
    :param angle_max_deg: maximum lean angle, deg.
    :param wp_radius_m: waypoint acceptance radius, m.
    :param source: where they came from, e.g. ``ArduPilot parameters``.
    :param names: the vehicle's parameter name of each limit (for messages).
    """

    speed_mps: float = 17.7
    accel_mps2: float = 2.5
    jerk_mps3: float = 1.0
    angle_max_deg: float = 30.0
    wp_radius_m: float = 2.0
    source: str = "defaults"
    names: tuple[tuple[str, str], ...] = (("speed", "WPNAV_SPEED"), ("accel", "WPNAV_ACCEL"),
                                          ("jerk", "WPNAV_JERK"), ("angle", "ANGLE_MAX"),
                                          ("radius", "WPNAV_RADIUS"))

    def __post_init__(self) -> None:
        for name in ("speed_mps", "accel_mps2", "jerk_mps3", "wp_radius_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"vehicle limit {name} must be > 0, got {value!r}")

    def name(self, limit: str) -> str:
        """The vehicle parameter behind ``limit`` (``speed``, ``accel``, ``jerk``, ``angle``, ``radius``)."""
        return dict(self.names).get(limit, limit)

    @property
    def lean_accel_mps2(self) -> float:
        """Horizontal acceleration the lean-angle limit allows, m/s^2 (``g tan(angle)``)."""
        return GRAVITY * math.tan(math.radians(min(self.angle_max_deg, 89.0)))

    def accel_time(self, speed_mps: float) -> float:
        """s from rest to ``speed_mps`` (or back) along the S-curve."""
        return accel_time(speed_mps, self.accel_mps2, self.jerk_mps3)

    def accel_distance(self, speed_mps: float) -> float:
        """m covered from rest to ``speed_mps`` along the S-curve (``v t / 2``: the profile is symmetric)."""
        return 0.5 * speed_mps * self.accel_time(speed_mps)

    def to_dict(self) -> dict[str, Any]:
        return {"speed_mps": self.speed_mps, "accel_mps2": self.accel_mps2, "jerk_mps3": self.jerk_mps3,
                "angle_max_deg": self.angle_max_deg, "wp_radius_m": self.wp_radius_m, "source": self.source}


def accel_time(delta_v_mps: float, accel_mps2: float, jerk_mps3: float) -> float:
    """Time, s, of a jerk-limited change of speed by ``delta_v_mps`` (from and to zero acceleration).

    With a = accel, j = jerk: ``dv / a + a / j`` when the acceleration limit is reached
    (``dv >= a^2 / j``), else ``2 sqrt(dv / j)``.
    """
    dv = abs(delta_v_mps)
    if dv >= accel_mps2 ** 2 / jerk_mps3:
        return dv / accel_mps2 + accel_mps2 / jerk_mps3
    return 2.0 * math.sqrt(dv / jerk_mps3)


def read_limits(link: Any, autopilot: int) -> VehicleLimits:
    """Read the waypoint limits of the vehicle on ``link`` (a :class:`~.link.VehicleLink`): the
    parameters its :class:`~.autopilot.Autopilot` names (``limit_params``).

    :param autopilot: MAV_AUTOPILOT of the vehicle (ArduPilot or PX4).
    :raises LinkError: a parameter was not reported.
    :raises ValueError: an unsupported autopilot or a non-positive limit.
    """
    found = autopilot_for(autopilot)
    if found is None:
        raise ValueError(f"reading waypoint limits needs ArduPilot or PX4, the vehicle reports MAV_AUTOPILOT {autopilot}")
    source = "ArduPilot parameters" if found.mav_autopilot == AUTOPILOT_ARDUPILOT else f"{found.name} parameters"
    table = found.limit_params
    values = {key: link.read_param(param) * scale for key, param, scale in table}
    return VehicleLimits(speed_mps=values["speed"], accel_mps2=values["accel"], jerk_mps3=values["jerk"],
                         angle_max_deg=values["angle"], wp_radius_m=values["radius"], source=source,
                         names=tuple((key, param) for key, param, _ in table))
