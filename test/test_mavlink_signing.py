"""Issue 10 item 15: MAVLink 2 signing. The key comes from a file or a parameter and is never shown;
a vehicle that wants a signature we lack (or the wrong one) is named ``SIGNING_REQUIRED``.

Against the ArduPilot-style responder signing with pymavlink, and the shared ArduCopter SITL with
signing enabled the way a ground station enables it: SETUP_SIGNING sent on SERIAL0 (ArduPilot
accepts unsigned messages on channel 0, its "secure" USB port, and stores the key), then uploads
on SERIAL1, where it refuses unsigned ones (``accept_unsigned_callback`` in GCS_Signing.cpp).
"""
from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import pytest

from mavlink_peers import ArduPilotStyleResponder, same_items, zigzag_mission
from ros_helpers import NodeProcess, PlannerGraph, Probe, executable
from sitl_support import free_base_port, sitl_or_skip
from uav_cell_planner.core import DEFAULT_MISSION, Scenario, random_layout
from uav_cell_planner.ros.adapters.vehicle import DIAGNOSTIC_NAME
from uav_cell_planner.mavlink.upload import (MissionUploader, UploadStatus, open_link, read_signing_key, signing_key,
                                             upload_mission)
from uav_cell_planner.ros import conversions as conv
from uav_cell_planner.scenario_file import save_scenario

pytestmark = pytest.mark.timeout(60)

PASSPHRASE = "correct horse battery staple"
KEY = hashlib.sha256(PASSPHRASE.encode()).digest()
FAST = dict(timeout_s=0.5, heartbeat_timeout_s=1.0)


@pytest.fixture(scope="module")
def items():
    return zigzag_mission(19).items


def _no_key_in(*texts: str) -> None:
    for text in texts:
        assert KEY.hex() not in text and PASSPHRASE not in text and repr(KEY) not in text


def test_key_forms(tmp_path):
    assert signing_key(PASSPHRASE) == KEY == signing_key(f"  {PASSPHRASE}\n")  # MAVProxy: sha256(passphrase)
    assert signing_key(KEY.hex()) == KEY == signing_key(KEY.hex().upper()) == signing_key(KEY)
    (tmp_path / "hex").write_text(KEY.hex() + "\n")
    (tmp_path / "raw").write_bytes(KEY)
    (tmp_path / "pass").write_text(PASSPHRASE + "\n")
    assert {read_signing_key(tmp_path / n) for n in ("hex", "raw", "pass")} == {KEY}
    (tmp_path / "empty").write_text("\n")
    for bad, word in ((tmp_path / "empty", "empty"), (tmp_path / "missing", "cannot read")):
        with pytest.raises(ValueError, match=word) as err:
            read_signing_key(bad)
        assert str(bad) in str(err.value)
    with pytest.raises(ValueError, match="32 bytes") as err:
        open_link("udpout:127.0.0.1:9", signing_key=KEY[:16])
    _no_key_in(str(err.value))


def test_signed_vehicle_and_our_key(items):
    vehicle = ArduPilotStyleResponder(signing_key=KEY, heartbeat_hz=10.0)
    try:
        result = upload_mission(vehicle.url, items, signing_key=KEY, **FAST)
        assert result.status is UploadStatus.SUCCESS, result
        assert same_items(vehicle.received, items)
        _no_key_in(repr(result), str(result.to_dict()))
    finally:
        vehicle.close()


@pytest.mark.parametrize("key, words", [
    (None, "signs its messages"),                                 # we have no key: it ignores us
    (hashlib.sha256(b"another key").digest(), "not the vehicle's"),  # its signatures fail ours
], ids=["no key", "wrong key"])
def test_vehicle_that_wants_another_signature_is_named(items, key, words):
    """Before: TIMEOUT after 9 s (or NO_HEARTBEAT) with no hint."""
    vehicle = ArduPilotStyleResponder(signing_key=KEY, heartbeat_hz=10.0)
    try:
        began = time.monotonic()
        result = upload_mission(vehicle.url, items, signing_key=key, **FAST)
        assert result.status is UploadStatus.SIGNING_REQUIRED and words in result.message, result
        assert time.monotonic() - began < 3.0
        assert vehicle.counts_received == 0 and vehicle.stored == []
        _no_key_in(result.message)
    finally:
        vehicle.close()


