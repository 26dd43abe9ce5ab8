"""Missions built for a vehicle's waypoint controller (mavlink/flyable.py, limits.py) and the
closed-loop schedule tracker (mavlink/schedule.py): pure, no vehicle."""
from __future__ import annotations

import math

import numpy as np
import pytest

from uav_cell_planner.core import Mission, Planner, Trajectory, random_layout, sample_times
from uav_cell_planner.mavlink.flyable import MAV_CMD_NAV_SPLINE_WAYPOINT, MissionRefused, build_flyable_mission
from uav_cell_planner.mavlink.geodesy import DEFAULT_ORIGIN
from uav_cell_planner.mavlink.limits import VehicleLimits, accel_time
from uav_cell_planner.mavlink.mission import MAV_CMD_NAV_WAYPOINT, fly
from uav_cell_planner.mavlink.schedule import ScheduleTracker

LIMITS = VehicleLimits(speed_mps=17.7, accel_mps2=2.5, jerk_mps3=1.0, angle_max_deg=60.0, wp_radius_m=2.0)


@pytest.fixture(scope="module")
def plan():
    return Planner(Mission(), random_layout(seed=1, n_mbs=4, n_ues=100)).plan("pf")


@pytest.fixture(scope="module")
def reference(plan):
    return plan.trajectory(sample_times(plan.mission.duration, 0.5))


def test_accel_time_closed_forms() -> None:
    assert accel_time(12.5, 2.5, 1.0) == pytest.approx(12.5 / 2.5 + 2.5)  # the acceleration limit is reached
    assert accel_time(1.0, 2.5, 1.0) == pytest.approx(2.0)                 # jerk only: 2 sqrt(dv / j)
    assert accel_time(6.25, 2.5, 1.0) == pytest.approx(5.0)                # both forms meet at a^2 / j
    assert LIMITS.accel_distance(12.5) == pytest.approx(0.5 * 12.5 * 7.5)


def test_too_fast_for_the_vehicle_is_refused_naming_the_limit(reference) -> None:
    slow = VehicleLimits(speed_mps=10.0)
    with pytest.raises(MissionRefused, match=r"needs 17\.\d+ m/s .*WPNAV_SPEED allows 10\.00 m/s") as err:
        build_flyable_mission(reference, DEFAULT_ORIGIN, 120.0, slow, smooth=True)
    assert err.value.limit == "WPNAV_SPEED"


def test_acceleration_beyond_the_lean_angle_is_refused(reference) -> None:
    tilted = VehicleLimits(angle_max_deg=1.0)  # g tan(1 deg) = 0.17 m/s^2
    with pytest.raises(MissionRefused, match="ANGLE_MAX") as err:
        build_flyable_mission(reference, DEFAULT_ORIGIN, 120.0, tilted, smooth=True)
    assert err.value.limit == "ANGLE_MAX"
    # Below WPNAV_ACCEL only: flown (the loop absorbs the S-curve's lag), not refused.
    build_flyable_mission(reference, DEFAULT_ORIGIN, 120.0, VehicleLimits(accel_mps2=1.0), smooth=True)


