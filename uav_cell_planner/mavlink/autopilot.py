"""What differs between the autopilots this package flies: ArduCopter and PX4, in one place.

An :class:`Autopilot` is chosen from the vehicle's HEARTBEAT (``autopilot`` field,
:func:`autopilot_for`); :mod:`.flight`, :mod:`.session`, :mod:`.build` and :mod:`.limits` ask it
instead of knowing a firmware. Each fact below was measured on the SITL of that autopilot
(ArduCopter V4.7.0-dev, PX4 v1.15.2 SIH; ``doc/mavlink.md``, "SITL"):

================== =============================== =========================================
                   ArduCopter                      PX4
================== =============================== =========================================
modes              ``custom_mode`` = mode number   ``main << 16 | sub << 24``
take-off           GUIDED, arm, NAV_TAKEOFF (rel.) arm (AUTO.LOITER), NAV_TAKEOFF (AMSL)
to the run-up      SET_POSITION_TARGET (GUIDED)    DO_REPOSITION (AUTO.LOITER), NaN altitude
start              SET_MISSION_CURRENT 1, AUTO     SET_MISSION_CURRENT 0, AUTO.MISSION
pause / continue   DO_PAUSE_CONTINUE (stays AUTO)  AUTO.LOITER / AUTO.MISSION (mode changes)
home item          item 0 (the vehicle owns it)    none: item 0 is the first real item
mission items      all this package builds         no NAV_SPLINE_WAYPOINT, DO_PAUSE_CONTINUE,
                                                   CONDITION_YAW (MAV_MISSION_UNSUPPORTED)
legs               splines for a smoothed plan     straight waypoint legs
before an upload   cleared (a rejected upload      not cleared: an upload is atomic, a
                   then leaves it empty)           rejected one keeps the previous mission
in-flight rewrite  MISSION_WRITE_PARTIAL_LIST,     full list (PX4 has no partial write), no
                   changed items only              item marked current: it keeps its seq; its
                                                   first waypoint moved to the vehicle
================== =============================== =========================================

Both re-send MISSION_ITEM_REACHED (PX4 about once per simulated second for the last item):
:meth:`~.link.VehicleLink` keeps the first report of each seq (``Telemetry.reached``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Mapping, Sequence

from pymavlink.dialects.v20 import common as mavlink

from .mission import MissionItem

#: MAV_AUTOPILOT values.
AUTOPILOT_ARDUPILOT = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA  # 3
AUTOPILOT_PX4 = mavlink.MAV_AUTOPILOT_PX4  # 12

#: ArduCopter custom modes (``HEARTBEAT.custom_mode``) that this package uses.
COPTER_MODES = {"STABILIZE": 0, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6, "LAND": 9, "BRAKE": 17}
#: PX4 main modes and AUTO sub-modes (``custom_mode = main << 16 | sub << 24``).
PX4_MAIN_MODES = {"MANUAL": 1, "ALTCTL": 2, "POSCTL": 3, "AUTO": 4, "ACRO": 5, "OFFBOARD": 6, "STABILIZED": 7}
PX4_AUTO_MODES = {"READY": 1, "TAKEOFF": 2, "LOITER": 3, "MISSION": 4, "RTL": 5, "LAND": 6}


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """PX4's ``custom_mode`` of main mode ``main`` and sub-mode ``sub``."""
    return (main << 16) | (sub << 24)


PX4_MODES = {**{name: px4_custom_mode(main) for name, main in PX4_MAIN_MODES.items() if name != "AUTO"},
             **{f"AUTO.{name}": px4_custom_mode(PX4_MAIN_MODES["AUTO"], sub) for name, sub in PX4_AUTO_MODES.items()}}


def _command_names(commands: Sequence[int]) -> dict[int, str]:
    return {c: mavlink.enums["MAV_CMD"][c].name for c in commands}