def test_unsigned_vehicle_while_we_sign_is_named(items):
    vehicle = ArduPilotStyleResponder(heartbeat_hz=10.0)
    try:
        result = upload_mission(vehicle.url, items, signing_key=KEY, **FAST)
        assert result.status is UploadStatus.SIGNING_REQUIRED and "unsigned" in result.message, result
    finally:
        vehicle.close()


def test_uploader_and_cli_take_the_key(items, tmp_path):
    vehicle = ArduPilotStyleResponder(signing_key=KEY, heartbeat_hz=10.0)
    try:
        got: list = []
        uploader = MissionUploader(vehicle.url, lambda job, result: got.append(result), keep_link=True,
                                   signing_key=KEY, **FAST)
        try:
            uploader.submit(items)
            end = time.monotonic() + 10
            while not got and time.monotonic() < end:
                time.sleep(0.05)
        finally:
            uploader.close()
        assert got and got[0].ok, got
        scenario = tmp_path / "s.yaml"
        save_scenario(Scenario(DEFAULT_MISSION, random_layout(1, 4, 100, DEFAULT_MISSION.area), {"seed": 1}), scenario)
        (tmp_path / "key").write_text(PASSPHRASE + "\n")
        cli = [sys.executable, "-m", "uav_cell_planner.cli.mission", str(scenario), "--url", vehicle.url,
               "--smoothing", "none", "--timeout", "0.5", "--heartbeat-timeout", "1"]
        ok = subprocess.run([*cli, "--signing-key-file", str(tmp_path / "key")], capture_output=True, text=True,
                            timeout=30)
        assert ok.returncode == 0, ok.stderr
        refused = subprocess.run(cli, capture_output=True, text=True, timeout=30)
        assert refused.returncode == 1 and "SIGNING_REQUIRED" in refused.stderr
        assert len(refused.stderr.strip().splitlines()) == 1
        _no_key_in(ok.stdout + ok.stderr, refused.stdout + refused.stderr)
    finally:
        vehicle.close()


def test_vehicle_link_signs_every_transfer_and_names_a_wrong_key(items):
    """The kept link of --fly and the node (VehicleLink) signs, so a mission transfer on one of its
    channels reaches a signing vehicle; a wrong key is named at the heartbeat."""
    from uav_cell_planner.mavlink.link import LinkError, VehicleLink
    from uav_cell_planner.mavlink.transfer import MissionTransfer

    vehicle = ArduPilotStyleResponder(signing_key=KEY, heartbeat_hz=10.0)
    try:
        for key, want in ((KEY, UploadStatus.SUCCESS), (None, UploadStatus.SIGNING_REQUIRED)):
            with VehicleLink(vehicle.url, signing_key=key) as link:
                target = link.wait_heartbeat(5.0).target
                with link.channel() as channel:
                    result = MissionTransfer(channel, items, target_system=target[0], target_component=target[1],
                                             target_heard=True, timeout_s=0.5).run()
            assert result.status is want, result
            if key is not None:
                assert same_items(vehicle.received, items)
                assert link.connection.mav.signing.sig_count > 0  # it read the vehicle's signed messages
        with VehicleLink(vehicle.url, signing_key=hashlib.sha256(b"another key").digest()) as link:
            with pytest.raises(LinkError, match="not the vehicle's") as err:
                link.wait_heartbeat(1.5)
        _no_key_in(str(err.value))
    finally:
        vehicle.close()


def test_node_parameter_reads_the_key_file_and_never_shows_the_key(tmp_path):
    from uav_cell_planner.ros.adapters.vehicle import config_from_values

    (tmp_path / "key").write_text(PASSPHRASE + "\n")
    config = config_from_values({"mavlink_signing_key_file": str(tmp_path / "key")})
    assert config.signing_key == KEY
    assert config_from_values({}).signing_key is None
    assert config.link_key != config_from_values({}).link_key  # a new key means a new link
    _no_key_in(repr(config))
    with pytest.raises(ValueError, match="cannot read") as err:
        config_from_values({"mavlink_signing_key_file": str(tmp_path / "missing")})
    assert str(tmp_path / "missing") in str(err.value)