def test_mission_shape_run_up_legs_run_out(plan, reference) -> None:
    fm = build_flyable_mission(reference, DEFAULT_ORIGIN, 120.0, LIMITS, smooth=True)
    b = fm.built
    nav = [fm.items[s] for s in b.nav_seq]
    # Run-up and run-out straight, the curve between them splines with param4 = 0 (ArduCopter refuses NaN).
    assert nav[0].command == nav[-1].command == MAV_CMD_NAV_WAYPOINT
    assert all(it.command == MAV_CMD_NAV_SPLINE_WAYPOINT and it.param4 == 0.0 for it in nav[1:-1])
    start, goal = reference.xy_m[0], reference.xy_m[-1]
    assert np.allclose(b.nav_xy_m[1], start, atol=0.02) and fm.start_seq == b.nav_seq[1]
    assert np.allclose(b.nav_xy_m[-2], goal, atol=0.02) and fm.goal_seq == b.nav_seq[-2]
    # The run-up lies on the line of the first leg, long enough to reach its speed from a hover.
    first = b.nav_xy_m[2] - b.nav_xy_m[1]
    run_in = b.nav_xy_m[1] - b.nav_xy_m[0]
    v0 = b.leg_speed_mps[1]
    assert np.hypot(*run_in) >= LIMITS.accel_distance(v0) * 2 - 0.05
    u, w = first / np.hypot(*first), run_in / np.hypot(*run_in)
    assert abs(u[0] * w[1] - u[1] * w[0]) < 1e-6
    assert b.leg_speed_mps[0] == pytest.approx(v0, rel=1e-6)
    assert b.arrival_s[1] == pytest.approx(0.0, abs=1e-6) and b.arrival_s[-2] == pytest.approx(240.0, abs=1e-6)
    # Fewer and longer legs than the point-mass mission (69 waypoints at 0.5 m).
    assert len(b.nav_seq) < 30
    legs = np.diff(b.arrival_s[1:-1]) - b.hold_s[1:-2]
    moving = b.leg_speed_mps[1:-1] > 0.05
    assert np.all(legs[moving] > 2.0)
    assert fm.runup_s > LIMITS.accel_time(v0)


def test_mission_stays_within_the_merge_tolerance_at_every_sample(reference) -> None:
    fm = build_flyable_mission(reference, DEFAULT_ORIGIN, 120.0, LIMITS, smooth=True, tolerance_m=5.0,
                               max_tolerance_m=15.0)
    flown = fly(fm.items, DEFAULT_ORIGIN, start_time_s=float(fm.built.arrival_s[0]))
    err = np.hypot(*(flown.position(reference.times_s) - reference.xy_m).T)
    assert err.max() <= 15.0 + 0.05
    assert np.median(err) <= 5.0


def test_raw_dp_plan_is_flyable_without_acceleration_check(plan) -> None:
    raw = Planner(plan.mission, random_layout(seed=1, n_mbs=4, n_ues=100)).plan("pf", smoothing="none")
    ref = raw.trajectory(sample_times(raw.mission.duration, raw.mission.delta))
    fm = build_flyable_mission(ref, DEFAULT_ORIGIN, 120.0, LIMITS, smooth=False, legs="waypoint")
    assert all(fm.items[s].command == MAV_CMD_NAV_WAYPOINT for s in fm.built.nav_seq)
    assert math.isnan(fm.plan_accel_max_mps2)


def _straight(v: float = 10.0, duration: float = 100.0) -> Trajectory:
    t = np.arange(0.0, duration + 0.25, 0.5)
    xy = np.column_stack([v * t, np.zeros_like(t)])
    return Trajectory(t, xy, np.tile([v, 0.0], (t.size, 1)))


def test_tracker_on_plan_behind_and_ahead() -> None:
    tracker = ScheduleTracker(_straight(), max_speed_mps=17.7, catch_up_s=5.0, lead_s=1.0)
    on = tracker.update(10.0, np.array([100.0, 0.0]))
    assert on.late_s == pytest.approx(0.0, abs=1e-9) and on.error_m == pytest.approx(0.0, abs=1e-9)
    assert on.speed_cmd_mps == pytest.approx(10.0)
    behind = ScheduleTracker(_straight(), max_speed_mps=17.7, catch_up_s=5.0).update(10.0, np.array([80.0, 3.0]))
    assert behind.behind_m == pytest.approx(20.0) and behind.late_s == pytest.approx(2.0)
    assert behind.cross_m == pytest.approx(3.0) and behind.speed_cmd_mps == pytest.approx(14.0)
    ahead = ScheduleTracker(_straight(), max_speed_mps=17.7, catch_up_s=5.0).update(10.0, np.array([150.0, 0.0]))
    assert ahead.speed_cmd_mps == pytest.approx(tracker.min_speed)  # clamped, never backwards
    capped = ScheduleTracker(_straight(), max_speed_mps=12.0, catch_up_s=1.0).update(10.0, np.array([50.0, 0.0]))
    assert capped.speed_cmd_mps == pytest.approx(12.0)


