"""Flights on the shared ArduCopter SITL (its default WPNAV acceleration and jerk unless a test
slows it), through ``uav-cell-mission --fly``: on schedule with the closed loop, a slowed vehicle
with and without it, a refused plan, a vehicle that is not ready. Timed by the vehicle's clock
at a 10x speed-up. Skipped where the SITL is absent (see sitl_support.py)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from pymavlink import mavutil

from sitl_support import running_sitl, sitl_or_skip

pytestmark = pytest.mark.sitl

MISSION_CLI = [sys.executable, "-m", "uav_cell_planner.cli.mission"]
SCENARIO = ["--random-layout", "--seed", "1", "--mbs", "4", "--ues", "100"]


@pytest.fixture(autouse=True)
def _need_sitl() -> None:
    sitl_or_skip()


def fly(url: str, *extra: str, duration: float = 120, timeout: float = 240) -> tuple[int, dict | None, str]:
    """Run ``uav-cell-mission --fly --json`` against ``url``: (exit code, JSON document, stderr)."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    out = subprocess.run([*MISSION_CLI, *SCENARIO, "--duration", str(duration), "--url", url, "--json", *extra],
                         capture_output=True, text=True, timeout=timeout, env=env)
    doc = json.loads(out.stdout) if out.stdout.strip() else None
    return out.returncode, doc, out.stderr


def flight_in(tmp_path: Path, name: str, params: dict | None, *extra: str,
              duration: float = 120) -> tuple[int, dict | None, str]:
    (tmp_path / name).mkdir()
    with running_sitl(tmp_path / name, params) as url:
        return fly(url, "--fly", *extra, duration=duration)


@pytest.fixture(scope="module")
def default_flights(tmp_path_factory) -> dict[str, tuple[int, dict | None, str]]:
    """The smoothed plan (T = 120 s) and the raw DP path (T = 200 s) with the closed loop, on two
    SITLs with the default WPNAV tuning, flown at once (the suite's time: each flight is mostly
    waiting for the simulated vehicle)."""
    sitl_or_skip()
    tmp = tmp_path_factory.mktemp("default_flights")
    with ThreadPoolExecutor(2) as pool:
        smooth = pool.submit(flight_in, tmp, "fly", None)
        raw = pool.submit(flight_in, tmp, "raw", None, "--smoothing", "none", duration=200)
        return {"smooth": smooth.result(), "raw": raw.result()}


def test_fly_on_schedule_closed_loop(default_flights) -> None:
    rc, doc, err = default_flights["smooth"]
    assert rc == 0, err
    flight = doc["flight"]
    assert doc["upload"]["status"] == "SUCCESS"
    assert abs(flight["arrival_error_pct"]) <= 2.0, flight
    assert flight["error_median_m"] <= 10.0 and flight["error_max_m"] <= 30.0, flight
    assert flight["goal_miss_m"] < 5.0 and flight["speed_max_mps"] <= 17.7 + 0.5, flight
    assert flight["speed_commands"] > 0


def test_slowed_vehicle_needs_the_closed_loop(tmp_path: Path) -> None:
    """WPNAV_ACCEL 100 (1 m/s^2), T = 160 s: the same mission, both flown at once on two SITLs. With
    the closed loop the vehicle stays within 30 m of the plan at its worst (issue 20 item 4: its
    spline legs' speed items are timed for ArduCopter's along-track acceleration, half of
    WPNAV_ACCEL; at leg averages it was 37.5 m behind); without it, it strays much further."""
    slow = {"WPNAV_ACCEL": 100}
    with ThreadPoolExecutor(2) as pool:
        closed = pool.submit(flight_in, tmp_path, "closed", slow, duration=160)
        opened = pool.submit(flight_in, tmp_path, "open", slow, "--open-loop", duration=160)
        (rc_c, doc_c, err_c), (rc_o, doc_o, err_o) = closed.result(), opened.result()
    assert rc_c == 0 and rc_o == 0, (err_c, err_o)
    print("slow vehicle, closed loop:", doc_c["flight"], "open loop:", doc_o["flight"])
    assert doc_c["limits"]["accel_mps2"] == pytest.approx(1.0)
    assert abs(doc_c["flight"]["arrival_error_pct"]) <= 2.0, doc_c["flight"]
    assert doc_c["flight"]["error_max_m"] <= 30.0, doc_c["flight"]
    assert doc_o["flight"]["error_max_m"] > 1.5 * doc_c["flight"]["error_max_m"], (doc_o["flight"], doc_c["flight"])
    assert doc_o["flight"]["speed_commands"] == 0


