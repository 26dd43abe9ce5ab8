"""The node's planning step: the layouts, settings and flight in, one numbered plan to publish out.

:class:`NodePlanning` keeps what lasts from one plan to the next: the Planner (radio model and reward
tables, reused while the layout and the grid/radio parameters stay the same, so that a change of
duration, delta, v_max, start, goal or objective only reruns the DP), the in-flight chains of plans flown
(the core's :class:`~uav_cell_planner.core.replan_state.ReplanState`), the replanning policy with its
decisions (:class:`~uav_cell_planner.core.replan_policy.ReplanPolicy`) and the plan numbers.
:meth:`NodePlanning.plan` is the core's work (a whole mission, or in flight the rest of the flown plan on
its mission clock, if the policy finds it worth a rewrite: else a :class:`Skipped`); :meth:`NodePlanning.event` makes the :class:`~.events.PlanEvent` the node publishes
(the paths as CDR bytes, their figures) and numbers it. The node (:mod:`.planner_node`) reads the clock and
the flight, reports the errors, calls the listeners and publishes.

Times: mission times s (0 at the start), ROS times ns; positions m, map frame.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core import Layout, Mission, Plan, Planner, ScenarioError, joined_trajectory, sample_times
from ..core.replan_policy import Decision, ReplanPolicy, comparable, flown_remainder_value
from ..core.replan_state import PLAN_HISTORY, ReplanState
from . import conversions as conv
from . import ue_state
from .events import PlanEvent
from .parameters import PlannerSettings

#: A flight on its mission clock, as an adapter's ``flight_clock()`` says it: (mission time s, plan number,
#: earliest switch s) (:class:`~.adapter.FlightClock`).
#: A flight's clock from an adapter (:class:`~.adapter.FlightClock`): (mission time s, plan number,
#: earliest switch s) and optionally the hover position (x, y) m of a rest that takes over in a hold and
#: (earliest write s, room s) of a rest that may cut the leg flown.
FlightTime = tuple


@dataclass(frozen=True, eq=False)
class Planned:
    """A plan made, not yet published.

    :param plan: the core plan (a whole mission, or the rest of a flight).
    :param chain: the plans flown before it, from step 0 (empty for a whole mission).
    :param planner: the planner that made it.
    :param start_ns: ROS time of mission time 0, ns; None: a static mission that starts when published.
    :param continues: the number of the plan whose flight it continues (0: a first plan).
    :param decision: the replanning policy's decision that let it be published.
    """

    plan: Plan
    chain: tuple[Plan, ...]
    planner: Planner
    start_ns: int | None
    continues: int
    decision: Decision


@dataclass(frozen=True, eq=False)
class Skipped:
    """A change in flight that the policy did not rewrite (:attr:`decision` says why); nothing to publish."""

    decision: Decision


def ue_layout(mbs: np.ndarray, ue: np.ndarray, motion: tuple[np.ndarray, np.ndarray, int] | None,
              start_ns: int) -> Layout:
    """The layout to plan with: from a ``ue_state`` (``motion`` = its positions array, velocities, stamp ns,
    while that array is ``ue``) the positions holding at mission time :func:`.ue_state.layout_time_s`
    (stamp - mission start ``start_ns``); from a PoseArray static."""
    if motion is None or motion[0] is not ue:
        return Layout(mbs_xy=mbs, ue_xy=ue)
    return Layout(mbs_xy=mbs, ue_xy=ue, ue_velocity=motion[1], time_s=ue_state.layout_time_s(motion[2], start_ns))


class NodePlanning:
    """The planner state of the node between plans (see the module docstring).

    :param history: plans whose flight can still be continued (:data:`~uav_cell_planner.core.replan_state.PLAN_HISTORY`).
    """

    def __init__(self, history: int = PLAN_HISTORY) -> None:
        self.flights = ReplanState(history)
        #: The in-flight replanning policy (thresholds from the settings at each plan) and its decisions.
        self.policy = ReplanPolicy()
        #: The policy's last decision (None before the first).
        self.last_decision: Decision | None = None
        #: Plans made since construction (the numbers go on across :meth:`forget`).
        self.count = 0
        self._planner: tuple[tuple[Any, ...], Planner] | None = None
        #: The last rest planned in flight: (the plan number it continues, the rest) -- until the flight
        #: takes it over, a new rest is judged against it (it is what the vehicle will fly).
        self._last_rest: tuple[int, Plan] | None = None

    def forget(self) -> None:
        """Drop the Planner and the chains (the node's cleanup); the plan numbers go on."""
        self._planner = None
        self._last_rest = None
        self.flights.clear()
        self.policy.reset()

    def flies(self, clock: FlightTime | None) -> bool:
        """True if ``clock`` is a flight of a plan whose chain is held (its rest can be planned)."""
        return clock is not None and clock[1] in self.flights

    def flight_start(self, flight: FlightTime | None) -> int | None:
        """The mission start, ns, that tells ``flight`` (held) apart for the policy; None with no flight."""
        return self.flights.mission_start_ns(flight[1]) if flight is not None and self.flies(flight) else None

    def pending_due(self, flight: FlightTime | None) -> bool:
        """True if a change the policy skipped for its interval should be judged now (:meth:`ReplanPolicy.due`)."""
        return self.policy.due(self.flight_start(flight), None if flight is None else flight[0])

    def plan(self, settings: PlannerSettings, mbs: np.ndarray, ue: np.ndarray,
             motion: tuple[np.ndarray, np.ndarray, int] | None, flight: FlightTime | None, now_ns: int,
             requested: bool = True) -> Planned | Skipped:
        """Plan for the layouts and ``settings``; in ``flight`` (held, :meth:`flies`) the rest of the flown plan,
        if the replanning policy finds it worth a rewrite (else :class:`Skipped`).

        In flight the mission clock is the flown plan's. Moving UEs are placed on the mission clock, so a
        mission starting at the time of planning (no ``mission_start_ns``) starts at ``now_ns``; a static
        one when published (``start_ns`` None). Every call in flight, and every whole mission planned, is
        one decision of the policy (:attr:`last_decision`; a refused rest too, before the error goes on).

        :param requested: an explicit request (``~/replan``, a direct call): the rest is written whatever the
            policy says (recorded as ``requested``); False for a change of the inputs (the node's timers).
        :raises ScenarioError: no plan (InfeasibleRemainderError: no rest); the last plan stays.
        """
        self.policy.configure(settings.replan_min_gain, settings.replan_min_interval)
        if flight is None:
            return self._plan_whole(settings, mbs, ue, motion, now_ns)
        try:
            return self._plan_rest(settings, mbs, ue, motion, flight, now_ns, requested)
        except ScenarioError as err:
            self.last_decision = self.policy.refused(flight[0], str(err))
            raise

    def _plan_whole(self, settings: PlannerSettings, mbs: np.ndarray, ue: np.ndarray,
                    motion: tuple[np.ndarray, np.ndarray, int] | None, now_ns: int) -> Planned:
        """A whole mission from L_s (no flight on its mission clock)."""
        mission = settings.mission
        start_ns = settings.mission_start_ns
        layout = ue_layout(mbs, ue, motion, now_ns if start_ns is None else start_ns)
        if start_ns is None and layout.is_moving:
            start_ns = now_ns
        planner = self._planner_for(mission, layout)
        plan = planner.plan(settings.objective, settings.smoothing, mission=mission,
                            period_steps=settings.ue_snapshot_steps, cell_stride=settings.ue_cell_stride)
        self.last_decision = decision = self.policy.no_flight()
        return Planned(plan=plan, chain=(), planner=planner, start_ns=start_ns, continues=0, decision=decision)

    def _plan_rest(self, settings: PlannerSettings, mbs: np.ndarray, ue: np.ndarray,
                   motion: tuple[np.ndarray, np.ndarray, int] | None, flight: FlightTime, now_ns: int,
                   requested: bool) -> Planned | Skipped:
        """In flight: the policy's interval, the rest of the flown plan, the policy's gain."""
        mission = settings.mission
        t_s, flown_sequence, earliest_s = flight[:3]
        hover = flight[3] if len(flight) > 3 else None
        cut = flight[4] if len(flight) > 4 else None
        start_ns = self.flights.mission_start_ns(flown_sequence)
        if not requested:
            waiting = self.policy.before_planning(start_ns, t_s)
            if waiting is not None:
                self.last_decision = waiting
                return Skipped(waiting)
        planner = self._planner_for(mission, ue_layout(mbs, ue, motion, start_ns))
        switch = self.flights.switch(flown_sequence, mission, t_s, settings.replan_margin, earliest_s, cut)
        period, stride = settings.ue_snapshot_steps, settings.ue_cell_stride
        start_xy, start_velocity = switch.xy_m, switch.velocity_mps
        if hover is not None and settings.smoothing == "bezier":  # in a hold: from where the vehicle holds, at rest
            start_xy, start_velocity = np.asarray(hover, dtype=np.float64), np.zeros(2)
        plan = planner.plan_remainder(settings.objective, from_step=switch.step, from_cell=switch.cell,
                                      start_xy=start_xy, start_velocity=start_velocity,
                                      smoothing=settings.smoothing, mission=mission, period_steps=period,
                                      cell_stride=stride)
        chain = self.flights.chain(flown_sequence)
        # Until the flight takes over the rest last planned for it, that rest is what the vehicle will fly:
        # a new rest is judged against it (an identical one, planned while the last is being written, is
        # not written again: each write restarts ArduCopter's leg).
        pending = self._last_rest[1] if self._last_rest is not None and self._last_rest[0] == flown_sequence \
            and self._last_rest[1].first_step <= switch.step and t_s < self._last_rest[1].start_time_s else None
        against = pending if pending is not None else chain[-1]
        rest_value = flown_value = None
        if comparable(against, mission, settings.objective, settings.smoothing):
            rest_value = plan.objective_value
            flown_value = flown_remainder_value(planner, against, switch.step, settings.objective, mission,
                                                period, stride)
        decision = self.policy.judge(start_ns, t_s, switch.step, rest_value, flown_value, requested=requested)
        self.last_decision = decision
        if not decision.writes:
            return Skipped(decision)
        self._last_rest = (flown_sequence, plan)
        return Planned(plan=plan, chain=chain, planner=planner, start_ns=start_ns, continues=flown_sequence,
                       decision=decision)

    def event(self, planned: Planned, settings: PlannerSettings, start_ns: int, began: float) -> PlanEvent:
        """The next plan number's :class:`~.events.PlanEvent` of ``planned`` on mission start ``start_ns`` (ns):
        ``planned_path`` (the whole mission as flown: the chain's plans until each switch, then this one) every
        ``output_period`` s and ``waypoint_path``, as CDR; the figures; the chain held for a later rest.

        :param began: ``time.perf_counter()`` at the start of planning (``node_seconds`` counts from it).
        """
        plan, chain, planner = planned.plan, planned.chain, planned.planner
        mission = settings.mission
        plans = (*chain, plan)
        flown = joined_trajectory(plans, sample_times(mission.duration, settings.output_period)) if chain \
            else plan.trajectory(sample_times(mission.duration, settings.output_period))
        path = conv.trajectory_to_path_cdr(flown, mission.uav_height, settings.frame_id, start_ns)
        waypoint_path = conv.trajectory_to_path_cdr(plan.waypoint_trajectory(), mission.uav_height,
                                                    settings.frame_id, start_ns)
        node_seconds = time.perf_counter() - began
        if chain:  # the whole mission as flown: the earlier plans until each switch, then this one
            steps = sample_times(mission.duration, mission.delta)
            waypoints_eval = flown_eval = planner.evaluate(joined_trajectory(plans, steps))
        else:
            waypoints_eval = planner.evaluate(plan.waypoint_trajectory())
            flown_eval = planner.evaluate(plan.trajectory())
        self.count += 1
        sequence = self.count
        self.flights.record(sequence, plans, start_ns)
        return PlanEvent(plan=plan, planner=planner, trajectory=flown, mission_start_ns=start_ns,
                         frame_id=settings.frame_id, path_cdr=path, waypoint_path_cdr=waypoint_path,
                         waypoints=waypoints_eval, flown=flown_eval, node_seconds=node_seconds, sequence=sequence,
                         continues=planned.continues)

    def _planner_for(self, mission: Mission, layout: Layout) -> Planner:
        """The cached Planner when only :data:`~uav_cell_planner.core.PER_PLAN_FIELDS` changed, else a new one."""
        velocity = layout.ue_velocity
        key = (mission.planner_key(), layout.mbs_xy.tobytes(), layout.ue_xy.tobytes(), layout.mbs_xy.shape,
               layout.ue_xy.shape, None if velocity is None else velocity.tobytes(), layout.time_s)
        if self._planner is None or self._planner[0] != key:
            self._planner = None  # release the old tables before building the new ones
            self._planner = (key, Planner(mission, layout))
        return self._planner[1]