def test_tracker_predicts_a_missed_deadline() -> None:
    tracker = ScheduleTracker(_straight(v=10.0), max_speed_mps=12.0)
    fine = tracker.update(50.0, np.array([450.0, 0.0]))  # 50 m behind: 550 m in 50 s fits at 12 m/s
    assert not fine.deadline_at_risk and fine.predicted_arrival_s == pytest.approx(100.0)
    late = ScheduleTracker(_straight(v=10.0), max_speed_mps=12.0).update(80.0, np.array([500.0, 0.0]))
    assert late.deadline_at_risk and late.predicted_arrival_s == pytest.approx(80.0 + 500.0 / 12.0)


def test_tracker_progress_is_monotone_on_a_path_that_comes_back() -> None:
    """Out and back along the same line: the vehicle near the turn is matched to the nearer time."""
    t = np.arange(0.0, 100.25, 0.5)
    x = np.where(t <= 50, 10 * t, 10 * (100 - t))
    ref = Trajectory(t, np.column_stack([x, np.zeros_like(t)]), np.zeros((t.size, 2)))
    tracker = ScheduleTracker(ref, max_speed_mps=17.7)
    for ts in np.arange(0.0, 90.0, 1.0):
        p = tracker.update(ts, tracker.planned_xy(ts))
        assert abs(p.late_s) < 1.0, ts


def test_closed_loop_mission_has_speed_items_only_for_its_run_up(plan) -> None:
    """The loop commands the speed from L_s on; each item written in flight costs speed, so a
    mission flown with the loop carries no per-leg speed items (about half the items)."""
    from uav_cell_planner.mavlink.mission import MAV_CMD_DO_CHANGE_SPEED
    from uav_cell_planner.mavlink.build import flyable_for

    loop = flyable_for(plan, DEFAULT_ORIGIN, LIMITS, holds=False)
    alone = flyable_for(plan, DEFAULT_ORIGIN, LIMITS, holds=True)
    speeds = [it.seq for it in loop.items if it.command == MAV_CMD_DO_CHANGE_SPEED]
    assert speeds and all(seq < loop.start_seq for seq in speeds)
    assert len(loop.items) < 0.7 * len(alone.items)
    assert [loop.items[s].command for s in loop.built.nav_seq] == [alone.items[s].command for s in alone.built.nav_seq]
    assert all(loop.items[s].x == alone.items[t].x for s, t in zip(loop.built.nav_seq, alone.built.nav_seq))
    assert [it.seq for it in loop.items] == list(range(len(loop.items)))


