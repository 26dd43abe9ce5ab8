#!/usr/bin/env python3
"""Offline figures of the switch latency in flight on ArduCopter (issue 19 item 1): over all change times.

Run: ``.venv/bin/python benchmarks/bench_switch_latency.py [--step 0.5]``. For the node's missions
(paper layout, seed 1; T = 120, 240 and 320 s; delta = 8 s, ``replan_margin`` 4 s) built as the node
builds them for ArduCopter (spline legs, their items timed for half WPNAV_ACCEL, 2x spare items), and a
layout change at every ``--step`` s of mission time up to T - 20 s, it takes the vehicle on schedule
(on the flown plan, flying to the waypoint whose arrival and hold are still ahead), reads the flight
clock's rule (:func:`uav_cell_planner.mavlink.restart_gate.restart_switch`, the hold rule of
:func:`uav_cell_planner.core.replan_state.switches_in_hold`) and prints, per mission:

- the latency from the change to the rest's first step (median / p90 / max, share <= 20 s = 2 delta +
  margin, the issue's bound), keeping the waypoint flown to (the rule before) and now (also cutting its
  leg, :func:`uav_cell_planner.mavlink.flyable.continue_mission` with ``cut_leg``), and how many of the
  changes later than that fall where the waypoint flown to lies within the restart's room (the write waits);
- for each change now, the rest planned on another layout (seed 9) and built into the mission the node
  writes: the share that cuts a leg, the items written (each a restart of ArduCopter's leg), and the
  room the restarted leg has: how far ahead of the vehicle at the write (on schedule, ``t + margin`` or
  once the gate lets it go) the NAV item at the seq it flies to lies, against :func:`~uav_cell_planner.mavlink.restart_gate.restart_room_m`.

No vehicle flies here: what a restart costs in the air is measured on SITL (doc/mavlink.md).
"""
from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from uav_cell_planner.core import InfeasibleRemainderError, Mission, Planner, random_layout  # noqa: E402
from uav_cell_planner.core.replan_state import earliest_cut_s, switch_at, switches_in_hold  # noqa: E402
from uav_cell_planner.mavlink.autopilot import ARDUCOPTER  # noqa: E402
from uav_cell_planner.mavlink.build import BuildOptions, build_for_plan  # noqa: E402
from uav_cell_planner.mavlink.flight import HOLDING_BELOW_MPS  # noqa: E402
from uav_cell_planner.mavlink.geodesy import DEFAULT_ORIGIN  # noqa: E402
from uav_cell_planner.mavlink.limits import VehicleLimits  # noqa: E402
from uav_cell_planner.mavlink.restart_gate import ahead_m, restart_room_m, restart_switch  # noqa: E402

#: ArduCopter SITL's limits at default tuning (WPNAV_SPEED_... as read by the session), m/s, m/s^2.
LIMITS = VehicleLimits(speed_mps=17.7, accel_mps2=2.5, jerk_mps3=1.0, angle_max_deg=60.0, wp_radius_m=2.0)
MARGIN_S = 4.0
BOUND_S = 20.0


def _figures(latency: list[float]) -> str:
    a = np.asarray(latency)
    return (f"{statistics.median(a):5.1f} / {np.percentile(a, 90):5.1f} / {a.max():5.1f} s, "
            f"{100.0 * np.mean(a <= BOUND_S + 1e-9):3.0f} %")