@dataclass(frozen=True)
class Autopilot:
    """One autopilot's conventions (see the module docstring); compare instances by ``name``.

    :param name: ``ArduCopter`` or ``PX4``.
    :param mav_autopilot: its MAV_AUTOPILOT value.
    :param modes: mode name -> ``custom_mode``.
    :param roles: what this package calls a mode -> the autopilot's mode name: ``prepare`` (armed
        and taking off), ``mission`` (flying the mission), ``hold`` (holding position).
    :param home_item: item 0 of a mission is home.
    :param rejected: MAV_CMD -> name of the mission items the autopilot rejects.
    :param legs: the leg kinds (:data:`~.flyable.LEG_KINDS`) it flies.
    :param limit_params: ``(limit, parameter, scale to SI)`` of :func:`~.limits.read_limits`.
    :param clear_first: a mission is cleared before it is uploaded (ArduCopter: its upload writes
        item by item, and a shorter mission would leave the old tail).
    :param partial_write: it takes MISSION_WRITE_PARTIAL_LIST (a rest written in flight, changed items only).
    :param pause_by_command: DO_PAUSE_CONTINUE as a command holds and continues the mission (else: modes).
    :param takeoff_amsl: NAV_TAKEOFF's param7 is an altitude above mean sea level (else above home).
    :param goto_by_reposition: the run-up point is flown to by MAV_CMD_DO_REPOSITION (COMMAND_INT,
        AMSL, NaN altitude: keep the height) in the hold mode; else by SET_POSITION_TARGET_GLOBAL_INT
        in the ``prepare`` mode.
    :param blend_corners: straight legs get the acceptance radius (param2) that turns each corner at
        the planned speed (:func:`~.flyable.blend_radii`; PX4 slows at a waypoint to what its radius
        allows, turning with MPC_ACC_HOR scaled by MPC_XY_TRAJ_P, default 0.5: ``turn_accel_scale``).
    :param turn_accel_scale: fraction of the waypoint acceleration the vehicle turns a corner with.
    :param min_speed_mps: the lowest DO_CHANGE_SPEED the loop sends, m/s (PX4 takes a speed <= 0 as
        "back to the default cruise speed", MPC_XY_CRUISE; ArduCopter ignores one below 10 cm/s,
        ``WPNAV_WP_SPEED_MIN_CMS``, and keeps the speed it had: a vehicle ahead of the plan was not
        slowed at all, measured on SITL: 8 s and 110 m ahead to the goal).
    :param spline_accel_scale: fraction of the waypoint acceleration a spline leg speeds up with
        (ArduCopter's SplineCurve: TANGENTIAL_ACCEL_SCALER 0.5), which also ends each spline leg at
        its own DO_CHANGE_SPEED (the next leg's origin speed is set with it): the items of spline
        legs are timed for it (:func:`~.flyable.spline_item_speeds`); 0: no splines.
    :param restarts_on_write: any mission write in its mission mode restarts the leg it flies from its
        stopping point, whatever the write changes (ArduCopter 4.7-dev, measured on SITL: also when the
        one item written is unchanged and behind the vehicle; about 4 s lost at 10 m/s), so a rest
        written in flight keeps no waypoint beyond the one the vehicle flies to
        (:func:`~uav_cell_planner.core.replan_state.earliest_switch_s`), and its write waits until the
        vehicle is clear of that one (:mod:`~.restart_gate`).
    :param cuts_legs: a rest written in flight may begin on the leg the vehicle flies, moving that leg's
        waypoint to where the rest begins (:func:`~.flyable.continue_mission` with ``cut_leg``): the
        vehicle flies to the item at the seq it flies to as it is after the write (ArduCopter, restarting
        the leg). Not PX4: its whole-list upload took 5-12 s of wall time in some SITL runs (25-60 s of the
        flight at 5x), so its rest keeps the next two waypoints as the upload's margin; whether PX4 flies a
        moved waypoint it flies to smoothly (its mission update resets the setpoint triplet from the
        current item) was not measured.
    """

    name: str
    mav_autopilot: int
    modes: Mapping[str, int]
    roles: Mapping[str, str]
    home_item: bool
    rejected: Mapping[int, str]
    legs: tuple[str, ...]
    limit_params: tuple[tuple[str, str, float], ...]
    clear_first: bool
    partial_write: bool
    pause_by_command: bool
    takeoff_amsl: bool
    goto_by_reposition: bool
    blend_corners: bool
    turn_accel_scale: float
    min_speed_mps: float
    spline_accel_scale: float = 0.0
    restarts_on_write: bool = False
    cuts_legs: bool = False

    @property
    def restart_speed_up_scale(self) -> float:
        """Fraction of the waypoint acceleration a restarted leg speeds back up with (its spline legs',
        :attr:`spline_accel_scale`, where it flies splines; else all of it): :mod:`~.restart_gate`."""
        return self.spline_accel_scale or 1.0

    @property
    def first_seq(self) -> int:
        """Seq of the first item of a mission that is ours (after home, if there is one)."""
        return 1 if self.home_item else 0

    # ----- modes ---------------------------------------------------------------------------
    def custom_mode(self, role_or_name: str) -> int:
        """``custom_mode`` of a role (``prepare``, ``mission``, ``hold``) or mode name."""
        return self.modes[self.roles.get(role_or_name, role_or_name)]

    def mode_name(self, custom_mode: int) -> str:
        """The autopilot's name of ``custom_mode`` (e.g. ``AUTO``, ``AUTO.MISSION``), or ``MODE <n>``."""
        for name, value in self.modes.items():
            if value == custom_mode:
                return name
        return f"MODE {custom_mode}"

    def set_mode_params(self, role_or_name: str) -> tuple[float, ...]:
        """The params of MAV_CMD_DO_SET_MODE that switch to ``role_or_name``."""
        mode = self.custom_mode(role_or_name)
        if self.mav_autopilot == AUTOPILOT_PX4:
            return (float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float((mode >> 16) & 0xFF),
                    float((mode >> 24) & 0xFF))
        return (float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(mode))

    def in_mission(self, custom_mode: int, holding: bool) -> bool:
        """The vehicle flies the mission: in its mission mode, or (``holding``: paused by the loop, or
        just continued) in its hold mode when pausing is a mode change."""
        if custom_mode == self.custom_mode("mission"):
            return True
        return holding and not self.pause_by_command and custom_mode == self.custom_mode("hold")

    # ----- missions ------------------------------------------------------------------------
    def leg_kind(self, legs: str) -> str:
        """The leg kind to build for a request of ``legs``: ``auto`` becomes this autopilot's only
        kind where it flies one; another kind is kept (and refused by :meth:`refusal` if rejected)."""
        return self.legs[0] if legs == "auto" and len(self.legs) == 1 else legs

    def refusal(self, items: Sequence[MissionItem]) -> str | None:
        """Why the autopilot would reject ``items`` (naming the first rejected item), or None."""
        for item in items:
            if item.command in self.rejected:
                return (f"{self.name} rejects {self.rejected[item.command]} (item {item.seq}) with "
                        "MAV_MISSION_UNSUPPORTED" + (": fly straight legs (--legs waypoint)"
                                                     if item.command == mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT else ""))
        return None

    def rewrite_items(self, items: Sequence[MissionItem], vehicle_e7: tuple[int, int] | None) -> list[MissionItem]:
        """Items of a rest written in flight as the autopilot must receive them (``vehicle_e7``: where
        the vehicle is, lat/lon in degrees * 1e7, or None if unknown).

        With a partial write (ArduCopter) they are the rest's own. PX4 gets the whole list: no item
        may be marked current (PX4 jumps to a current item of a new mission; with none it keeps the
        seq it flies), and its first waypoint (the run-up point, flown already and never again) is
        moved to where the vehicle is: PX4 checks every mission it gets against the distance from
        the vehicle to its first waypoint (MIS_DIST_1WP, 900 m; measured: a rest written 1231 m
        from the run-up point was refused in flight, "First waypoint too far away", and PX4 loitered)."""
        if self.partial_write:
            return list(items)
        out = [replace(it, current=0) for it in items]
        first = next((i for i, it in enumerate(out) if it.frame != mavlink.MAV_FRAME_MISSION), None)
        if first is not None and vehicle_e7 is not None:
            out[first] = replace(out[first], x=int(vehicle_e7[0]), y=int(vehicle_e7[1]))
        return out

    def takeoff_params(self, height_m: float, home_amsl_m: float) -> tuple[float, ...]:
        """MAV_CMD_NAV_TAKEOFF's params for a take-off to ``height_m`` above home: param7 above home
        (ArduCopter), or AMSL with yaw and position NaN, "as now" (PX4), m."""
        if self.takeoff_amsl:
            return (0.0, 0.0, 0.0, math.nan, math.nan, math.nan, home_amsl_m + height_m)
        return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, height_m)