def test_continue_mission_keeps_the_flown_items_and_fits_the_padded_mission(plan) -> None:
    from uav_cell_planner.mavlink.flyable import changed_through, continue_mission, pad_mission
    from uav_cell_planner.mavlink.mission import MAV_CMD_DO_CHANGE_SPEED
    from uav_cell_planner.mavlink.build import flyable_for, reference_of

    flying = pad_mission(flyable_for(plan, DEFAULT_ORIGIN, LIMITS, holds=False), 2 * 40)
    other = Planner(plan.mission, random_layout(seed=9, n_mbs=4, n_ues=100))
    step = 12
    xy, v = plan.state_at(step * plan.mission.delta)
    rest = other.plan_remainder("pf", from_step=step, from_cell=plan.cell_at(step), start_xy=xy, start_velocity=v)
    cm = continue_mission(flying, reference_of(rest), DEFAULT_ORIGIN, keep_until_s=rest.start_time_s, smooth=True)
    kept = cm.built.meta["continues_at_seq"]
    assert cm.items[:kept + 1] == flying.items[:kept + 1]          # the vehicle's current items, unchanged
    assert len(cm.items) == len(flying.items)                       # written over the tail, same length
    assert [it.seq for it in cm.items] == list(range(len(cm.items)))
    assert cm.built.meta["continues_at_s"] <= rest.start_time_s
    # The reference is the flown plan until the switch, then the rest; the mission follows it. It is
    # the plan itself (a smoothed plan is flown as planned: the loop keeps its mode after the swap).
    ref = cm.reference
    assert ref is cm.plan_reference and not cm.timed_for_vehicle
    assert np.allclose(ref.xy_m[ref.times_s < rest.start_time_s], flying.reference.xy_m[
        flying.reference.times_s < rest.start_time_s])
    # Its waypoints lie on the reference at their planned times (the loop times the legs: a mission
    # flown with it has no per-leg speed items, so the kinematic model cannot fly it alone).
    b = cm.built
    planned = np.column_stack([np.interp(b.arrival_s, ref.times_s, ref.xy_m[:, 0]),
                               np.interp(b.arrival_s, ref.times_s, ref.xy_m[:, 1])])
    inside = (b.arrival_s >= 0) & (b.arrival_s <= plan.mission.duration)
    assert np.hypot(*(b.nav_xy_m - planned)[inside].T).max() <= 15.0 + 0.05
    # The spare items are the same no-op in both, so a partial write stops where the rest ends.
    last = changed_through(flying.items, cm.items, kept + 1)
    assert cm.built.meta["changed_through_seq"] == last  # what the node's partial write sends up to
    assert all(it.command == MAV_CMD_DO_CHANGE_SPEED and it.param2 == -1.0 for it in cm.items[last + 1:])
    assert kept + 1 <= last < len(cm.items) - 1 and cm.items[last + 1:] == flying.items[last + 1:]
    with pytest.raises(ValueError, match="room for"):  # an unpadded mission has no room for a longer rest
        continue_mission(flyable_for(plan, DEFAULT_ORIGIN, LIMITS, holds=False), reference_of(rest), DEFAULT_ORIGIN,
                         keep_until_s=8.0, smooth=True)


def test_continue_mission_with_holds_gives_the_kept_waypoint_the_rests_hold() -> None:
    """Open loop (holds): the last kept waypoint kept the old plan's hold, which hovered past the switch
    where the rest leaves (94 s there, leaving at 134 s for a rest that leaves at 96 s: 38 s late). It
    now holds until the rest leaves, and the partial write starts at it. (The rest here is the raw DP
    path flown as splines, ``smooth``, a reference that hovers; the raw path as straight legs with holds
    is refused in flight: :func:`test_raw_rest_with_holds_is_refused_naming_the_closed_loop`.)"""
    from uav_cell_planner.mavlink.flyable import changed_through, continue_mission, pad_mission
    from uav_cell_planner.mavlink.build import flyable_for, reference_of

    mission = Mission()
    plan = Planner(mission, random_layout(1, 4, 100, mission.area)).plan("pf", smoothing="none")
    step = 12  # inside the plan's hover (steps 5 to 21)
    assert (plan.cells[5] == plan.cells[21]).all() and (plan.cells[5:22] == plan.cells[5]).all()
    flying = pad_mission(flyable_for(plan, DEFAULT_ORIGIN, LIMITS, holds=True), 2 * 40)
    rest = Planner(mission, random_layout(9, 4, 100, mission.area)).plan_remainder(
        "pf", from_step=step, from_cell=plan.cell_at(step), smoothing="none")
    assert not (rest.cells[1] == rest.cells[0]).all(), "the rest leaves at once"
    cm = continue_mission(flying, reference_of(rest), DEFAULT_ORIGIN, keep_until_s=rest.start_time_s,
                          smooth=True, holds=True)
    b, kept = cm.built, cm.built.meta["continues_at_seq"]
    w = int(np.searchsorted(b.nav_seq, kept))
    old_hold = flying.items[kept].param1
    assert b.arrival_s[w] + old_hold > rest.start_time_s + 30  # the stale hold would leave 38 s late
    new_hold = cm.items[kept].param1
    assert new_hold == round(new_hold) and abs(b.arrival_s[w] + new_hold - rest.start_time_s) <= 1.0
    assert b.hold_s[w] == pytest.approx(new_hold, abs=1.0)
    assert cm.items[:kept] == flying.items[:kept]  # the items before it, unchanged
    assert b.meta["changed_from_seq"] == kept
    assert b.meta["changed_through_seq"] == changed_through(flying.items, cm.items, kept)
    # Without holds (the closed loop) every kept item stays the vehicle's own, and the write starts after them.
    loop = continue_mission(pad_mission(flyable_for(plan, DEFAULT_ORIGIN, LIMITS, holds=False), 2 * 40),
                            reference_of(rest), DEFAULT_ORIGIN, keep_until_s=rest.start_time_s, smooth=False)
    assert loop.built.meta["changed_from_seq"] == loop.built.meta["continues_at_seq"] + 1


