"""The in-flight replanning state on its own (issue 18 item 3): the switch rule and the earliest switch, the
committed state, the chains of plans flown, their mission starts and the history limit."""
from __future__ import annotations

import math

import numpy as np
import pytest

from uav_cell_planner.core import InfeasibleRemainderError, Mission, Planner, ScenarioError, random_layout
from uav_cell_planner.core.replan_state import (EARLIEST_SLACK_S, KEPT_WAYPOINTS, PLAN_HISTORY, ReplanState,
                                                earliest_cut_s, earliest_switch_s, switch_at, switch_step)

MISSION = Mission()  # delta = 8 s, T = 240 s, N = 30


@pytest.fixture(scope="module")
def flown():
    return Planner(MISSION, random_layout(1, 4, 30)).plan("pf")


@pytest.fixture(scope="module")
def rest(flown):
    """A rest of ``flown`` from step 13 (t = 104 s), on another layout."""
    return Planner(MISSION, random_layout(2, 4, 30)).replan(flown, 100.0)


def _target_step(delta, target):
    """The rule transcribed: the least integer i >= 0 with i * delta >= target, to 1e-9 of a step."""
    i = 0
    while i * delta < target - 1e-9 * delta:
        i += 1
    return i


def test_the_switch_is_the_first_step_boundary_at_or_after_now_plus_margin_and_the_earliest_switch(flown):
    rng = np.random.default_rng(0)
    delta = MISSION.delta
    for _ in range(400):
        now = float(rng.uniform(0.0, 200.0))
        margin = float(rng.choice([0.0, rng.uniform(0.0, 20.0)]))
        earliest = float(rng.choice([0.0, rng.uniform(0.0, 220.0)]))
        if rng.random() < 0.3:  # on a boundary exactly: that boundary, not the next
            now, margin = float(rng.integers(0, 25)) * delta, 0.0
        i = switch_step(flown, now, margin, earliest_s=earliest)
        target = max(now + margin, earliest)
        assert i == _target_step(delta, target)
        assert i * delta >= target - 1e-9 and (i == 0 or (i - 1) * delta < target)


def test_the_earliest_switch_keeps_the_next_waypoints_of_the_vehicles_mission():
    arrival = np.array([0.0, 20.0, 35.0, 80.0, 120.0, 240.0])  # mission times of the waypoints, s
    assert KEPT_WAYPOINTS == 2 and EARLIEST_SLACK_S == 1.0
    for flown_to in range(arrival.size + 2):  # past the end (a vehicle done with its items): the last
        expected = arrival[min(flown_to + 2, arrival.size - 1)] + 1.0
        assert earliest_switch_s(arrival, flown_to) == expected
        assert earliest_switch_s(arrival, flown_to, kept=0) == arrival[min(flown_to, arrival.size - 1)] + 1.0
    assert earliest_switch_s(arrival, 1) == 81.0  # flying to 20 s: keeps 35 s and 80 s
    with pytest.raises(ScenarioError, match="arrival_s must hold the waypoints' arrival times, got shape \\(0,\\)"):
        earliest_switch_s(np.array([]), 0)


def test_the_earliest_switch_only_delays(flown):
    assert switch_step(flown, 100.0, 2.0) == 13  # 102 s -> 104 s
    assert switch_step(flown, 100.0, 2.0, earliest_s=50.0) == 13  # earlier than now + margin: no effect
    assert switch_step(flown, 100.0, 2.0, earliest_s=104.0) == 13  # on the boundary
    assert switch_step(flown, 100.0, 2.0, earliest_s=104.5) == 14
    assert switch_step(flown, 0.0) == 0 and switch_step(flown, -30.0) == 0  # mission times are >= 0