ARDUCOPTER = Autopilot(
    name="ArduCopter", mav_autopilot=AUTOPILOT_ARDUPILOT, modes=COPTER_MODES,
    roles={"prepare": "GUIDED", "mission": "AUTO", "hold": "LOITER"}, home_item=True, rejected={},
    legs=("auto", "spline", "waypoint"),
    limit_params=(("speed", "WPNAV_SPEED", 0.01), ("accel", "WPNAV_ACCEL", 0.01), ("jerk", "WPNAV_JERK", 1.0),
                  ("angle", "ANGLE_MAX", 0.01), ("radius", "WPNAV_RADIUS", 0.01)),
    clear_first=True, partial_write=True, pause_by_command=True, takeoff_amsl=False,
    goto_by_reposition=False, blend_corners=False, turn_accel_scale=1.0,
    min_speed_mps=0.15, spline_accel_scale=0.5, restarts_on_write=True, cuts_legs=True)

PX4 = Autopilot(
    name="PX4", mav_autopilot=AUTOPILOT_PX4, modes=PX4_MODES,
    roles={"prepare": "AUTO.LOITER", "mission": "AUTO.MISSION", "hold": "AUTO.LOITER"}, home_item=False,
    rejected=_command_names((mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT, mavlink.MAV_CMD_DO_PAUSE_CONTINUE,
                             mavlink.MAV_CMD_CONDITION_YAW)),
    legs=("waypoint",),
    limit_params=(("speed", "MPC_XY_VEL_MAX", 1.0), ("accel", "MPC_ACC_HOR", 1.0), ("jerk", "MPC_JERK_AUTO", 1.0),
                  ("angle", "MPC_TILTMAX_AIR", 1.0), ("radius", "NAV_ACC_RAD", 1.0)),
    clear_first=False, partial_write=False, pause_by_command=False, takeoff_amsl=True,
    goto_by_reposition=True, blend_corners=True, turn_accel_scale=0.5,
    min_speed_mps=0.1)

