"""Watching a vehicle fly its mission by itself (started by a ground station): when it passes L_s and L_f."""
from __future__ import annotations

import math

import numpy as np

from uav_cell_planner.mavlink.flight import vehicle_xy
from uav_cell_planner.mavlink.flyable import FlyableMission
from uav_cell_planner.mavlink.geodesy import GeoOrigin
from uav_cell_planner.mavlink.link import VehicleLink


def fly_observed(link: VehicleLink, mission: FlyableMission, origin: GeoOrigin, timeout_s: float) -> tuple[float, float]:
    """(arrival on the mission clock, s; miss distance, m) of the mission the vehicle flies by itself:
    the clock starts when it crosses the line through L_s normal to the run-up, the arrival is its
    closest approach to L_f (positions interpolated)."""
    start, goal = mission.reference.xy_m[0], mission.reference.xy_m[-1]
    u = (start - mission.runup_xy_m) / np.hypot(*(start - mission.runup_xy_m))
    t0, prev, best = math.nan, None, (math.inf, math.nan)
    last = link.telemetry().vehicle_time_s
    began = last
    while True:
        t = link.wait_for(lambda s: s.vehicle_time_s > last, 10.0)
        assert t is not None, "no position from the vehicle"
        last = t.vehicle_time_s
        xy = vehicle_xy(t, origin)
        if math.isnan(t0):
            along = float((xy - start) @ u)
            if along >= 0:
                t0 = t.vehicle_time_s if prev is None else prev[0] + (t.vehicle_time_s - prev[0]) * (
                    -float((prev[1] - start) @ u)) / (along - float((prev[1] - start) @ u))
        elif prev is not None:
            d = xy - prev[1]
            k = min(1.0, max(0.0, float((goal - prev[1]) @ d) / max(float(d @ d), 1e-9)))
            miss = float(np.hypot(*(prev[1] + k * d - goal)))
            if miss < best[0]:
                best = (miss, prev[0] + k * (t.vehicle_time_s - prev[0]) - t0)
            if best[0] < 10.0 and miss > best[0] + 5.0:
                return best[1], best[0]
        prev = (t.vehicle_time_s, xy)
        assert last - began < timeout_s, f"the vehicle did not pass L_f within {timeout_s:g} s"
