"""The in-flight replanning policy (core/replan_policy.py): the gain over the flown plan on the new inputs,
the threshold, the interval between rewrites, the pending change judged once the interval has passed, the
decisions counted, and bad thresholds refused by name. Pure numpy, no ROS."""
from __future__ import annotations

import math

import numpy as np
import pytest

from uav_cell_planner.core import DEFAULT_MISSION, Layout, Planner, ScenarioError, random_layout
from uav_cell_planner.core.layout import random_ue_velocities
from uav_cell_planner.core.replan_policy import (DEFAULT_MIN_GAIN, DEFAULT_MIN_INTERVAL_S, REASONS, ReplanPolicy,
                                                 comparable, flown_remainder_value, relative_gain, remainder_value)

MISSION = DEFAULT_MISSION
START_NS = 7_000_000_000  # a flight's mission start (its identity for the interval), ns


@pytest.fixture(scope="module")
def flown():
    """The plan flown (layout seed 1) and a planner of another UE layout (seed 2, same MBSs)."""
    old = random_layout(1, 4, 100, MISSION.area)
    plan = Planner(MISSION, old).plan("pf")
    new = Layout(mbs_xy=old.mbs_xy, ue_xy=random_layout(2, 4, 100, MISSION.area).ue_xy)
    return plan, Planner(MISSION, old), Planner(MISSION, new)


def test_relative_gain_is_relative_to_the_flown_value_whatever_its_sign():
    assert relative_gain(110.0, 100.0) == pytest.approx(0.10)
    assert relative_gain(-90.0, -100.0) == pytest.approx(0.10)  # pf: J < 0, closer to 0 is better
    assert relative_gain(-110.0, -100.0) == pytest.approx(-0.10)
    assert relative_gain(0.0, 0.0) == 0.0 and relative_gain(1.0, 0.0) == math.inf
    with pytest.raises(ScenarioError, match="finite"):
        relative_gain(float("nan"), 1.0)


def test_the_flown_remainder_is_valued_on_the_rewards_the_rest_is_planned_on(flown):
    plan, same, other = flown
    # From step 0 on its own layout the flown plan's value is its J; the DP rest on that layout from the
    # flown plan's own committed state is worth no more than the DP optimum allows and equals its own sum.
    assert flown_remainder_value(same, plan, 0, "pf", MISSION) == pytest.approx(plan.objective_value, rel=1e-12)
    rest = other.replan(plan, now_s=100.0, margin_s=4.0)
    value = flown_remainder_value(other, plan, rest.first_step, "pf", MISSION)
    table = other.reward_schedule("pf", MISSION, first_step=rest.first_step)
    assert value == remainder_value(table, plan, rest.first_step)
    assert remainder_value(table, rest, rest.first_step) == pytest.approx(rest.objective_value, rel=1e-12)
    # A moving layout: the flown cells on the schedule of the predicted motion, the rest's own rewards.
    moving = Layout(mbs_xy=other.layout.mbs_xy, ue_xy=other.layout.ue_xy,
                    ue_velocity=random_ue_velocities(3, 100, 1.5), time_s=100.0)
    planner = Planner(MISSION, moving)
    rest_m = planner.replan(plan, now_s=100.0, margin_s=4.0)
    full = planner.reward_schedule("pf", MISSION, first_step=rest_m.first_step)
    assert flown_remainder_value(planner, plan, rest_m.first_step, "pf", MISSION) == \
        pytest.approx(remainder_value(full, plan, rest_m.first_step), rel=1e-12)
    with pytest.raises(ScenarioError, match="outside"):
        flown_remainder_value(other, rest, 2, "pf", MISSION)  # before the rest's first step
    assert comparable(plan, MISSION, "pf", "bezier") and not comparable(plan, MISSION, "sum_rate", "bezier")


def test_a_rest_is_written_only_when_its_gain_reaches_the_threshold_with_the_figure(flown):
    plan, _, other = flown
    rest = other.replan(plan, now_s=100.0, margin_s=4.0)
    flown_value = flown_remainder_value(other, plan, rest.first_step, "pf", MISSION)
    gain = relative_gain(rest.objective_value, flown_value)
    assert 0.005 < gain < 0.1, gain  # a new UE layout at t = 100 s: a few percent (the figures of the doc)
    low = ReplanPolicy(min_gain=gain / 2)
    written = low.judge(START_NS, 100.0, rest.first_step, rest.objective_value, flown_value)
    assert written.writes and written.reason == "gain" and written.gain == gain
    high = ReplanPolicy(min_gain=gain * 2)
    skipped = high.judge(START_NS, 100.0, rest.first_step, rest.objective_value, flown_value)
    assert not skipped.writes and (skipped.outcome, skipped.reason) == ("skipped", "below_gain")
    assert f"{gain:+.4%}" in skipped.message and f"{gain * 2:.4%}" in skipped.message, skipped.message
    assert high.rewrites == 0 and high.interval_left_s(START_NS, 100.0) == 0.0  # a skip starts no interval
    # A rest equal to the flown plan gains nothing: skipped with the default threshold (0: any gain).
    same = ReplanPolicy().judge(START_NS, 100.0, rest.first_step, flown_value, flown_value)
    assert same.reason == "below_gain" and same.gain == 0.0
    at = ReplanPolicy(min_gain=0.5).judge(START_NS, 100.0, 13, 1.5, 1.0)  # a gain must exceed the threshold
    assert at.gain == 0.5 and not at.writes and "not above replan_min_gain 50.0000%" in at.message
    # Another mission or objective: nothing to compare, written; a request is written whatever the gain.
    assert ReplanPolicy(min_gain=1e6).judge(START_NS, 100.0, 13).reason == "mission_changed"
    forced = ReplanPolicy(min_gain=1e6).judge(START_NS, 100.0, 13, 1.0, 1.0, requested=True)
    assert forced.writes and forced.reason == "requested"


