"""QGroundControl .plan files: items, frames, parameters (NaN as null) and home survive a round trip;
the file has the fields QGC reads; QGC's own files read; bad files and unwritable missions are named."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from mavlink_peers import free_port, same_items
from uav_cell_planner.core import DEFAULT_MISSION, Mission, Planner, Scenario, random_layout
from uav_cell_planner.mavlink.geodesy import DEFAULT_ORIGIN, GeoOrigin
from uav_cell_planner.mavlink.mission import (MAV_CMD_DO_CHANGE_SPEED, MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL,
                                              MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, MAV_FRAME_MISSION, MissionItem,
                                              mission_from_plan)
from uav_cell_planner.mavlink.qgc_plan import (FIRMWARE_ARDUPILOT, FIRMWARE_PX4, MAV_CMD_DO_JUMP, format_plan,
                                               parse_plan, plan_document, read_plan, write_plan)
from uav_cell_planner.scenario_file import save_scenario

ORIGIN = GeoOrigin(47.3977, 8.5456, 488.0)
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3


@pytest.fixture(scope="module")
def plan():
    m = Mission()
    return Planner(m, random_layout(1, 4, 100, m.area)).plan("pf")


@pytest.fixture(scope="module", params=[True, False], ids=["ardupilot-home-item", "px4-no-home-item"])
def built(request, plan):
    return mission_from_plan(plan, ORIGIN, home_item=request.param)


def test_round_trip_is_exact(tmp_path, built):
    back = read_plan(write_plan(tmp_path / "m.plan", built))
    assert same_items(back.items, built.items)
    assert back.home_item == built.home_item
    assert back.firmware_type == (FIRMWARE_ARDUPILOT if built.home_item else FIRMWARE_PX4)
    assert any(math.isnan(it.param4) for it in back.items)  # the waypoints' yaw: NaN went through null


def test_home_is_item_0_or_the_start_on_the_ground(tmp_path, built):
    back = read_plan(write_plan(tmp_path / "m.plan", built))
    if built.home_item:
        home = built.items[0]
        assert back.home == (home.x / 1e7, home.y / 1e7, home.z)
    else:
        lat, lon, alt = back.home  # the plan starts at map (0, 0), the origin
        assert lat == pytest.approx(ORIGIN.lat_deg, abs=1e-9) and lon == pytest.approx(ORIGIN.lon_deg, abs=1e-9)
        assert alt == pytest.approx(ORIGIN.alt_m, abs=1e-6)


def test_file_has_the_fields_qgc_reads(tmp_path, built):
    text = write_plan(tmp_path / "m.plan", built).read_text()
    assert "NaN" not in text and "null" in text  # strict JSON: QGC reads null as NaN
    doc = json.loads(text)
    assert doc["fileType"] == "Plan" and doc["version"] == 1 and doc["groundStation"]
    assert doc["geoFence"] == {"version": 2, "circles": [], "polygons": []}
    assert doc["rallyPoints"] == {"version": 2, "points": []}
    mission = doc["mission"]
    assert mission["version"] == 2 and mission["vehicleType"] == 2
    assert mission["firmwareType"] == (3 if built.home_item else 12)
    flown = built.items[1:] if built.home_item else built.items
    items = mission["items"]
    assert len(items) == len(flown)
    assert [it["doJumpId"] for it in items] == list(range(1, len(flown) + 1))  # QGC numbers home 0, items from 1
    for obj, item in zip(items, flown):
        assert set(obj) == {"type", "autoContinue", "command", "doJumpId", "frame", "params"}
        assert obj["type"] == "SimpleItem" and obj["autoContinue"] is True and len(obj["params"]) == 7
        assert obj["command"] == item.command
        if item.command == MAV_CMD_NAV_WAYPOINT:
            assert obj["frame"] == MAV_FRAME_GLOBAL_RELATIVE_ALT  # the float frame: the file carries degrees
            assert obj["params"][0] == item.param1 and obj["params"][3] is None
            assert obj["params"][4:] == [item.x / 1e7, item.y / 1e7, item.z]
        else:
            assert obj["frame"] == MAV_FRAME_MISSION and obj["params"][1] == item.param2
    first_speed = next(it.param2 for it in built.items if it.command == MAV_CMD_DO_CHANGE_SPEED)
    assert mission["cruiseSpeed"] == mission["hoverSpeed"] == first_speed == built.leg_speed_mps[0]
    assert mission["plannedHomePosition"] == list(read_plan(tmp_path / "m.plan").home)


def _item(seq: int, command: int, frame: int, p: tuple, x: int = 0, y: int = 0, z: float = 0.0) -> MissionItem:
    return MissionItem(seq=seq, frame=frame, command=command, current=int(seq == 0), autocontinue=1,
                       param1=p[0], param2=p[1], param3=p[2], param4=p[3], x=x, y=y, z=z)


@pytest.mark.parametrize("home_item", [True, False])
def test_hand_made_items_with_nan_ints_and_a_do_jump_round_trip(home_item):
    nan = math.nan
    items = [_item(0, MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL, (0, 0, 0, 0), -353632620, 1491652370, 584.0)] \
        if home_item else []
    first = len(items)
    items += [
        _item(first, MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, (2.5, nan, nan, nan),
              -353632000, 1491650000, nan),
        _item(first + 1, MAV_CMD_DO_CHANGE_SPEED, MAV_FRAME_MISSION, (1, 7.25, -1, 0)),
        _item(first + 2, 31000, MAV_FRAME_MISSION, (1e-3, -2, 3, 4), x=-17, y=2**31 - 1, z=-0.5),  # ints kept
        _item(first + 3, MAV_CMD_DO_JUMP, MAV_FRAME_MISSION, (first + 1, 3, 0, 0)),  # back to the speed item
    ]
    home = None if home_item else (-35.0, 149.0, 600.0)
    doc = plan_document(items, home_item=home_item, home=home)
    jump = doc["mission"]["items"][-1]
    assert jump["params"][0] == 2  # QGC names the target by its doJumpId, not by the vehicle's seq
    back = parse_plan(format_plan(items, home_item=home_item, home=home))
    assert same_items(back.items, items)
    assert back.home == ((-35.363262, 149.165237, 584.0) if home_item else home)
    assert doc["mission"]["cruiseSpeed"] == 7.25


def test_a_file_written_by_qgc_reads_as_mission_items():
    """QGC's own layout: extra keys, globalPlanAltitudeMode, float frame 3, PX4 (no home item)."""
    text = json.dumps({
        "fileType": "Plan", "groundStation": "QGroundControl", "version": 1,
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "rallyPoints": {"points": [], "version": 2},
        "mission": {
            "cruiseSpeed": 15, "firmwareType": 12, "globalPlanAltitudeMode": 1, "hoverSpeed": 5,
            "plannedHomePosition": [47.3977419, 8.5455939, 488.1], "vehicleType": 2, "version": 2,
            "items": [
                {"AMSLAltAboveTerrain": None, "Altitude": 50, "AltitudeMode": 1, "autoContinue": True,
                 "command": 22, "doJumpId": 1, "frame": 3, "params": [0, 0, 0, None, 47.3977419, 8.5455939, 50],
                 "type": "SimpleItem"},
                {"AMSLAltAboveTerrain": None, "Altitude": 50, "AltitudeMode": 1, "autoContinue": True,
                 "command": 16, "doJumpId": 2, "frame": 3, "params": [0, 0, 0, None, 47.3987, 8.5465, 50],
                 "type": "SimpleItem"},
            ],
        },
    })
    back = parse_plan(text, "qgc.plan")
    assert not back.home_item and back.home == (47.3977419, 8.5455939, 488.1)
    assert [it.seq for it in back.items] == [0, 1] and [it.current for it in back.items] == [1, 0]
    assert [it.command for it in back.items] == [22, 16]
    assert all(it.frame == MAV_FRAME_GLOBAL_RELATIVE_ALT_INT for it in back.items)
    assert (back.items[1].x, back.items[1].y, back.items[1].z) == (473987000, 85465000, 50.0)
    assert math.isnan(back.items[0].param4) and back.cruise_speed_mps == 15.0


