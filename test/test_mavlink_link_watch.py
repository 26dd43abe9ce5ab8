"""Telemetry outages do not end a flight (mavlink/link_watch.py): the watch waits through a
blackout of the link and says so, gives up only past its limit, on the vehicle's clock; against an
ArduCopter-style peer over a UDP relay that goes silent (mavlink_peers.py)."""
from __future__ import annotations

import time

import pytest

from mavlink_peers import LossyUdpRelay, ready_copter
from uav_cell_planner.mavlink.link import VehicleLink
from uav_cell_planner.mavlink.link_watch import LinkClosed, LinkLimitReached, LinkWatch, VehicleClockRate

pytestmark = pytest.mark.timeout(60)


def test_the_clock_rate_is_the_vehicle_seconds_per_wall_second_over_the_window() -> None:
    clock = VehicleClockRate(window_s=10.0)
    assert clock.rate == 1.0  # nothing measured yet: a real vehicle's rate
    for k in range(5):
        clock.add(100.0 + 0.1 * k, 50.0 + 1.0 * k)  # 0.4 s of wall: too short to tell
    assert clock.rate == 1.0
    for k in range(5, 300):
        clock.add(100.0 + 0.1 * k, 50.0 + 1.0 * k)  # a SITL at 10x
    assert clock.rate == pytest.approx(10.0)
    for k in range(300, 600):
        clock.add(100.0 + 0.1 * k, 50.0 + 1.0 * 299 + 0.1 * (k - 299))  # now at 1x: the window forgets the 10x
    assert clock.rate == pytest.approx(1.0, rel=0.02)
    clock.add(10_000.0, 0.0)  # a vehicle time going backwards (a reboot) is ignored
    assert clock.rate == pytest.approx(1.0, rel=0.02)


@pytest.fixture
def link_through_relay():
    vehicle = ready_copter()
    relay = LossyUdpRelay(vehicle.port, drop=0.0)
    link = VehicleLink(relay.url)
    link.wait_heartbeat(5.0)
    yield link, relay
    link.close()
    relay.close()
    vehicle.close()


def _positions(watch: LinkWatch, link: VehicleLink, seconds: float) -> float:
    """Read positions for ``seconds`` of wall time; the last vehicle time."""
    first = link.wait_for(lambda s: s.vehicle_time_s >= 0.0, 5.0)
    assert first is not None, "no position from the peer"
    t = first.vehicle_time_s
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        t = watch.next_position(link, t).vehicle_time_s
    return t


def test_a_blackout_shorter_than_the_limit_is_waited_out_and_reported(link_through_relay) -> None:
    link, relay = link_through_relay
    lines: list[str] = []
    watch = LinkWatch(gap_s=0.5, limit_s=10.0, log=lines.append)
    last = _positions(watch, link, 1.5)
    assert watch.gaps == [] and watch.lost_since_s is None
    relay.blackout(2.0)
    began = time.monotonic()
    back = watch.next_position(link, last + 0.05)
    waited = time.monotonic() - began
    assert 1.8 <= waited <= 4.0, waited
    (since, until), = watch.gaps
    assert until == back.vehicle_time_s and 1.8 <= until - since <= 3.0, watch.gaps
    assert watch.lost_since_s is None
    assert [line.split(" at t")[0].split(" since")[0] for line in lines] == ["link lost", "link back"], lines
    assert lines[0].startswith(f"link lost since t = {since:.1f} s")


def test_past_the_limit_the_watch_gives_up_on_the_vehicle_clock(link_through_relay) -> None:
    link, relay = link_through_relay
    watch = LinkWatch(gap_s=0.5, limit_s=1.5)
    last = _positions(watch, link, 1.2)
    relay.blackout(6.0)
    began = time.monotonic()
    with pytest.raises(LinkLimitReached) as err:
        watch.next_position(link, last + 0.05)
    assert 1.4 <= time.monotonic() - began <= 3.0  # the peer's clock runs at 1x: 1.5 s of vehicle time
    assert err.value.silent_s >= 1.5 and watch.lost_since_s is not None
    assert "no position from the vehicle for" in str(err.value)


def test_a_closed_link_is_not_an_outage(link_through_relay) -> None:
    link, _ = link_through_relay
    watch = LinkWatch(gap_s=0.5, limit_s=30.0)
    last = _positions(watch, link, 0.3)
    link.close()
    began = time.monotonic()
    with pytest.raises(LinkClosed):
        watch.next_position(link, last + 0.05)
    assert time.monotonic() - began < 1.0 and watch.gaps == []


@pytest.mark.parametrize("gap, limit", [(0.0, 10.0), (5.0, 1.0), (1.0, float("inf"))])
def test_bad_gap_or_limit_is_refused_by_name(gap: float, limit: float) -> None:
    with pytest.raises(ValueError, match="link gap"):
        LinkWatch(gap_s=gap, limit_s=limit)
