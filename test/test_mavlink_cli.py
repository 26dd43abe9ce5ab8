"""uav-cell-mission: exit 0 only for a verified upload, 1 for a named upload failure, 2 for user errors."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from mavlink_peers import MavsdkAutopilot, free_port, ready_copter, same_items
from uav_cell_planner.core import DEFAULT_MISSION, Scenario, random_layout
from uav_cell_planner.mavlink.wpl import read_wpl
from uav_cell_planner.scenario_file import save_scenario

pytestmark = pytest.mark.timeout(60)


def run(*args: str, timeout: float = 30.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "uav_cell_planner.cli.mission", *args], capture_output=True,
                          text=True, timeout=timeout)


@pytest.fixture(scope="module")
def scenario_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("scn") / "paper.yaml"
    save_scenario(Scenario(DEFAULT_MISSION, random_layout(1, 4, 100, DEFAULT_MISSION.area), {"seed": 1}), path)
    return path


def test_verified_upload_exits_0_and_writes_the_wpl(scenario_file, tmp_path):
    peer = MavsdkAutopilot("udp")
    try:
        wpl = tmp_path / "m.waypoints"
        mark = peer.mark()
        proc = run(str(scenario_file), "--url", peer.url, "--objective", "sum_rate", "--wpl", str(wpl), "--json",
                   "--origin-lat", "47.3977", "--origin-lon", "8.5456", "--origin-alt", "488")
        assert proc.returncode == 0, proc.stderr
        doc = json.loads(proc.stdout)
        assert doc["upload"]["status"] == "SUCCESS" and doc["objective"] == "sum_rate"
        assert doc["items"] == 1 + doc["waypoints"] + doc["speed_changes"]
        got = peer.received_after(mark)
        assert same_items(got, read_wpl(wpl))       # the file is the mission that was flown up
        assert abs(got[0].x / 1e7 - 47.3977) < 1e-6  # the origin option took effect
    finally:
        peer.stop()


def test_no_autopilot_exits_1_with_the_reason(scenario_file):
    proc = run(str(scenario_file), "--url", f"udpout:127.0.0.1:{free_port()}", "--heartbeat-timeout", "0.5")
    assert proc.returncode == 1
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and "NO_HEARTBEAT" in err[0] and "Traceback" not in proc.stderr


@pytest.mark.parametrize("args, word", [
    (["--url", "udpout:127.0.0.1:14550"], "No such file"),                    # missing scenario file
    (["--url", "bogus"], "URL"),
    (["--url", "udpout:127.0.0.1:14550", "--origin-lat", "95"], "origin_lat"),
    (["--url", "udpout:127.0.0.1:14550", "--tolerance", "-1"], "tolerance"),
    (["--url", "udpout:127.0.0.1:14550", "--resume-clock", "93.5"], "--resume-clock needs --fly"),
    (["--url", "udpout:127.0.0.1:14550", "--fly", "--resume-clock", "93.5", "--resume-margin", "-1"],
     "--resume-margin must be"),
])
def test_user_errors_exit_2_with_one_line(scenario_file, tmp_path, args, word):
    scenario = str(tmp_path / "missing.yaml") if word == "No such file" else str(scenario_file)
    proc = run(scenario, *args)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and word.lower() in lines[0].lower() and "Traceback" not in proc.stderr


def spy_on_session(monkeypatch, names=("limits", "build", "upload", "submit", "fly")) -> list[tuple[str, type]]:
    """Record every call of these :class:`VehicleSession` methods (name, class of the instance); each
    still runs the real method (no mock: the peer sees what the session sends)."""
    from uav_cell_planner.mavlink.session import VehicleSession

    calls: list[tuple[str, type]] = []
    for name in names:
        real = getattr(VehicleSession, name)

        def spy(self, *args, _real=real, _name=name, **kwargs):
            calls.append((_name, type(self)))
            return _real(self, *args, **kwargs)

        monkeypatch.setattr(VehicleSession, name, spy)
    return calls


def test_fly_runs_the_vehicle_session(scenario_file, tmp_path, monkeypatch, capsys):
    """uav-cell-mission --fly is a thin user of VehicleSession: limits, build, upload (verified: the
    vehicle holds what the WPL file says) and fly, which reads the mission back again before the
    vehicle refuses GUIDED (exit 4, named). The node runs the same code (test_mavlink_node.py)."""
    from uav_cell_planner.cli.mission import EXIT_FLIGHT_FAILED, main
    from uav_cell_planner.mavlink.session import VehicleSession

    calls = spy_on_session(monkeypatch)
    peer = ready_copter()
    try:
        wpl = tmp_path / "m.waypoints"
        code = main([str(scenario_file), "--url", peer.url, "--fly", "--json", "--wpl", str(wpl), "--timeout", "0.3",
                     "--item-timeout", "0.1", "--ready-timeout", "10"])
        out, err = capsys.readouterr()
        assert code == EXIT_FLIGHT_FAILED, err
        assert "MODE_DENIED" in err and "GUIDED" in err
        assert {cls for _, cls in calls} == {VehicleSession}
        assert [name for name, _ in calls if name != "limits"] == ["build", "upload", "fly"] and calls[0][0] == "limits"
        doc = json.loads(out)
        assert doc["upload"]["status"] == "SUCCESS" and doc["limits"]["source"] == "ArduPilot parameters"
        assert same_items(peer.received, read_wpl(wpl))  # the mission uploaded is the one written
        assert peer.request_lists == 2  # read back after the upload, and again by the flight
    finally:
        peer.close()


def test_the_default_mission_is_vehicle_timed_where_the_vehicle_reports_its_limits(scenario_file):
    """``--mission auto`` (the default): an ArduCopter-style vehicle answering WPNAV_* gets the mission
    built for its limits, with holds (ready for a ground station's Start Mission)."""
    peer = ready_copter()
    try:
        proc = run(str(scenario_file), "--url", peer.url, "--json", "--timeout", "0.3", "--item-timeout", "0.1")
        assert proc.returncode == 0, proc.stderr
        doc = json.loads(proc.stdout)
        assert doc["limits"]["source"] == "ArduPilot parameters" and doc["upload"]["status"] == "SUCCESS", doc
        holds = [it.param1 for it in peer.received if it.command in (16, 82) and it.param1 > 0]  # (spline) waypoints
        assert holds, "the vehicle-timed mission hovers by holds of its own"
        assert proc.stderr == "", proc.stderr
    finally:
        peer.close()


def test_the_default_falls_back_to_the_point_mass_mission_with_a_warning(scenario_file):
    """A vehicle that reports no waypoint limits (the MAVSDK autopilot): the point-mass mission, and one
    warning line saying why; ``--mission point_mass`` chooses it silently."""
    peer = MavsdkAutopilot("udp")
    try:
        proc = run(str(scenario_file), "--url", peer.url, "--json")
        assert proc.returncode == 0, proc.stderr
        doc = json.loads(proc.stdout)
        assert doc["upload"]["status"] == "SUCCESS" and "waypoints" in doc  # the point-mass document
        warning, = proc.stderr.strip().splitlines()
        assert warning.startswith("uav-cell-mission: warning: the vehicle reports no waypoint limits"), warning
        named = run(str(scenario_file), "--url", peer.url, "--json", "--mission", "point_mass")
        assert named.returncode == 0 and named.stderr == "", named.stderr
    finally:
        peer.stop()
