"""The in-flight replanning policy: is a rewrite of the rest worth it, now? And the record of every decision.

Each rest written to a vehicle in flight restarts the leg ArduCopter flies, so the node does not write one
for every change of its inputs (a ``ue_state`` stream at 1 Hz gave a plan a second). For each change while a
flight is on its mission clock it asks :class:`ReplanPolicy`:

1. **Interval** (:meth:`ReplanPolicy.interval_left_s`): at most one rewrite every ``min_interval_s`` s of
   mission time (from the mission time of the last rewrite of the same flight). A change inside the
   interval is skipped *without planning* and stays **pending**: the latest inputs are judged again once
   the interval has passed (:meth:`ReplanPolicy.due`), so the last change is always considered.
2. **Gain** (:meth:`ReplanPolicy.judge`): the rest is planned, and both it and the plan being flown are
   evaluated with the model on the new layout and rewards over the remainder from the switch step i:
   ``J_rest = sum_{j=i}^{N} C_j(s_j)`` (the rest's DP waypoints) and ``J_flown = sum_{j=i}^{N} C_j(f_j)``
   (the flown plan's waypoints, :func:`remainder_value`). The relative gain
   ``(J_rest - J_flown) / |J_flown|`` (:func:`relative_gain`) must exceed ``min_gain`` (a fraction; with the
   default 0 a rest equal to the flown plan, or worse, is never written).
   A rest of another mission or objective than the one flown (a parameter change) cannot be compared:
   it is written (the flown plan no longer meets the settings), the interval still applies.

Before a flight (no mission clock) every change plans a whole mission as before: the policy is not asked,
the decision is recorded as ``planned`` (reason ``no_flight``). A refused rest (infeasible from the
vehicle's state, past T) is recorded as ``refused``. Every decision is a :class:`Decision`; :class:`ReplanPolicy`
counts them by outcome and reason (:attr:`ReplanPolicy.counts`).

Times are mission times, s (0 at the start, T at the goal); flights are told apart by their mission start
(an integer of the caller's clock, ns). Doc: doc/ros.md, "Replanning policy".
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .arguments import finite_number
from .errors import ScenarioError
from .mission import Mission
from .plans import Plan

if TYPE_CHECKING:
    from .planner import Planner

#: Default relative gain of a rest over the plan flown that a rewrite must exceed, fraction: 0, any rest
#: better than carrying on. A whole new UE layout is worth 2-5 % on the paper scenario while 8 or more steps
#: remain (T = 240 s), but only +0.02 to +0.23 % once the rest takes over in the last 7 steps (T = 120 s:
#: 0.23 % at t = 64 s, where the ArduCopter SITL test's rest takes over, 0.02-0.07 % at t = 80-104 s, the
#: PX4 test's), and a stream of walking UEs mostly gives rests equal to the flown plan (gain exactly 0).
DEFAULT_MIN_GAIN = 0.0
#: Default least mission time between two rewrites of one flight, s.
DEFAULT_MIN_INTERVAL_S = 10.0

#: Decision outcomes: a rest written (``replanned``), a change not written (``skipped``), a whole mission
#: planned with no flight (``planned``), a rest that cannot be flown (``refused``).
OUTCOMES = ("replanned", "skipped", "planned", "refused")
#: Reasons, each with its outcome.
REASONS: dict[str, str] = {
    "gain": "replanned",  # the rest's gain exceeds min_gain
    "mission_changed": "replanned",  # another mission or objective than the flown plan's: no comparison
    "requested": "replanned",  # ~/replan: an explicit request, not a change of the inputs
    "below_gain": "skipped",  # the rest's gain does not exceed min_gain
    "interval": "skipped",  # less than min_interval_s since the last rewrite: pending
    "no_flight": "planned",  # no flight on its mission clock: a whole mission
    "refused": "refused",  # no rest (infeasible, past T): the flown plan stays
}


@dataclass(frozen=True)
class Decision:
    """One decision of the policy, for one change of the inputs (or a pending one judged again).

    :param outcome: one of :data:`OUTCOMES`.
    :param reason: one of :data:`REASONS` (whose outcome is ``outcome``).
    :param message: one line saying why, with the figures.
    :param number: 1 for the first decision, counting up.
    :param time_s: the flight's mission time of the decision, s; None with no flight.
    :param gain: relative gain of the rest over the flown plan (fraction), when both were evaluated.
    :param rest_value: ``J_rest`` over the remainder (objective units), when evaluated.
    :param flown_value: ``J_flown`` over the remainder (objective units), when evaluated.
    :param interval_left_s: mission time until a rewrite may be written, s (0: now).
    :param switch_step: step i of the rest's switch, when planned (-1: none).
    :param pending: a skipped change is waiting for the interval to pass.
    """

    outcome: str
    reason: str
    message: str
    number: int
    time_s: float | None = None
    gain: float | None = None
    rest_value: float | None = None
    flown_value: float | None = None
    interval_left_s: float = 0.0
    switch_step: int = -1
    pending: bool = False

    @property
    def writes(self) -> bool:
        """True if the rest is published (and written to a flying vehicle)."""
        return self.outcome == "replanned"


def relative_gain(rest_value: float, flown_value: float) -> float:
    """``(J_rest - J_flown) / |J_flown|``, fraction; ``J_flown = 0``: 0 if equal, else +-inf (signed)."""
    rest, flown = float(rest_value), float(flown_value)
    if not (math.isfinite(rest) and math.isfinite(flown)):
        raise ScenarioError(f"objective values must be finite, got rest {rest!r}, flown {flown!r}")
    if flown == 0.0:
        return 0.0 if rest == 0.0 else math.copysign(math.inf, rest)
    return (rest - flown) / abs(flown)


def remainder_value(rewards: np.ndarray, plan: Plan, from_step: int) -> float:
    """``sum_{j=i}^{N} C_j(s_j)`` of ``plan``'s waypoints from step ``i = from_step`` on the rewards ``rewards``.

    :param rewards: (N-i+1, ny, nx) rewards ``C_j`` of steps i..N (objective units); ``-inf`` marks a cell
        not computed, and the sum is then ``-inf`` (a waypoint the rewards do not cover).
    :param plan: the plan (``plan.first_step <= i``).
    :raises ScenarioError: ``i`` outside the plan, or rewards of another number of steps.
    """
    k = int(from_step) - plan.first_step
    cells = plan.cells[k:] if 0 <= k < plan.cells.shape[0] else None
    if cells is None:
        raise ScenarioError(f"from_step {from_step} is outside the plan's steps {plan.first_step}.."
                            f"{plan.first_step + plan.cells.shape[0] - 1}")
    table = np.asarray(rewards)
    if table.ndim != 3 or table.shape[0] != cells.shape[0]:
        raise ScenarioError(f"rewards must hold the {cells.shape[0]} steps {from_step}..N, got shape {table.shape}")
    return float(table[np.arange(cells.shape[0]), cells[:, 1], cells[:, 0]].sum())


def flown_remainder_value(planner: "Planner", flown: Plan, from_step: int, objective: str, mission: Mission,
                          period_steps: int = 1, cell_stride: int = 1) -> float:
    """``J_flown``: the flown plan's waypoints from step ``from_step`` evaluated with ``planner``'s rewards (the new
    layout: its table, or its moving UEs' reward schedule with the same sampling as the rest's), objective units.

    Only the rewards of the flown plan's cells are computed (a moving layout's schedule is filled there).
    """
    k = int(from_step) - flown.first_step
    if not 0 <= k < flown.cells.shape[0]:
        raise ScenarioError(f"from_step {from_step} is outside the flown plan's steps {flown.first_step}.."
                            f"{flown.first_step + flown.cells.shape[0] - 1}")
    cells = flown.cells[k:]
    if not planner.layout.is_moving:
        table = planner.reward_grid(objective)
        return float(table[cells[:, 1], cells[:, 0]].sum())
    grid = planner.grid
    alive = np.zeros((cells.shape[0], grid.ny, grid.nx), dtype=bool)
    alive[np.arange(cells.shape[0]), cells[:, 1], cells[:, 0]] = True
    schedule = planner.schedule(mission, period_steps, cell_stride)
    schedule.fill([objective], alive, int(from_step))
    return remainder_value(schedule.steps(objective, int(from_step), alive), flown, int(from_step))


def comparable(flown: Plan, mission: Mission, objective: str, smoothing: str) -> bool:
    """True if a rest of ``mission``/``objective``/``smoothing`` can be judged against ``flown`` by gain
    (the same mission and objective: the flown plan still meets the settings)."""
    return flown.mission == mission and flown.objective == objective and flown.smoothing == smoothing


def _check_fraction(name: str, value: object) -> float:
    number = finite_number(name, value, "a finite number >= 0")
    if number < 0:
        raise ScenarioError(f"{name} must be a finite number >= 0, got {value!r}")
    return number


class ReplanPolicy:
    """Decides, for each change during a flight, whether a rewrite is worth it; numbers and counts decisions.

    :param min_gain: relative gain of the rest over the plan flown that a rewrite must exceed, fraction >= 0
        (0: any rest better than the flown plan; 0.001: 0.1 %).
    :param min_interval_s: least mission time between two rewrites of one flight, s >= 0 (0: no limit).
    :raises ScenarioError: naming a bad value.
    """

    def __init__(self, min_gain: float = DEFAULT_MIN_GAIN, min_interval_s: float = DEFAULT_MIN_INTERVAL_S) -> None:
        self.min_gain, self.min_interval_s = DEFAULT_MIN_GAIN, DEFAULT_MIN_INTERVAL_S
        self.configure(min_gain, min_interval_s)
        #: Decisions made, by reason (every reason of :data:`REASONS`, 0 until one is made).
        self.counts: dict[str, int] = dict.fromkeys(REASONS, 0)
        #: (flight's mission start, mission time s) of the last rewrite, or None.
        self._last_rewrite: tuple[int, float] | None = None
        #: A change skipped for the interval waits for :meth:`due` (the flight's mission start), or None.
        self._pending: int | None = None

    def configure(self, min_gain: float, min_interval_s: float) -> None:
        """New thresholds (the node's parameters ``replan_min_gain``, ``replan_min_interval``); the rewrite
        times and counts stay. :raises ScenarioError: naming a bad value."""
        gain = _check_fraction("replan_min_gain (the relative gain a rest must exceed, fraction)", min_gain)
        interval = _check_fraction("replan_min_interval (the least mission time between rewrites, s)",
                                   min_interval_s)
        self.min_gain, self.min_interval_s = gain, interval

    @property
    def decisions(self) -> int:
        """Decisions made so far."""
        return sum(self.counts.values())

    @property
    def rewrites(self) -> int:
        """Rests published in flight (every ``replanned`` decision)."""
        return sum(n for reason, n in self.counts.items() if REASONS[reason] == "replanned")

    @property
    def pending(self) -> bool:
        """True while a change skipped for the interval waits to be judged again."""
        return self._pending is not None

    def interval_left_s(self, flight_start: int, now_s: float) -> float:
        """Mission time until a rewrite of the flight started at ``flight_start`` may be written, s (0: now).

        A flight with no rewrite yet, another flight, or a mission time before the last rewrite (a new
        flight on the same start) may write at once."""
        last = self._last_rewrite
        if last is None or last[0] != flight_start or now_s < last[1]:
            return 0.0
        return max(0.0, last[1] + self.min_interval_s - float(now_s))

    def due(self, flight_start: int | None, now_s: float | None) -> bool:
        """True if a pending change should be judged now: its interval has passed, or its flight is over
        (``flight_start`` None: the change is then planned as a whole mission)."""
        if self._pending is None:
            return False
        if flight_start is None or now_s is None or flight_start != self._pending:
            return True
        return self.interval_left_s(flight_start, now_s) <= 0.0

    def before_planning(self, flight_start: int, now_s: float) -> Decision | None:
        """The interval rule, before a rest is planned: a ``skipped`` decision (pending) while it has not
        passed, else None (plan the rest, then :meth:`judge` it)."""
        left = self.interval_left_s(flight_start, now_s)
        if left <= 0.0:
            return None
        self._pending = flight_start
        return self._decide("interval", f"skipped: {left:.3g} s of the {self.min_interval_s:g} s between rewrites "
                                        f"left (t = {now_s:.3f} s); the latest inputs are judged again then",
                            time_s=now_s, interval_left_s=left, pending=True)

    def judge(self, flight_start: int, now_s: float, switch_step: int, rest_value: float | None = None,
              flown_value: float | None = None, *, requested: bool = False) -> Decision:
        """The gain rule, after the rest was planned: ``replanned`` (recorded as the flight's last rewrite)
        or ``skipped`` (gain not above ``min_gain``).

        :param rest_value: ``J_rest`` over the remainder from ``switch_step``; ``flown_value``: ``J_flown``
            there. Both None: not comparable (:func:`comparable`), replanned as ``mission_changed``.
        :param requested: an explicit request (``~/replan``): replanned whatever the gain (``requested``).
        """
        self._pending = None
        gain = None if rest_value is None or flown_value is None else relative_gain(rest_value, flown_value)
        figures = {"time_s": now_s, "gain": gain, "rest_value": rest_value, "flown_value": flown_value,
                   "switch_step": int(switch_step)}
        shown = "" if gain is None else (f"gain {gain:+.4%} over the flown plan (J {rest_value:.6g} vs "
                                         f"{flown_value:.6g} from step {switch_step})")
        if requested:
            reason, message = "requested", f"replanned: requested (~/replan){', ' + shown if shown else ''}"
        elif gain is None:
            reason, message = "mission_changed", ("replanned: the mission or objective differs from the flown "
                                                  "plan's (no gain to compare)")
        elif not gain > self.min_gain:
            return self._decide("below_gain", f"skipped: {shown} not above replan_min_gain {self.min_gain:.4%}",
                                **figures)
        else:
            reason, message = "gain", f"replanned: {shown} > replan_min_gain {self.min_gain:.4%}"
        self._last_rewrite = (flight_start, float(now_s))
        return self._decide(reason, message, **figures)

    def no_flight(self) -> Decision:
        """A whole mission planned: no flight on its mission clock (every change plans, as before a flight)."""
        self._pending = None
        return self._decide("no_flight", "planned: no flight on its mission clock, a whole mission")

    def refused(self, now_s: float | None, why: str) -> Decision:
        """No rest (infeasible from the vehicle's state, or past T): the flown plan stays."""
        self._pending = None
        return self._decide("refused", f"refused: {why}", time_s=now_s)

    def reset(self) -> None:
        """Forget the rewrite times and any pending change (the node's cleanup); the counts go on."""
        self._last_rewrite = None
        self._pending = None

    def _decide(self, reason: str, message: str, **figures: object) -> Decision:
        self.counts[reason] += 1
        return Decision(outcome=REASONS[reason], reason=reason, message=message, number=self.decisions,
                        **figures)  # type: ignore[arg-type]