def test_a_rest_that_begins_where_the_vehicle_holds_holds_there_until_it_begins() -> None:
    """Issue 19 item 1: a rest planned in a hold from where the vehicle holds (at rest) continues from
    that waypoint: the tail holds there until the rest begins and then flies the rest, never the old
    plan's creep away from the hold and back (a turn back at walking speed, measured on ArduCopter
    SITL: 95 degrees within 5 s of the switch)."""
    from uav_cell_planner.core.replan_state import switch_at
    from uav_cell_planner.mavlink.build import BuildOptions, build_for_plan

    mission = Mission(duration=320.0)
    plan = Planner(mission, random_layout(1, 4, 100, mission.area)).plan("pf")
    options = BuildOptions(kind="vehicle", origin=DEFAULT_ORIGIN, spare_factor=2, legs="spline")
    flying = build_for_plan(plan, options, LIMITS)
    b = flying.built
    w = int(np.flatnonzero((b.arrival_s <= 100.0) & (b.arrival_s + b.hold_s >= 130.0))[0])  # the hold at t = 100 s
    hover = b.nav_xy_m[w]
    switch = switch_at(plan, 100.0, 4.0, earliest_s=100.0)
    rest = Planner(mission, random_layout(9, 4, 100, mission.area)).plan_remainder(
        "pf", from_step=switch.step, from_cell=switch.cell, start_xy=hover, start_velocity=np.zeros(2))
    cm = build_for_plan(rest, options, LIMITS, flying)
    nb = cm.built
    assert nb.meta["continues_at_seq"] == int(b.nav_seq[w]) and np.allclose(nb.nav_xy_m[w], hover)
    assert cm.items[:int(b.nav_seq[w])] == flying.items[:int(b.nav_seq[w])]
    # The plan flown from the hold on is the hold, then the rest: never further from the rest's path than
    # the mission's tolerance (the old plan crept away from the hold: up to its distance at the switch).
    ref = cm.plan_reference
    later = (ref.times_s >= b.arrival_s[w]) & (ref.times_s <= rest.start_time_s)
    assert np.allclose(ref.xy_m[later], hover, atol=1e-6)
    t_rest = np.asarray(rest.trajectory(ref.times_s[ref.times_s >= rest.start_time_s]).xy_m)
    np.testing.assert_allclose(ref.xy_m[ref.times_s >= rest.start_time_s], t_rest, atol=1e-6)
    # The mission's waypoints after the hold follow the rest's path, not back through the old creep.
    after = nb.nav_xy_m[w + 1:w + 4]
    flown = rest.trajectory(np.linspace(rest.start_time_s, mission.duration, 2000)).xy_m
    assert max(float(np.min(np.hypot(*(flown - p).T))) for p in after) <= 5.0 + 1e-6