def test_a_switch_before_the_flown_plans_first_step_is_refused_or_moved_after_it(flown, rest):
    assert rest.first_step == 13
    with pytest.raises(ScenarioError, match="switch step 12 .* is before the flying plan's first step 13"):
        switch_step(rest, 90.0)
    assert switch_step(rest, 100.0) == 13  # a lone replan may replace the rest from its own start
    # A rest continuing a chain takes over after the flown plan's first step (the node's rule).
    assert switch_step(rest, 90.0, after_first_step=True) == 14
    assert switch_step(rest, 100.0, after_first_step=True) == 14
    assert switch_step(rest, 120.0, after_first_step=True) == 15
    assert switch_step(flown, 0.0, after_first_step=True) == 1


def test_a_switch_past_the_deadline_is_infeasible_and_the_last_step_is_not(flown):
    assert switch_step(flown, 239.0, 1.0) == 30
    with pytest.raises(InfeasibleRemainderError, match=r"t = 248 s \(step 31, now 239 s \+ margin 5 s\) is past "
                                                       r"the deadline T = 240 s"):
        switch_step(flown, 239.0, 5.0)
    with pytest.raises(InfeasibleRemainderError, match="margin 0 s, not before 241 s\\) is past the deadline"):
        switch_step(flown, 10.0, earliest_s=241.0)
    # A shorter mission for the rest: its own deadline counts.
    with pytest.raises(InfeasibleRemainderError, match="past the deadline T = 160 s"):
        switch_step(flown, 161.0, mission=Mission(duration=160.0))


@pytest.mark.parametrize(("kwargs", "needle"), [
    ({"now_s": math.nan}, "now_s must be a finite number of seconds, got nan"),
    ({"now_s": True}, "now_s must be a finite number of seconds, got True"),
    ({"margin_s": math.inf}, "margin_s must be a finite number of seconds"),
    ({"earliest_s": "soon"}, "earliest_s must be a finite number of seconds, got 'soon'"),
    ({"margin_s": -1.0}, "margin_s must be >= 0 s, got -1"),
    ({"mission": Mission(delta=4.0, v_max=40.0)}, "delta 4 s differs from the flying plan's 8 s"),
])
def test_bad_switch_arguments_are_named(flown, kwargs, needle):
    args = {"now_s": 10.0, "margin_s": 0.0} | kwargs
    with pytest.raises(ScenarioError, match=needle):
        switch_step(flown, args.pop("now_s"), args.pop("margin_s"), **args)


def test_the_committed_state_is_the_flown_plans_own_at_the_switch(flown, rest):
    for plan in (flown, rest):
        for now in (100.0, 131.0, 200.0):
            switch = switch_at(plan, now, 3.0)
            assert switch.step == switch_step(plan, now, 3.0)
            assert switch.time_s == switch.step * MISSION.delta
            assert switch.cell == plan.cell_at(switch.step)
            xy, velocity = plan.state_at(switch.time_s)
            np.testing.assert_array_equal(switch.xy_m, xy)
            np.testing.assert_array_equal(switch.velocity_mps, velocity)


def test_chains_are_looked_up_by_plan_number_with_their_mission_start(flown, rest):
    state = ReplanState()
    assert 1 not in state and len(state) == 0 and state.sequences == ()
    state.record(1, [flown], 5_000)
    state.record(2, (flown, rest), 5_000)
    state.record(3, [rest], 7_000)  # a chain may start at a remainder (a chain of the caller's choosing)
    assert state.sequences == (1, 2, 3) and 2 in state and 4 not in state
    assert state.chain(1) == (flown,) and state.chain(2) == (flown, rest)
    assert state.mission_start_ns(1) == 5_000 and state.mission_start_ns(3) == 7_000
    with pytest.raises(KeyError):
        state.chain(4)
    with pytest.raises(KeyError):
        state.mission_start_ns(0)
    with pytest.raises(ScenarioError, match="take over at increasing times, got start times \\[104.0, 104.0\\] s"):
        state.record(4, (rest, rest), 0)
    with pytest.raises(ScenarioError, match="at least the plan itself"):
        state.record(4, (), 0)
    assert state.sequences == (1, 2, 3)  # a refused record changes nothing
    state.clear()
    assert len(state) == 0 and 1 not in state