def _doc(**mission_changes) -> dict:
    items = [_item(0, MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL, (0, 0, 0, 0), 1, 2, 3.0),
             _item(1, MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, (0, 0, 0, 0), 1, 2, 3.0)]
    doc = plan_document(items)
    doc["mission"].update(mission_changes)
    return doc


@pytest.mark.parametrize("doc, word", [
    ("{not json", "not JSON"),
    ({"fileType": "Mission", "version": 1}, "fileType must be 'Plan', got 'Mission'"),
    (dict(_doc(), version=2), "version must be 1, got 2"),
    (_doc(version=1), "mission.version must be 2, got 1"),
    (_doc(plannedHomePosition=[1.0, 2.0]), r"plannedHomePosition: expected \[lat, lon, alt\]"),
    (_doc(firmwareType="px4"), "firmwareType: expected int, got 'px4'"),
    (_doc(items=[{"type": "ComplexItem", "complexItemType": "survey"}]), r"items\[0\]: only SimpleItem .*survey"),
    (_doc(items=[{"type": "SimpleItem", "autoContinue": True, "command": 16, "frame": 3, "params": [0] * 6}]),
     r"items\[0\].params: expected 7 values, got 6"),
    (_doc(items=[{"type": "SimpleItem", "autoContinue": True, "command": 16, "frame": 3,
                  "params": [0, "north", 0, 0, 1, 2, 3]}]), r"items\[0\].params\[1\]: expected a number or null"),
    (_doc(items=[{"type": "SimpleItem", "autoContinue": 1, "command": 16, "frame": 3, "params": [0] * 7}]),
     r"items\[0\].autoContinue: expected bool, got 1"),
    (_doc(items=[{"type": "SimpleItem", "autoContinue": True, "command": 178, "frame": 2,
                  "params": [0, 0, 0, 0, 1.5, 0, 0]}]), r"items\[0\].params\[4\]: expected an integer, got 1.5"),
    (_doc(items=[{"type": "SimpleItem", "autoContinue": True, "command": 177, "frame": 2, "doJumpId": 1,
                  "params": [9, 1, 0, 0, 0, 0, 0]}]), r"DO_JUMP to doJumpId 9.0, which no item has"),
])
def test_bad_files_are_named(doc, word):
    text = doc if isinstance(doc, str) else json.dumps(doc)
    with pytest.raises(ValueError, match=rf"^x\.plan: .*{word}" if word != "not JSON" else "x.plan: not JSON"):
        parse_plan(text, "x.plan")


