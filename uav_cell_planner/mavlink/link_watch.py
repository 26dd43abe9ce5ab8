"""Telemetry gaps during a flight, on the vehicle's clock: link loss is not mission loss.

The autopilot flies its mission on its own; a silent link (a telemetry radio dropping for seconds)
only means that the project cannot see or correct it. :class:`LinkWatch` waits for the next
position without ending the flight: after :attr:`LinkWatch.gap_s` of silence it says ``link lost
since t`` once, keeps waiting, and says when telemetry is back (the closed loop resumes where the
vehicle is); only after :attr:`LinkWatch.limit_s` it gives up with :class:`LinkLimitReached`, and
the flight then stops commanding: it leaves the vehicle to its own failsafe and never commands a
mode over a link that comes back later on its own.

Both times are vehicle time (``time_boot_ms``), so that a flight behaves the same at every SITL
speed-up: a silence in wall time is converted with the rate at which the vehicle's clock ran
against the wall clock over the last positions (:class:`VehicleClockRate`; 1 on a real vehicle,
the speed-up in SITL). Wall time is used only for what concerns the link itself: a silence
shorter than :data:`MIN_WALL_GAP_S` is not a lost link. When positions return, the gap recorded is
the one on the vehicle's clock (first position after minus last before); a silence that turns out
shorter than ``gap_s`` there (the vehicle's clock stood still too: a stalled simulator) is
dropped from the record.
"""
from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Callable

from .link import Telemetry, VehicleLink

#: Vehicle time without a position after which the link counts as lost (and it is said), s.
DEFAULT_GAP_S = 2.0
#: Vehicle time without a position after which the flight stops commanding, s (documented limit).
DEFAULT_LIMIT_S = 120.0
#: Shortest wall-clock silence that counts as a lost link, s: a link, not the vehicle, is silent
#: (at a SITL speed-up ``gap_s`` alone would be a fraction of a second, a stall of a loaded machine).
MIN_WALL_GAP_S = 1.0


class LinkLimitReached(RuntimeError):
    """No position for longer than the limit: the flight stops commanding (vehicle time ``since_s``)."""

    def __init__(self, since_s: float, silent_s: float) -> None:
        super().__init__(f"no position from the vehicle for {silent_s:.0f} s of vehicle time "
                         f"(since vehicle time {since_s:.1f} s)")
        self.since_s, self.silent_s = since_s, silent_s


class LinkClosed(RuntimeError):
    """The link was closed under the flight (by this process: a stop, a shutdown)."""


class VehicleClockRate:
    """Vehicle seconds per wall second over the last ``window_s`` of wall time (1.0 until measured).

    :param window_s: wall time the rate is measured over, s.
    """

    def __init__(self, window_s: float = 10.0) -> None:
        self.window_s = window_s
        self._samples: deque[tuple[float, float]] = deque()  # (wall s, vehicle s)

    def add(self, wall_s: float, vehicle_s: float) -> None:
        """One position: its arrival (monotonic wall time, s) and its vehicle time, s."""
        if self._samples and vehicle_s <= self._samples[-1][1]:
            return
        self._samples.append((wall_s, vehicle_s))
        while len(self._samples) > 2 and wall_s - self._samples[1][0] > self.window_s:
            self._samples.popleft()

    @property
    def rate(self) -> float:
        """Vehicle s per wall s (clamped to 0.1 .. 1000); 1.0 with less than 1 s of wall time seen."""
        if len(self._samples) < 2:
            return 1.0
        (w0, v0), (w1, v1) = self._samples[0], self._samples[-1]
        if w1 - w0 < 1.0:
            return 1.0
        return min(1000.0, max(0.1, (v1 - v0) / (w1 - w0)))


@dataclass
class LinkWatch:
    """Waits for positions during a flight and keeps the record of the gaps (vehicle time, s).

    :param gap_s: silence after which the link counts as lost.  :param limit_s: silence after
        which :meth:`next_position` raises :class:`LinkLimitReached`.
    :param log: where ``link lost since ...`` and ``link back ...`` go.
    :param gaps: ``(since, back)`` vehicle times of every gap longer than ``gap_s`` (``back`` NaN while lost).
    """

    gap_s: float = DEFAULT_GAP_S
    limit_s: float = DEFAULT_LIMIT_S
    log: Callable[[str], None] = lambda s: None
    gaps: list[tuple[float, float]] = field(default_factory=list)
    clock: VehicleClockRate = field(default_factory=VehicleClockRate)
    to_mission_s: Callable[[float], float] = lambda vt: vt

    def __post_init__(self) -> None:
        if not (0 < self.gap_s <= self.limit_s and math.isfinite(self.limit_s)):
            raise ValueError(f"link gap {self.gap_s} s and limit {self.limit_s} s must be 0 < gap <= limit < inf")

    @property
    def lost_since_s(self) -> float | None:
        """Vehicle time of the last position before the current outage, or None while the link is up."""
        return self.gaps[-1][0] if self.gaps and math.isnan(self.gaps[-1][1]) else None

    def next_position(self, link: VehicleLink, after_s: float) -> Telemetry:
        """The first position newer than vehicle time ``after_s``, however long the link is silent (up to the limit).

        :raises LinkLimitReached: no position for :attr:`limit_s` of vehicle time.
        :raises LinkClosed: the link was closed.
        """
        waited_wall = 0.0
        while True:
            rate = self.clock.rate
            step = max(0.05, min(0.5, self.gap_s / rate, MIN_WALL_GAP_S))
            began = time.monotonic()
            t = link.wait_for(lambda s: s.vehicle_time_s > after_s, step)
            if t is not None:
                self.clock.add(time.monotonic(), t.vehicle_time_s)
                self._heard(t.vehicle_time_s)
                return t
            if link.closed:
                raise LinkClosed("the vehicle link was closed")
            waited_wall += time.monotonic() - began
            silent = waited_wall * rate
            if silent >= self.gap_s and waited_wall >= MIN_WALL_GAP_S and self.lost_since_s is None:
                self.gaps.append((after_s, math.nan))
                self.log(f"link lost since t = {self.to_mission_s(after_s):.1f} s (vehicle time {after_s:.1f} s): "
                         f"the vehicle flies its mission on its own; waiting up to {self.limit_s:g} s")
            if silent >= self.limit_s:
                raise LinkLimitReached(after_s, silent)

    def _heard(self, vehicle_s: float) -> None:
        since = self.lost_since_s
        if since is None:
            return
        if vehicle_s - since < self.gap_s:  # the vehicle's clock stood still as well: not an outage
            self.gaps.pop()
            self.log(f"link back at t = {self.to_mission_s(vehicle_s):.1f} s: only {vehicle_s - since:.1f} s of "
                     f"vehicle time passed (the vehicle's clock stalled too): not counted as an outage")
            return
        self.gaps[-1] = (since, vehicle_s)
        self.log(f"link back at t = {self.to_mission_s(vehicle_s):.1f} s after {vehicle_s - since:.1f} s "
                 f"of vehicle time: the closed loop resumes where the vehicle is")


__all__ = ["DEFAULT_GAP_S", "DEFAULT_LIMIT_S", "MIN_WALL_GAP_S", "LinkClosed", "LinkLimitReached", "LinkWatch", "VehicleClockRate"]