@pytest.mark.parametrize("history", [0, 1, 3, PLAN_HISTORY])
def test_the_history_limit_keeps_the_newest_plans_only(flown, history):
    state = ReplanState(history)
    rng = np.random.default_rng(history)
    sequence = 0
    for _ in range(30):
        sequence += int(rng.integers(1, 3))  # plan numbers may skip (a failed plan is not recorded)
        state.record(sequence, [flown], sequence)
        held = state.sequences
        assert held[-1] == sequence and all(k >= sequence - history for k in held)
        assert len(held) <= history + 1
    assert ReplanState().history == PLAN_HISTORY == 8


@pytest.mark.parametrize("history", [-1, 2.5, True])
def test_a_bad_history_is_named(history):
    with pytest.raises(ScenarioError, match="history must be a count of plans >= 0"):
        ReplanState(history)


def test_a_rest_that_may_cut_the_leg_flown_takes_over_at_the_sooner_of_the_two():
    """Issue 19 item 1: the earliest switch after the waypoint kept (130 s) or, cutting the leg flown, the
    restart's room (7.7 s) after the write, which goes out after now + margin (100 + 4 s) and no sooner
    than the flight clock says (held back until the vehicle is past a close waypoint), whichever is sooner."""
    assert earliest_cut_s(130.0, 100.0, 4.0, (100.0, 7.7)) == pytest.approx(111.7)
    assert earliest_cut_s(130.0, 100.0, 4.0, (110.0, 7.7)) == pytest.approx(117.7)  # the write held to 110 s
    assert earliest_cut_s(110.0, 100.0, 4.0, (100.0, 7.7)) == 110.0
    assert earliest_cut_s(130.0, 100.0, 4.0, None) == 130.0
    with pytest.raises(ScenarioError, match="room_s"):
        earliest_cut_s(130.0, 100.0, 4.0, (100.0, math.nan))
    state = ReplanState()
    state.record(1, [Planner(MISSION, random_layout(1, 4, 30)).plan("pf")], 0)
    assert state.switch(1, MISSION, 100.0, 4.0, earliest_s=130.0).step == 17
    assert state.switch(1, MISSION, 100.0, 4.0, earliest_s=130.0, cut=(100.0, 7.7)).step == 14  # 112 s


def test_the_switch_of_a_chain_continues_its_last_plan_on_its_mission_clock(flown, rest):
    state = ReplanState()
    state.record(1, [flown], 0)
    state.record(2, (flown, rest), 0)
    assert state.switch(1, MISSION, 100.0, 2.0).step == 13
    assert state.switch(1, MISSION, 100.0, 2.0, earliest_s=130.0).step == 17
    # Plan 2 flies the rest from step 13: a switch at 100 s comes after its first step.
    switch = state.switch(2, MISSION, 100.0)
    assert switch.step == 14 and switch.cell == rest.cell_at(14)
    np.testing.assert_array_equal(switch.xy_m, rest.state_at(112.0)[0])
    for other in (Mission(duration=320.0), Mission(delta=4.0, v_max=40.0)):
        with pytest.raises(ScenarioError, match="delta and duration cannot change in flight \\(flying delta = 8 s, "
                                                "T = 240 s\\)"):
            state.switch(1, other, 100.0)
    with pytest.raises(InfeasibleRemainderError, match="past the deadline"):
        state.switch(2, MISSION, 239.0, 2.0)
    with pytest.raises(KeyError):
        state.switch(3, MISSION, 100.0)


