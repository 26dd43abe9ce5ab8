"""Telemetry outages and a pilot's override on the ArduCopter SITL, through ``uav-cell-mission --fly``
with the closed loop: the CLI's link runs through a loopback relay (mavlink_relay.py) that goes
silent on the vehicle's clock, or a second client takes the vehicle out of AUTO. Timed by the
vehicle's clock at a 10x speed-up; skipped where the SITL is absent (see sitl_support.py)."""
from __future__ import annotations

import os
import re
import subprocess
import threading
from pathlib import Path

import pytest
from pymavlink import mavutil

from mavlink_relay import COPTER_AUTO, OutageRelay
from sitl_support import running_sitl, sitl_or_skip
from test_mavlink_sitl import MISSION_CLI, SCENARIO, _mission_count, fly

pytestmark = pytest.mark.sitl

#: ArduCopter custom_mode of LOITER.
COPTER_LOITER = 5


@pytest.fixture(autouse=True)
def _need_sitl() -> None:
    sitl_or_skip()


def test_a_20_s_outage_mid_mission_is_flown_through_and_the_closed_loop_resumes(tmp_path: Path) -> None:
    """20 s of vehicle time without a byte either way, 60 s after AUTO: the flight goes on and arrives on time."""
    with running_sitl(tmp_path) as url, OutageRelay(url) as relay:
        relay.outage(60.0, 20.0)
        rc, doc, err = fly(relay.url, "--fly", duration=240, timeout=300)
        assert rc == 0, err
        flight = doc["flight"]
        first, last = relay.outage_window_s
        assert last - first >= 19.0, relay.outage_window_s  # the outage happened, on the vehicle's clock
        assert flight["link_gaps"] == 1 and flight["link_gap_max_s"] >= 19.0, flight
        print("outage flight:", flight)
        assert abs(flight["arrival_error_pct"]) <= 2.0, flight
        assert flight["error_median_m"] <= 10.0 and flight["error_max_m"] <= 30.0, flight
        after = [c for c in relay.commands if c.vehicle_time_s > last and c.kind == "COMMAND_LONG"]
        assert any(c.command == mavutil.mavlink.MAV_CMD_DO_CHANGE_SPEED for c in after), \
            "the closed loop did not resume after the outage"


def test_a_200_s_outage_leaves_the_vehicle_to_its_mission_and_nothing_is_commanded_after_it(tmp_path: Path) -> None:
    """Past the limit (120 s of vehicle time) the CLI stops commanding and exits; the vehicle flies its
    mission to the end on its own, in AUTO, and gets no command when the link returns."""
    with running_sitl(tmp_path) as url, OutageRelay(url) as relay:
        relay.outage(60.0, 200.0)
        out = subprocess.run([*MISSION_CLI, *SCENARIO, "--duration", "240", "--url", relay.url, "--fly"],
                             capture_output=True, text=True, timeout=300, env=dict(os.environ))
        assert out.returncode == 4, out.stderr
        assert "flight ended: LINK_LOST" in out.stderr and "link lost since t = " in out.stderr, out.stderr
        assert "Traceback" not in out.stderr
        first, _ = relay.outage_window_s
        assert relay.wait(lambda r: r.vehicle.vehicle_time_s > first + 205.0, 120.0), "the vehicle went silent"
        outage_end = first + 200.0
        assert not [c for c in relay.commands if c.vehicle_time_s >= first and c.forwarded], relay.commands
        assert not [c for c in relay.commands if c.vehicle_time_s >= outage_end], relay.commands
        # The vehicle stayed in AUTO and flew its mission to the end by itself.
        assert [m for t, m in relay.vehicle.modes if t >= first] == [], relay.vehicle.modes
        assert relay.vehicle.custom_mode == COPTER_AUTO
        last_reached = max(relay.vehicle.reached)
        assert relay.vehicle.reached[last_reached] > first, "no mission item reached during the outage"
        count = _mission_count(serial1(url))
        assert last_reached >= count - 2, (relay.vehicle.reached, count)  # its last waypoint (then maybe a DO item)


def serial1(url: str) -> str:
    """The SITL's second MAVLink port (SERIAL1, serial0 + 2): another ground station's."""
    host, port = url.rsplit(":", 1)
    return f"{host}:{int(port) + 2}"