def test_node_uploads_to_a_signing_vehicle_with_its_key_file(ros_context, tmp_path):
    """The planner with ``mavlink_signing_key_file`` verifies its upload on a signing vehicle; the
    key is nowhere in its output or its MCAP log (the parameter snapshot holds the file name)."""
    (tmp_path / "key").write_text(PASSPHRASE + "\n")
    vehicle = ArduPilotStyleResponder(signing_key=KEY, heartbeat_hz=10.0)
    probe = Probe(ros_context, "signing_probe")
    try:
        graph = PlannerGraph(probe)
        graph.publish(random_layout(1, 4, 100, DEFAULT_MISSION.area))
        mcap = tmp_path / "run.mcap"
        with NodeProcess([executable("planner"), "--ros-args", "-p", f"mavlink_url:={vehicle.url}",
                          "-p", f"mavlink_signing_key_file:={tmp_path / 'key'}", "-p", f"mcap_path:={mcap}"],
                         tmp_path) as node:
            def verified() -> bool:
                return any(s.name == DIAGNOSTIC_NAME and conv.diagnostic_values(s).get("status") == "verified"
                           for a in graph.diagnostics for s in a.status)
            assert probe.spin_until(verified, 30.0), node.output()
            assert node.stop() == 0
        assert vehicle.stored and vehicle.counts_received >= 1
        log = mcap.read_bytes()
        assert KEY not in log and b"mavlink_signing_key_file" in log
        _no_key_in(node.output(), log.decode("latin-1"))
    finally:
        probe.close()
        vehicle.close()


@contextmanager
def _sitl(tmp_path: Path) -> Iterator[dict[str, str]]:
    """The shared SITL at speed-up 1 (its signing timestamps follow its GPS clock, so a faster
    simulation would run ahead of ours): yields start.sh's fields (serial0, serial1, pid)."""
    start = str(sitl_or_skip())
    out = subprocess.run([start, "start", "--base-port", str(free_base_port()), "--dir", str(tmp_path / "sitl")],
                         capture_output=True, text=True, timeout=60)
    if out.returncode != 0:
        raise RuntimeError(f"SITL did not start: {out.stderr.strip()}")
    fields = dict(kv.split("=", 1) for kv in out.stdout.split())
    try:
        yield fields
    finally:
        subprocess.run([start, "stop", fields["pid"]], capture_output=True, timeout=30)


@pytest.mark.sitl
def test_arducopter_sitl_with_signing(items, tmp_path):
    os.environ.setdefault("MAVLINK20", "1")
    with _sitl(tmp_path) as sitl:
        setup = open_link(sitl["serial0"])
        try:
            hb = setup.wait_heartbeat(timeout=30)
            assert hb is not None, "no heartbeat from the SITL"
            stamp = int((time.time() - 1420070400) * 1e5)  # 10 us since 2015, as pymavlink signs
            setup.mav.setup_signing_send(hb.get_srcSystem(), hb.get_srcComponent(), list(KEY), stamp)
            end = time.monotonic() + 10  # ArduPilot signs from now on, on every channel
            while setup.mav.signing.sig_count == 0 and time.monotonic() < end:
                setup.recv_match(blocking=True, timeout=0.2)
            assert setup.mav.signing.sig_count > 0, "the SITL does not sign after SETUP_SIGNING"
        finally:
            setup.close()
        refused = upload_mission(sitl["serial1"], items)
        assert refused.status is UploadStatus.SIGNING_REQUIRED and "signs its messages" in refused.message, refused
        result = upload_mission(sitl["serial1"], items, signing_key=KEY)
        assert result.status is UploadStatus.SUCCESS, result
        assert len(result.readback) == len(items)
        # The vehicle-timed mission over one signed link (limits read as parameters, then the
        # upload on the same link), as --fly does it.
        (tmp_path / "key").write_text(PASSPHRASE + "\n")
        cli = [sys.executable, "-m", "uav_cell_planner.cli.mission", "--random-layout", "--seed", "1",
               "--duration", "120", "--url", sitl["serial1"], "--vehicle-timing", "--json", "--heartbeat-timeout", "5"]
        signed = subprocess.run([*cli, "--signing-key-file", str(tmp_path / "key")], capture_output=True, text=True,
                                timeout=60)
        assert signed.returncode == 0, signed.stderr
        doc = json.loads(signed.stdout)
        assert doc["upload"]["status"] == "SUCCESS" and doc["limits"]["source"].lower().startswith("ardu"), doc
        unsigned = subprocess.run(cli, capture_output=True, text=True, timeout=60)
        assert unsigned.returncode != 0 and "sign" in unsigned.stderr, unsigned.stderr
        _no_key_in(signed.stdout + signed.stderr, unsigned.stdout + unsigned.stderr)


