"""A stream of moving UEs on ``ue_state``: which cloud to send when (the timing of ``layout_publisher``'s
``ue_motion:=random_waypoint`` mode; no node here, the node calls :meth:`UeStateStream.due`).

Cloud i holds the UEs at mission time ``t_i = i / rate`` (s), i = 0, 1, ... while ``t_i <= duration``,
stamped ``start + t_i`` (ns of ROS time), the mission clock of the planner with ``mission_start_time`` =
the same start (doc/ros.md, "Moving UEs": a cloud's positions hold at stamp - mission start). Cloud 0 is
due at once (a start in the future gets the positions of mission time 0 ahead of it, so the planner can
plan before the start); cloud i > 0 when the clock reaches ``start + t_i``. A late call sends only the
newest due cloud (``ue_state`` is latched with depth 1: older ones would be overwritten anyway).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.ue_motion import RandomWaypointUes
from .ue_state import NS_PER_S


@dataclass(frozen=True)
class StreamTiming:
    """:param rate_hz: clouds per second of mission time (> 0). :param duration_s: last mission time sent, s.
    :param start_ns: ROS time of mission time 0, ns; None: the time the stream begins."""

    rate_hz: float
    duration_s: float
    start_ns: int | None = None


class UeStateStream:
    """The clouds of ``motion`` at ``timing`` (see the module docstring), started at ROS time ``now_ns``."""

    def __init__(self, motion: RandomWaypointUes, timing: StreamTiming, now_ns: int) -> None:
        self.motion = motion
        self.timing = timing
        self.start_ns = int(now_ns) if timing.start_ns is None else int(timing.start_ns)
        self.last = int(math.floor(timing.duration_s * timing.rate_hz + 1e-9))  # index of the last cloud
        self.sent = -1  # index of the last cloud sent

    @property
    def done(self) -> bool:
        """Every cloud up to the duration has been sent."""
        return self.sent >= self.last

    def due(self, now_ns: int) -> tuple[int, np.ndarray, np.ndarray, int] | None:
        """``(index, positions (K, 2) m, velocities (K, 2) m/s, stamp ns)`` of the newest cloud due at ROS time
        ``now_ns`` and not sent yet, or None."""
        elapsed_s = (int(now_ns) - self.start_ns) / NS_PER_S
        index = min(self.last, max(0, int(math.floor(elapsed_s * self.timing.rate_hz + 1e-9))))
        if index <= self.sent:
            return None
        self.sent = index
        t_s = index / self.timing.rate_hz
        xy, velocity = self.motion.state_at(t_s)
        return index, xy, velocity, self.start_ns + int(round(t_s * NS_PER_S))
