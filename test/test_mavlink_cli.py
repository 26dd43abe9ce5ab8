"""uav-cell-mission: exit 0 only for a verified upload, 1 for a named upload failure, 2 for user errors."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from mavlink_peers import MavsdkAutopilot, free_port, same_items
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
])
def test_user_errors_exit_2_with_one_line(scenario_file, tmp_path, args, word):
    scenario = str(tmp_path / "missing.yaml") if word == "No such file" else str(scenario_file)
    proc = run(scenario, *args)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and word.lower() in lines[0].lower() and "Traceback" not in proc.stderr