def test_a_32_character_passphrase_without_a_newline_is_hashed_and_a_binary_key_is_raw(tmp_path):
    """Issue 20 defect 6: a key file of exactly 32 bytes was taken as a raw key, so a 32-character
    passphrase saved without a newline was never hashed. The rule: a file (or bytes) that is printable
    text is a passphrase or 64 hex digits; only bytes that are not text are a raw 32-byte key."""
    phrase = "thirty-two characters passphrase"
    assert len(phrase) == 32
    (tmp_path / "pass32").write_bytes(phrase.encode())
    assert read_signing_key(tmp_path / "pass32") == hashlib.sha256(phrase.encode()).digest()
    assert signing_key(phrase.encode()) == hashlib.sha256(phrase.encode()).digest()
    binary = bytes(range(200, 232))  # not text: the raw key, surrounding bytes kept as they are
    (tmp_path / "raw32").write_bytes(binary)
    assert read_signing_key(tmp_path / "raw32") == binary == signing_key(binary)
    white = b"\n" + bytes(range(1, 31)) + b" "  # binary with white space at both ends: still raw, unstripped
    (tmp_path / "white").write_bytes(white)
    assert read_signing_key(tmp_path / "white") == white
    (tmp_path / "bad").write_bytes(bytes(range(200, 216)))
    with pytest.raises(ValueError, match="32 bytes"):
        read_signing_key(tmp_path / "bad")


def test_a_signed_link_speaks_mavlink_2_without_setting_the_process_environment():
    """Issue 20 defect 7: opening a link set ``os.environ["MAVLINK20"]`` for the whole process (pymavlink
    reads it when a dialect is loaded). Now the connection is given MAVLink 2 itself: in a process
    without MAVLINK20 a signed link to a signing vehicle reads a parameter, and the environment is untouched."""
    vehicle = ArduPilotStyleResponder(signing_key=KEY, heartbeat_hz=10.0, params={"WPNAV_SPEED": 1234.0})
    code = (
        "import json, os, sys\n"
        "from uav_cell_planner.mavlink.link import VehicleLink\n"
        "before = dict(os.environ)\n"
        "with VehicleLink(sys.argv[1], signing_key=bytes.fromhex(sys.argv[2])) as link:\n"
        "    link.wait_heartbeat(5.0)\n"
        "    value = link.read_param('WPNAV_SPEED')\n"
        "    wire = link.connection.WIRE_PROTOCOL_VERSION\n"
        "changed = sorted(k for k in set(before) | set(os.environ) if before.get(k) != os.environ.get(k))\n"
        "print(json.dumps({'value': value, 'wire': wire, 'changed': changed, 'mavlink20': 'MAVLINK20' in os.environ}))\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "MAVLINK20"}
    env["MAVLINK_DIALECT"] = "ardupilotmega"  # pymavlink's own default, set here so that its import changes nothing
    try:
        out = subprocess.run([sys.executable, "-c", code, vehicle.url, KEY.hex()], env=env, capture_output=True,
                             text=True, timeout=30)
    finally:
        vehicle.close()
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got == {"value": 1234.0, "wire": "2.0", "changed": [], "mavlink20": False}, got