def test_raw_rest_with_holds_is_refused_naming_the_closed_loop() -> None:
    """Flown on ArduCopter SITL through the node (paper mission, raw DP path, loop off, layout replaced at
    t = 30 s) the rewritten mission reached L_f 38 s late (+16 %; the same mission not rewritten +3.9 %);
    with the loop +1.3 %. So that combination is refused by name, and the node keeps flying the mission
    it has."""
    from uav_cell_planner.mavlink.flyable import continue_mission, pad_mission
    from uav_cell_planner.mavlink.build import flyable_for, reference_of

    mission = Mission()
    plan = Planner(mission, random_layout(1, 4, 100, mission.area)).plan("pf", smoothing="none")
    flying = pad_mission(flyable_for(plan, DEFAULT_ORIGIN, LIMITS, holds=True), 2 * 40)
    rest = Planner(mission, random_layout(9, 4, 100, mission.area)).plan_remainder(
        "pf", from_step=6, from_cell=plan.cell_at(6), smoothing="none")
    with pytest.raises(MissionRefused, match=r"closed loop \(mavlink_closed_loop: true\).*38 s \(16 %\) late") as refused:
        continue_mission(flying, reference_of(rest), DEFAULT_ORIGIN, keep_until_s=rest.start_time_s,
                         smooth=False, holds=True)
    assert refused.value.limit == "mavlink_closed_loop"


def _ramp_then_cruise_m(u: float, v: float, a: float, tau: float) -> float:
    """Distance, m, of a leg entered at u, ramped at a towards v (reached or not within tau), then cruising."""
    t_r = min(abs(v - u) / a, tau)
    reached = u + math.copysign(a * t_r, v - u)
    return (u + reached) / 2 * t_r + reached * (tau - t_r)


@pytest.mark.parametrize("accel", [0.5, 1.25])
def test_spline_items_are_timed_for_the_along_track_acceleration(plan, accel) -> None:
    """Issue 20 item 4: each spline leg's DO_CHANGE_SPEED is the cruise speed that, entered at the
    speed of the leg before (0 after a hold) and ramped at ``accel``, covers the leg in its planned time
    where that is possible; never below the leg's average; the run-up keeps its own speed."""
    from uav_cell_planner.mavlink.flyable import spline_item_speeds
    from uav_cell_planner.mavlink.mission import MAV_CMD_DO_CHANGE_SPEED

    limits = VehicleLimits(speed_mps=17.7, accel_mps2=2.5, jerk_mps3=1.0)
    reference = plan.trajectory(sample_times(plan.mission.duration, 0.5))
    plain = build_flyable_mission(reference, DEFAULT_ORIGIN, 60.0, limits, smooth=True, legs="spline")
    timed = build_flyable_mission(reference, DEFAULT_ORIGIN, 60.0, limits, smooth=True, legs="spline",
                                  spline_accel_mps2=accel)
    b, p = timed.built, plain.built
    assert [(i.seq, i.command) for i in b.items] == [(i.seq, i.command) for i in p.items]  # only speeds change
    lengths = np.hypot(*np.diff(b.nav_xy_m, axis=0).T)
    tau = b.arrival_s[1:] - (b.arrival_s[:-1] + b.hold_s[:-1])
    assert b.leg_speed_mps[0] == p.leg_speed_mps[0]  # the run-up
    checked = raised = 0
    for w in range(1, lengths.size):
        item = b.items[int(b.nav_seq[w]) + 1]
        if item.command != MAV_CMD_DO_CHANGE_SPEED:
            assert b.leg_speed_mps[w] == b.leg_speed_mps[w - 1]
            continue
        assert item.param2 == pytest.approx(b.leg_speed_mps[w])
        average = lengths[w] / tau[w]
        assert b.leg_speed_mps[w] >= average * (1 - 1e-6)
        u = 0.0 if b.hold_s[w] > 0 else float(b.leg_speed_mps[w - 1])
        v = float(b.leg_speed_mps[w])
        if average > u and v > average * (1 + 1e-6):
            raised += 1
            if v < u + accel * tau[w] * (1 - 1e-6):  # reachable: the modelled leg takes its planned time
                assert _ramp_then_cruise_m(u, v, accel, tau[w]) == pytest.approx(lengths[w], rel=1e-5)
                checked += 1
    assert raised >= 1 and checked >= 1, (raised, checked)
    # Straight legs and PX4 missions are not touched.
    straight = build_flyable_mission(reference, DEFAULT_ORIGIN, 60.0, limits, smooth=True, legs="waypoint",
                                     spline_accel_mps2=accel)
    untimed = build_flyable_mission(reference, DEFAULT_ORIGIN, 60.0, limits, smooth=True, legs="waypoint")
    assert [repr(i) for i in straight.items] == [repr(i) for i in untimed.items]  # (NaN yaw: compare the text)
    with pytest.raises(ValueError, match="accel_mps2 must be > 0"):
        spline_item_speeds(b, 0.0)