AUTOPILOTS = {AUTOPILOT_ARDUPILOT: ARDUCOPTER, AUTOPILOT_PX4: PX4}


def autopilot_for(mav_autopilot: int) -> Autopilot | None:
    """The :class:`Autopilot` of a HEARTBEAT's ``autopilot`` field, or None for one this package does not know."""
    return AUTOPILOTS.get(mav_autopilot)


def known_autopilot(mav_autopilot: int) -> Autopilot:
    """:func:`autopilot_for`, or ValueError naming the MAV_AUTOPILOT heard."""
    found = autopilot_for(mav_autopilot)
    if found is None:
        entry = mavlink.enums["MAV_AUTOPILOT"].get(mav_autopilot)
        raise ValueError(f"this needs ArduPilot or PX4, the vehicle reports "
                         f"{entry.name if entry is not None else f'MAV_AUTOPILOT {mav_autopilot}'}")
    return found


def mode_name(mav_autopilot: int, custom_mode: int) -> str:
    """The mode name of ``custom_mode`` for the autopilot (ArduCopter's numbering for an unknown one)."""
    return (autopilot_for(mav_autopilot) or ARDUCOPTER).mode_name(custom_mode)


__all__ = ["ARDUCOPTER", "AUTOPILOTS", "AUTOPILOT_ARDUPILOT", "AUTOPILOT_PX4", "Autopilot", "COPTER_MODES", "PX4",
           "PX4_MODES", "autopilot_for", "known_autopilot", "mode_name", "px4_custom_mode"]