def test_at_most_one_rewrite_per_interval_and_the_skipped_change_is_judged_once_it_has_passed():
    policy = ReplanPolicy(min_gain=0.0, min_interval_s=10.0)
    assert policy.before_planning(START_NS, 50.0) is None  # the flight's first rewrite: at once
    assert policy.judge(START_NS, 50.0, 7, 2.0, 1.0).writes
    waiting = policy.before_planning(START_NS, 52.5)
    assert waiting is not None and (waiting.outcome, waiting.reason) == ("skipped", "interval")
    assert waiting.interval_left_s == pytest.approx(7.5) and waiting.pending and "7.5 s" in waiting.message
    assert policy.pending and not policy.due(START_NS, 59.9)
    assert policy.before_planning(START_NS, 55.0).interval_left_s == pytest.approx(5.0)  # still pending
    assert policy.due(START_NS, 60.0)  # the interval has passed: judge the latest inputs now
    assert policy.before_planning(START_NS, 60.0) is None
    assert policy.judge(START_NS, 60.0, 9, 2.0, 1.0).writes and not policy.pending
    assert policy.interval_left_s(START_NS, 61.0) == pytest.approx(9.0)
    # Its flight is over (no clock): due at once (the node then plans a whole mission).
    policy.before_planning(START_NS, 62.0)
    assert policy.due(None, None)
    # Another flight (another mission start), or its clock back before the last rewrite: no interval.
    assert policy.interval_left_s(START_NS + 1, 62.0) == 0.0 and policy.interval_left_s(START_NS, 10.0) == 0.0
    # Over a flight of changes every second, rewrites are at most one per interval.
    stream = ReplanPolicy(min_gain=0.0, min_interval_s=10.0)
    for t in range(20, 200):
        if stream.before_planning(START_NS, float(t)) is None:
            stream.judge(START_NS, float(t), t // 8 + 1, 2.0, 1.0)
    assert stream.rewrites == 18 == len(range(20, 200, 10)) and stream.counts["interval"] == 180 - 18
    assert ReplanPolicy(min_interval_s=0.0).interval_left_s(START_NS, 1.0) == 0.0  # 0: no limit


def test_every_decision_is_numbered_and_counted_by_reason():
    policy = ReplanPolicy(min_gain=0.01, min_interval_s=10.0)
    decisions = [policy.no_flight(), policy.judge(START_NS, 30.0, 5, 1.02, 1.0),
                 policy.before_planning(START_NS, 31.0), policy.refused(45.0, "remainder infeasible ..."),
                 policy.judge(START_NS, 45.0, 7, 1.001, 1.0)]
    assert [d.number for d in decisions if d is not None] == [1, 2, 3, 4, 5]
    assert [d.outcome for d in decisions if d is not None] == ["planned", "replanned", "skipped", "refused", "skipped"]
    assert policy.counts == {**dict.fromkeys(REASONS, 0), "no_flight": 1, "gain": 1, "interval": 1, "refused": 1,
                             "below_gain": 1}
    assert policy.decisions == 5 and policy.rewrites == 1
    assert set(REASONS.values()) == {"replanned", "skipped", "planned", "refused"}


@pytest.mark.parametrize("kwargs, name", [
    ({"min_gain": -0.01}, "replan_min_gain"), ({"min_gain": math.nan}, "replan_min_gain"),
    ({"min_gain": math.inf}, "replan_min_gain"), ({"min_gain": True}, "replan_min_gain"),
    ({"min_gain": "0.1"}, "replan_min_gain"), ({"min_interval_s": -1.0}, "replan_min_interval"),
    ({"min_interval_s": math.inf}, "replan_min_interval"), ({"min_interval_s": None}, "replan_min_interval"),
])
def test_bad_thresholds_are_refused_by_name(kwargs, name):
    with pytest.raises(ScenarioError, match=name):
        ReplanPolicy(**kwargs)
    policy = ReplanPolicy()
    with pytest.raises(ScenarioError, match=name):
        policy.configure(kwargs.get("min_gain", DEFAULT_MIN_GAIN), kwargs.get("min_interval_s", DEFAULT_MIN_INTERVAL_S))
    assert (policy.min_gain, policy.min_interval_s) == (DEFAULT_MIN_GAIN, DEFAULT_MIN_INTERVAL_S)  # unchanged
    assert np.isfinite(policy.min_gain)
