"""The autopilot abstraction (mavlink/autopilot.py): mode encodings both ways, the items each
autopilot rejects and the refusal naming them, how a rest is written, the take-off parameters,
the limit parameters, and the acceptance radii of PX4's straight legs. Pure: no vehicle."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from uav_cell_planner.mavlink.autopilot import (ARDUCOPTER, PX4, PX4_MODES, autopilot_for, known_autopilot, mode_name,
                                                px4_custom_mode)
from uav_cell_planner.mavlink.flyable import blend_radii
from uav_cell_planner.mavlink.link import COPTER_MODES, Telemetry
from uav_cell_planner.mavlink.mission import MissionItem


def _item(seq: int, command: int, current: int = 0) -> MissionItem:
    return MissionItem(seq=seq, frame=3, command=command, current=current, autocontinue=1, param1=0.0, param2=0.0,
                       param3=0.0, param4=0.0, x=1, y=2, z=120.0, mission_type=0)


def test_autopilot_is_chosen_from_the_heartbeat() -> None:
    assert autopilot_for(mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA) is ARDUCOPTER
    assert autopilot_for(mavlink.MAV_AUTOPILOT_PX4) is PX4
    assert autopilot_for(mavlink.MAV_AUTOPILOT_GENERIC) is None
    with pytest.raises(ValueError, match="MAV_AUTOPILOT_GENERIC"):
        known_autopilot(mavlink.MAV_AUTOPILOT_GENERIC)


def test_px4_modes_encode_main_and_sub_mode() -> None:
    assert px4_custom_mode(4, 4) == (4 << 16) | (4 << 24) == PX4_MODES["AUTO.MISSION"]
    assert PX4_MODES["AUTO.LOITER"] == 0x03040000 and PX4_MODES["POSCTL"] == 0x00030000
    assert PX4.set_mode_params("mission") == (1.0, 4.0, 4.0)  # base mode custom, main AUTO, sub MISSION
    assert PX4.set_mode_params("hold") == (1.0, 4.0, 3.0)
    assert ARDUCOPTER.set_mode_params("mission") == (1.0, 3.0)
    assert ARDUCOPTER.set_mode_params("GUIDED") == (1.0, 4.0)


def test_modes_decode_in_the_autopilots_own_terms() -> None:
    assert PX4.mode_name(PX4_MODES["AUTO.MISSION"]) == "AUTO.MISSION"
    assert ARDUCOPTER.mode_name(COPTER_MODES["LOITER"]) == "LOITER"
    assert PX4.mode_name(12345) == "MODE 12345"
    px4 = Telemetry(autopilot=mavlink.MAV_AUTOPILOT_PX4, custom_mode=PX4_MODES["AUTO.LOITER"])
    assert px4.mode_name == "AUTO.LOITER"  # what a flight error message says
    copter = Telemetry(autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, custom_mode=3)
    assert copter.mode_name == "AUTO" and mode_name(-1, 5) == "LOITER"


def test_holding_counts_as_the_mission_only_where_a_pause_is_a_mode() -> None:
    hold, mission = PX4.custom_mode("hold"), PX4.custom_mode("mission")
    assert PX4.in_mission(mission, holding=False) and PX4.in_mission(hold, holding=True)
    assert not PX4.in_mission(hold, holding=False)
    assert not ARDUCOPTER.in_mission(COPTER_MODES["LOITER"], holding=True)  # DO_PAUSE_CONTINUE stays in AUTO
    assert ARDUCOPTER.in_mission(COPTER_MODES["AUTO"], holding=False)


def test_px4_refuses_by_name_the_items_it_rejects() -> None:
    good = [_item(0, mavlink.MAV_CMD_NAV_WAYPOINT), _item(1, mavlink.MAV_CMD_DO_CHANGE_SPEED)]
    assert PX4.refusal(good) is None and ARDUCOPTER.refusal(good) is None
    spline = good + [_item(2, mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT)]
    why = PX4.refusal(spline)
    assert why is not None and "PX4 rejects MAV_CMD_NAV_SPLINE_WAYPOINT (item 2)" in why and "--legs waypoint" in why
    assert ARDUCOPTER.refusal(spline) is None
    for command, name in ((mavlink.MAV_CMD_DO_PAUSE_CONTINUE, "MAV_CMD_DO_PAUSE_CONTINUE"),
                          (mavlink.MAV_CMD_CONDITION_YAW, "MAV_CMD_CONDITION_YAW")):
        assert name in (PX4.refusal(good + [_item(2, command)]) or "")


def test_mission_form_per_autopilot() -> None:
    assert PX4.leg_kind("auto") == "waypoint" and PX4.leg_kind("spline") == "spline"  # then refused by name
    assert ARDUCOPTER.leg_kind("auto") == "auto"
    assert PX4.first_seq == 0 and not PX4.home_item and ARDUCOPTER.first_seq == 1 and ARDUCOPTER.home_item
    assert ARDUCOPTER.clear_first and not PX4.clear_first  # PX4's upload is atomic: never cleared first


def test_a_rest_goes_to_px4_whole_with_no_item_current_and_its_first_waypoint_near() -> None:
    items = [_item(0, 16, current=1), _item(1, mavlink.MAV_CMD_DO_CHANGE_SPEED), _item(2, 16), _item(3, 16)]
    items[1] = replace(items[1], frame=mavlink.MAV_FRAME_MISSION)
    sent = PX4.rewrite_items(items, (450000000, -730000000))
    assert [it.current for it in sent] == [0, 0, 0, 0]  # PX4 would jump to a current item
    assert (sent[0].x, sent[0].y, sent[0].z) == (450000000, -730000000, 120.0)  # where the vehicle is: MIS_DIST_1WP
    assert PX4.rewrite_items(items, None)[0].x == items[0].x
    assert sent[1:] == [replace(it, current=0) for it in items[1:]]
    assert ARDUCOPTER.rewrite_items(items, (1, 2)) == items and ARDUCOPTER.partial_write and not PX4.partial_write


def test_takeoff_altitude_is_amsl_on_px4() -> None:
    assert PX4.takeoff_params(120.0, 32.34)[6] == pytest.approx(152.34)
    assert all(math.isnan(p) for p in PX4.takeoff_params(120.0, 32.34)[3:6])
    assert ARDUCOPTER.takeoff_params(120.0, 584.0) == (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 120.0)


def test_limit_parameters_per_autopilot() -> None:
    assert [name for _, name, _ in PX4.limit_params] == ["MPC_XY_VEL_MAX", "MPC_ACC_HOR", "MPC_JERK_AUTO",
                                                          "MPC_TILTMAX_AIR", "NAV_ACC_RAD"]
    assert dict((k, scale) for k, _, scale in ARDUCOPTER.limit_params)["speed"] == 0.01  # cm/s


def test_blend_radii_turn_at_speed_and_never_shrink() -> None:
    """A 30-degree corner at 10 m/s with 1.5 m/s^2: d = v^2 tan(15 deg) / a = 17.9 m; the straight
    waypoint after it keeps that radius (PX4 would fly back to the corner otherwise)."""
    xy = np.array([[0.0, 0.0], [200.0, 0.0], [200.0 + 200 * math.cos(math.radians(30)), 100.0],
                   [600.0, 100.0 + 0.0]])
    xy[3] = xy[2] + (xy[2] - xy[1]) / np.hypot(*(xy[2] - xy[1])) * 200.0  # straight on
    t = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T) / 10.0)])
    r = blend_radii(t, xy, 1.5)
    assert r[1] == pytest.approx(100.0 * math.tan(math.radians(15)) / 1.5, rel=1e-3)
    assert r[2] == pytest.approx(r[1]) and r[0] == 2.0
    assert np.all(np.diff(r) >= 0)
    short = blend_radii(np.array([0.0, 1.0, 2.0]), np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]), 1.5)
    assert short[1] == pytest.approx(5.0)  # at most half the shorter leg



def test_the_loop_never_sends_a_speed_the_autopilot_ignores() -> None:
    """ArduCopter ignores a DO_CHANGE_SPEED below WPNAV_WP_SPEED_MIN_CMS (10 cm/s: ``set_speed_NE_cms``) and
    keeps the speed it had, so the loop's floor of 5 cm/s never slowed a vehicle that was ahead (measured on
    SITL: 8 s and 110 m ahead to the goal); PX4 takes <= 0 as its cruise speed. Every floor is above both."""
    from uav_cell_planner.mavlink.autopilot import ARDUCOPTER, PX4
    assert ARDUCOPTER.min_speed_mps >= 0.1 + 1e-3 and PX4.min_speed_mps > 0.0