def _mission_count(url: str) -> int:
    link = mavutil.mavlink_connection(url, source_system=255, source_component=190, dialect="common")
    try:
        link.wait_heartbeat(timeout=10)
        for _ in range(5):
            link.mav.mission_request_list_send(link.target_system, link.target_component)
            msg = link.recv_match(type="MISSION_COUNT", blocking=True, timeout=1.0)
            if msg is not None:
                return int(msg.count)
        raise AssertionError("the vehicle did not answer MISSION_REQUEST_LIST")
    finally:
        link.close()


def test_plan_too_fast_for_the_vehicle_is_refused_before_upload(tmp_path: Path) -> None:
    """WPNAV_SPEED 1000 (10 m/s) against a plan that needs 17.7 m/s (T = 80 s: the straight diagonal)."""
    with running_sitl(tmp_path, {"WPNAV_SPEED": 1000}) as url:
        env = dict(os.environ)
        out = subprocess.run([*MISSION_CLI, *SCENARIO, "--duration", "80", "--smoothing", "none", "--url", url,
                              "--fly"], capture_output=True, text=True, timeout=120, env=env)
        assert out.returncode == 3, out.stderr
        assert "WPNAV_SPEED" in out.stderr and "17.6" in out.stderr and "10.00 m/s" in out.stderr
        assert "Traceback" not in out.stderr
        assert _mission_count(url) <= 1  # ArduPilot always reports its home as item 0: nothing of ours


def test_raw_dp_path_flies_on_time_around_its_corners(default_flights) -> None:
    """The raw DP path (45- and 90-degree turns at up to 17.7 m/s) with straight legs: the mission
    is timed for ArduCopter's corners (mavlink/corners.py) and leaves its hover early by what they
    cost, so the closed loop still reaches L_f at T (before: +5.7 % at T = 240 s)."""
    rc, doc, err = default_flights["raw"]
    assert rc == 0, err
    flight = doc["flight"]
    assert doc["legs"] == "auto" and doc["upload"]["status"] == "SUCCESS"
    assert abs(flight["arrival_error_pct"]) <= 2.0, flight
    assert flight["goal_miss_m"] < 5.0 and flight["speed_max_mps"] <= 17.7 + 0.5, flight


def test_raw_dp_path_its_corners_make_late_is_refused_before_upload(tmp_path: Path) -> None:
    """T = 120 s: the raw path's hover (16 s) cannot absorb what its 7 corners cost."""
    with running_sitl(tmp_path, None) as url:
        rc, doc, err = fly(url, "--fly", "--smoothing", "none", duration=120)
        assert rc == 3, err
        assert "corners" in err and "WPNAV_ACCEL" in err and "WPNAV_RADIUS" in err and "Traceback" not in err
        assert _mission_count(url) <= 1


def test_vehicle_not_ready_fails_by_name_in_bounded_time(tmp_path: Path) -> None:
    with running_sitl(tmp_path, {"SIM_GPS1_ENABLE": 0}) as url:
        began = time.monotonic()
        rc, doc, err = fly(url, "--fly", "--ready-timeout", "4")
        assert time.monotonic() - began < 30
    assert rc == 4, err
    assert "NOT_READY" in err and "3D GPS fix" in err
    assert doc["flight"] is None and doc["upload"]["status"] == "SUCCESS"