def test_a_rest_that_begins_on_a_leg_cuts_it_where_it_begins_keeping_its_seq_a_waypoint() -> None:
    """Issue 19 item 1: a rest that begins on a long leg (T = 240 s, its first run: 189 m at 12.6 m/s,
    the rest at t = 8 s) takes over there. Built with ``cut_leg`` (ArduCopter), the leg's NAV item moves
    to where the rest begins and stays a NAV item of the same kind, so the vehicle flying to it flies on
    to the rest; the items before it stay as they are. Built from the waypoint before (no cut), that
    item became a speed item: ArduCopter, restarting its leg at that seq, then skipped ahead (measured
    on SITL: from item 4 to 34 of 84, 250 m off the plan)."""
    from uav_cell_planner.core.replan_state import switch_at
    from uav_cell_planner.mavlink.build import BuildOptions, build_for_plan
    from uav_cell_planner.mavlink.mission import MAV_FRAME_MISSION

    mission = Mission(duration=240.0)
    plan = Planner(mission, random_layout(1, 4, 100, mission.area)).plan("pf")
    options = BuildOptions(kind="vehicle", origin=DEFAULT_ORIGIN, spare_factor=2, legs="spline", cut_legs=True)
    flying = build_for_plan(plan, options, LIMITS)
    b = flying.built
    switch = switch_at(plan, 3.0, 4.0)  # the vehicle flies to the waypoint of t = 15 s, 189 m from L_s
    flown_to = int(np.searchsorted(b.arrival_s, 3.0))
    assert switch.time_s == 8.0 and b.arrival_s[flown_to] == pytest.approx(15.0)
    rest = Planner(mission, random_layout(9, 4, 100, mission.area)).plan_remainder(
        "pf", from_step=switch.step, from_cell=switch.cell, start_xy=switch.xy_m, start_velocity=switch.velocity_mps)
    cm = build_for_plan(rest, options, LIMITS, flying)
    nb, seq = cm.built, int(b.nav_seq[flown_to])
    assert nb.meta["cuts_leg"] and nb.meta["changed_from_seq"] == seq
    assert cm.items[:seq] == flying.items[:seq]                       # the items before it, unchanged
    assert cm.items[seq].command == flying.items[seq].command           # still a (spline) waypoint
    assert int(nb.nav_seq[flown_to]) == seq and nb.arrival_s[flown_to] == pytest.approx(switch.time_s)
    np.testing.assert_allclose(nb.nav_xy_m[flown_to], switch.xy_m, atol=0.05)  # where the rest begins
    assert [it.seq for it in cm.items] == list(range(len(cm.items))) and len(cm.items) == len(flying.items)
    # The waypoints after it follow the rest's path.
    flown = rest.trajectory(np.linspace(rest.start_time_s, mission.duration, 4000)).xy_m
    assert max(float(np.min(np.hypot(*(flown - p).T))) for p in nb.nav_xy_m[flown_to:-1]) <= 5.0 + 0.05
    # Without the cut, the rest is built from the waypoint behind the vehicle and the seq it flies to
    # holds another kind of item.
    old = build_for_plan(rest, BuildOptions(kind="vehicle", origin=DEFAULT_ORIGIN, spare_factor=2, legs="spline"),
                         LIMITS, flying)
    assert not old.built.meta["cuts_leg"] and old.built.meta["changed_from_seq"] <= seq
    assert old.items[seq].frame == MAV_FRAME_MISSION