def one_mission(duration_s: float, step_s: float) -> None:
    mission = Mission(duration=duration_s)
    plan = Planner(mission, random_layout(1, 4, 100, mission.area)).plan("pf")
    other = Planner(mission, random_layout(9, 4, 100, mission.area))
    options = BuildOptions(kind="vehicle", origin=DEFAULT_ORIGIN, spare_factor=2, legs="spline",
                           spline_accel=ARDUCOPTER.spline_accel_scale, cut_legs=True)
    flying = build_for_plan(plan, options, LIMITS)
    b, ref = flying.built, flying.reference
    accel, scale = LIMITS.accel_mps2, ARDUCOPTER.restart_speed_up_scale
    before: list[float] = []
    now: list[float] = []
    late_close = 0  # later than the bound with the waypoint flown to within the restart's room
    cuts, written, short_room = 0, [], []
    for t in np.arange(0.0, duration_s - BOUND_S, step_s):
        xy = np.array([np.interp(t, ref.times_s, ref.xy_m[:, k]) for k in (0, 1)])
        v = np.array([np.interp(t, ref.times_s, ref.velocity_mps[:, k]) for k in (0, 1)])
        speed = float(np.hypot(*v))
        w = int(np.flatnonzero(b.arrival_s + b.hold_s > t)[0])  # the waypoint flown to (or held at)
        clear = ahead_m(xy, v, b.nav_xy_m[w]) >= restart_room_m(speed, accel, scale)
        earliest, cut = restart_switch(b, float(t), w, clear, speed, accel, scale)
        holding = b.hold_s[w] > 0 and b.arrival_s[w] - 1.0 <= t and speed < HOLDING_BELOW_MPS
        if holding and switches_in_hold(float(b.arrival_s[w] + b.hold_s[w]), float(t)):
            earliest, cut = float(t), None
        try:
            kept_only = switch_at(plan, float(t), MARGIN_S, earliest_s=earliest, after_first_step=True)
            switch = switch_at(plan, float(t), MARGIN_S, earliest_s=earliest_cut_s(earliest, float(t), MARGIN_S, cut),
                               after_first_step=True)
        except InfeasibleRemainderError:
            continue
        before.append(kept_only.time_s - t)
        now.append(switch.time_s - t)
        late_close += bool(now[-1] > BOUND_S + 1e-9 and not clear)
        start_xy, start_v = (b.nav_xy_m[w], np.zeros(2)) if cut is None else (switch.xy_m, switch.velocity_mps)
        try:
            rest = other.plan_remainder("pf", from_step=switch.step, from_cell=switch.cell, start_xy=start_xy,
                                        start_velocity=start_v)
            cm = build_for_plan(rest, options, LIMITS, flying)
        except (InfeasibleRemainderError, ValueError):
            continue  # too late for a rest (the goal), or nothing left to continue from (the run-out)
        nb = cm.built
        cuts += bool(nb.meta["cuts_leg"])
        written.append(nb.meta["changed_through_seq"] - nb.meta["changed_from_seq"] + 1)
        # The write on schedule at t + margin (or when the gate lets it go): the NAV item at the seq the
        # vehicle then flies to.
        tw = max(t + MARGIN_S, cut[0]) if cut is not None else t + MARGIN_S
        xw = np.array([np.interp(tw, ref.times_s, ref.xy_m[:, k]) for k in (0, 1)])
        vw = np.array([np.interp(tw, ref.times_s, ref.velocity_mps[:, k]) for k in (0, 1)])
        ww = int(np.flatnonzero(b.arrival_s + b.hold_s > tw)[0])
        seq = int(b.nav_seq[ww])
        nw = np.flatnonzero(nb.nav_seq == seq)
        if nw.size and seq >= nb.meta["changed_from_seq"] and float(np.hypot(*vw)) > 1.0:
            room = ahead_m(xw, vw, nb.nav_xy_m[int(nw[0])])
            short_room.append(room - restart_room_m(float(np.hypot(*vw)), accel, scale))
    short = np.asarray(short_room)
    print(f"T = {duration_s:g} s, {len(now)} change times every {step_s:g} s:")
    print(f"  latency, keeping the waypoint flown to: {_figures(before)}")
    print(f"  latency, or cutting its leg (now):     {_figures(now)}; later than {BOUND_S:g} s: "
          f"{int(np.sum(np.asarray(now) > BOUND_S + 1e-9))}, {late_close} of them within the restart's room "
          f"of the waypoint flown to")
    print(f"  rests that cut a leg: {100.0 * cuts / max(1, len(written)):.0f} %; items written: median "
          f"{statistics.median(written):g}, max {max(written)}")
    if short.size:
        print(f"  writes to a changed item flown to: {short.size}; room beyond the restart's: min {short.min():.1f} m, "
              f"{np.sum(short < 0)} short of it")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--step", type=float, default=0.5, help="change times every STEP s of mission time")
    args = parser.parse_args()
    for duration in (120.0, 240.0, 320.0):
        one_mission(duration, args.step)


if __name__ == "__main__":
    main()