def test_the_node_and_planner_replan_commit_to_the_same_state(flown):
    """Both decide the switch with the one rule: where the node's floor does not bite, the same rest."""
    planner = Planner(MISSION, random_layout(3, 4, 30))
    state = ReplanState()
    state.record(1, [flown], 0)
    for now, margin, earliest in [(37.0, 2.0, 0.0), (100.0, 0.0, 0.0), (100.0, 2.0, 150.0)]:
        switch = state.switch(1, MISSION, now, margin, earliest)
        by_node = planner.plan_remainder("pf", from_step=switch.step, from_cell=switch.cell, start_xy=switch.xy_m,
                                         start_velocity=switch.velocity_mps)
        by_replan = planner.replan(flown, now, margin, earliest_s=earliest)
        assert by_node.first_step == by_replan.first_step == math.ceil(max(now + margin, earliest) / 8 - 1e-9)
        np.testing.assert_array_equal(by_node.cells, by_replan.cells)
        np.testing.assert_array_equal(by_node.control_xy, by_replan.control_xy)


def test_the_flown_plans_chain_survives_many_plans_before_a_swap(flown):
    """Issue 19 item 4: plans 2..12 are planned while plan 1 flies (none swapped in yet); the ninth record
    forgot plan 1, and the node then planned a whole new mission from step 0 while the vehicle flew plan 1.
    Now the plan being flown (the one :meth:`ReplanState.switch` continues, as the flight clock reports it)
    is never forgotten; the others still are, past the history."""
    planner = Planner(MISSION, random_layout(4, 4, 30))
    state = ReplanState()
    state.record(1, [flown], 0)
    last = 2 + PLAN_HISTORY + 2
    for sequence in range(2, last + 1):
        switch = state.switch(1, MISSION, 50.0 + sequence, 2.0)
        rest = planner.plan_remainder("pf", from_step=switch.step, from_cell=switch.cell, start_xy=switch.xy_m,
                                      start_velocity=switch.velocity_mps)
        state.record(sequence, (*state.chain(1), rest), 0)
    assert 1 in state
    assert state.chain(1) == (flown,) and state.chain(last)[0] is flown
    assert state.sequences == (1, *range(last - PLAN_HISTORY, last + 1))  # the others beyond the history go
    swapped = last  # the flight swaps the last rest in: plan 1 is no longer flown and goes with the others
    for sequence in range(last + 1, last + PLAN_HISTORY + 2):
        switch = state.switch(swapped, MISSION, 150.0, 2.0)
        rest = planner.plan_remainder("pf", from_step=switch.step, from_cell=switch.cell, start_xy=switch.xy_m,
                                      start_velocity=switch.velocity_mps)
        state.record(sequence, (*state.chain(swapped), rest), 0)
    assert 1 not in state and swapped in state


def test_a_vehicle_that_restarts_its_leg_at_every_write_keeps_only_the_waypoint_it_flies_to() -> None:
    """Issue 19 item 1: ArduCopter restarts the leg it flies at any mission write, so no waypoint beyond
    the one it flies to is kept: the rest may take over 1 s after its arrival there (in a hold, whose
    arrival is past: at once); a vehicle that does not (PX4) keeps the next two."""
    arrival = np.array([0.0, 20.0, 100.0, 130.0, 160.0])
    for flown_to in range(arrival.size + 1):
        expected = arrival[min(flown_to, arrival.size - 1)] + EARLIEST_SLACK_S
        assert earliest_switch_s(arrival, flown_to, restarts_on_write=True) == expected
    assert earliest_switch_s(arrival, 1) == 130.0 + EARLIEST_SLACK_S


def test_in_a_hold_that_lasts_the_rest_begins_where_the_vehicle_holds() -> None:
    """Issue 19 item 1: holding at a waypoint until t = 80 s, a rest at t = 30 s starts in the hold; with
    less than HOVER_SWITCH_LEAD_S of the hold left, or not holding, it does not (the flown plan leaves it)."""
    from uav_cell_planner.core.replan_state import HOVER_SWITCH_LEAD_S, switches_in_hold
    assert switches_in_hold(80.0, 30.0)
    assert switches_in_hold(80.0, 80.0 - HOVER_SWITCH_LEAD_S)
    assert not switches_in_hold(80.0, 80.0 - HOVER_SWITCH_LEAD_S + 2.0)
    assert not switches_in_hold(None, 30.0)
    assert not switches_in_hold(80.0, math.nan)