def test_missions_a_plan_cannot_carry_are_refused_naming_the_value():
    wp = _item(1, MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, (0, 0, 0, 0), 1, 2, 3.0)
    home = _item(0, MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL, (0, 0, 0, 0), 1, 2, 3.0)
    with pytest.raises(ValueError, match=r"item 1 param2 is inf"):
        plan_document([home, _item(1, MAV_CMD_DO_CHANGE_SPEED, MAV_FRAME_MISSION, (1, math.inf, -1, 0))])
    with pytest.raises(ValueError, match=r"home item 0 must be .* got command 16 in frame 6"):
        plan_document([_item(0, MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, (0, 0, 0, 0)), wp])
    with pytest.raises(ValueError, match=r"home item 0 must have params 1-4 = 0 .* got \[5.0"):
        plan_document([_item(0, MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL, (5, 0, 0, 0)), wp])
    with pytest.raises(ValueError, match="needs home="):
        plan_document([_item(0, MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, (0, 0, 0, 0))],
                      home_item=False)
    with pytest.raises(ValueError, match=r"item 2: DO_JUMP to seq 7.0, which is no item of the file \(seq 1..2\)"):
        plan_document([home, wp, _item(2, MAV_CMD_DO_JUMP, MAV_FRAME_MISSION, (7, 1, 0, 0))])
    with pytest.raises(ValueError, match="item 1 has seq 5"):
        plan_document([home, _item(5, MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, (0, 0, 0, 0))])


def test_cli_writes_the_plan_file_of_the_mission_it_uploads(tmp_path):
    """``uav-cell-mission --plan-file``: written before the upload, so even a failed upload leaves it."""
    scenario = tmp_path / "paper.yaml"
    layout = random_layout(1, 4, 100, DEFAULT_MISSION.area)
    save_scenario(Scenario(DEFAULT_MISSION, layout, {"seed": 1}), scenario)
    out = tmp_path / "m.plan"
    proc = subprocess.run([sys.executable, "-m", "uav_cell_planner.cli.mission", str(scenario), "--url",
                           f"udpout:127.0.0.1:{free_port()}", "--heartbeat-timeout", "0.3", "--plan-file", str(out)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1 and "NO_HEARTBEAT" in proc.stderr  # no autopilot: a named upload failure
    expected = mission_from_plan(Planner(DEFAULT_MISSION, layout).plan("pf"), DEFAULT_ORIGIN)
    assert same_items(read_plan(out).items, expected.items)