def set_mode_from(url: str, custom_mode: int) -> None:
    """A pilot's ground station on ``url`` switches the vehicle to ``custom_mode`` (COMMAND_LONG DO_SET_MODE)."""
    gcs = mavutil.mavlink_connection(url, source_system=250, source_component=190, dialect="common")
    try:
        gcs.wait_heartbeat(timeout=10)
        for attempt in range(5):
            gcs.mav.command_long_send(gcs.target_system, gcs.target_component, mavutil.mavlink.MAV_CMD_DO_SET_MODE,
                                      attempt, mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode,
                                      0, 0, 0, 0, 0)
            ack = gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=1.0)
            if ack is not None and ack.command == mavutil.mavlink.MAV_CMD_DO_SET_MODE:
                assert ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED, ack
                return
        raise AssertionError("the vehicle did not acknowledge the pilot's mode change")
    finally:
        gcs.close()


def centre_sticks(url: str) -> None:
    """A pilot's sticks centred, as RC_CHANNELS_OVERRIDE from the pilot's ground station on ``url``
    (sysid 255: ArduCopter takes overrides from SYSID_MYGCS only): in LOITER ArduCopter climbs or
    sinks by the throttle stick, and the SITL's is at its minimum (the vehicle would land)."""
    gcs = mavutil.mavlink_connection(url, source_system=255, source_component=190, dialect="common")
    try:
        gcs.wait_heartbeat(timeout=10)
        for _ in range(3):
            gcs.mav.rc_channels_override_send(gcs.target_system, gcs.target_component,
                                              1500, 1500, 1500, 1500, 0, 0, 0, 0)
    finally:
        gcs.close()


def test_a_pilot_switching_to_loiter_wins_and_is_never_fought_then_a_resume_arrives_on_time(tmp_path: Path) -> None:
    """A second client (a pilot's ground station on the relay's other side) commands LOITER 60 s
    after AUTO: the CLI stops commanding at once, says ``overridden by LOITER``, and the vehicle stays in LOITER.
    30 s later the user resumes (``--resume-clock`` as the CLI printed it): the rest, replanned from
    where the vehicle hovers with the time left, arrives at T; once T has passed a resume is refused by name."""
    with running_sitl(tmp_path, {"RC_OVERRIDE_TIME": -1}) as url, OutageRelay(url) as relay:
        result: dict = {}

        def run() -> None:
            out = subprocess.run([*MISSION_CLI, *SCENARIO, "--duration", "240", "--url", relay.url, "--fly"],
                                 capture_output=True, text=True, timeout=300, env=dict(os.environ))
            result.update(rc=out.returncode, err=out.stderr)

        cli = threading.Thread(target=run)
        cli.start()
        assert relay.wait(lambda r: r.vehicle.vehicle_time_s >= r.vehicle.auto_at_s + 60.0, 200.0), relay.vehicle
        switched = relay.vehicle.vehicle_time_s
        centre_sticks(serial1(url))
        set_mode_from(serial1(url), COPTER_LOITER)
        cli.join(120.0)
        assert not cli.is_alive()
        assert relay.wait(lambda r: r.vehicle.vehicle_time_s > switched + 30.0, 60.0)
        assert result["rc"] == 4, result["err"]
        assert "flight ended: OVERRIDDEN: overridden by LOITER" in result["err"], result["err"]
        assert "Traceback" not in result["err"]
        override = next(t for t, m in relay.vehicle.modes if m == COPTER_LOITER)
        from_cli = [c for c in relay.commands if c.vehicle_time_s > override + 1.0]
        assert not from_cli, from_cli
        assert relay.vehicle.custom_mode == COPTER_LOITER
        assert [m for t, m in relay.vehicle.modes if t > override] == []
        before = [c.vehicle_time_s for c in relay.commands if c.vehicle_time_s <= override + 1.0]
        print(f"override: LOITER commanded at vehicle time {switched:.1f} s, seen {override:.1f} s; "
              f"last command of the CLI at {max(before):.2f} s")
        hint = re.search(r"--resume-clock (\d+\.\d+)", result["err"])
        assert hint, result["err"]
        resume = ("--resume-clock", hint.group(1), "--resume-margin", "20")
        rc, doc, err = fly(relay.url, "--fly", *resume, duration=240, timeout=300)
        assert rc == 0, err
        flight = doc["flight"]
        print("resumed flight:", flight, "rest from", doc["resumed_from_s"])
        assert doc["resumed_from_s"] >= override - float(hint.group(1)) + 20.0, doc
        assert abs(flight["arrival_error_pct"]) <= 2.0, flight
        assert flight["error_median_m"] <= 10.0 and flight["error_max_m"] <= 30.0, flight
        rc, doc, err = fly(relay.url, "--fly", *resume, duration=240, timeout=120)
        assert rc == 3 and "refused: resume refused" in err and "deadline" in err, (rc, err)
        assert doc is None or doc.get("upload") is None
