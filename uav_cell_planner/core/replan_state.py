"""The in-flight replanning state: when a rest takes over, from which state, and the chains of plans flown.

Times are mission times, s (0 at the start, T at the goal); positions m and velocities m/s, map frame;
mission starts are integers of the caller's clock, ns (the node's ROS time of mission time 0). Doc:
doc/model.md, "Replanning the remainder".

The **switch rule** (:func:`switch_step`): a rest takes over at the first step boundary
``t_i = i delta`` at or after ``max(now + margin, earliest)``, where ``earliest`` is the earliest time the
vehicle can take a new rest over (:func:`earliest_switch_s` for a vehicle flying a mission, 0 when
nothing else constrains it). From that step on the rest is planned from the flown plan's own state there
(:func:`switch_at`: its waypoint cell, flown position and velocity at ``t_i``). :meth:`~.planner.Planner.replan` and the node (through :class:`ReplanState`) both
use it; they differ in one documented point, how a switch before the flown plan's first step is met
(``after_first_step``).

The **chains** (:class:`ReplanState`): for every recent plan number, the plans flown from step 0 until
that plan takes over (itself last) and its mission start, at most ``history`` plans back.

Changes to when a rest takes over belong here (issue 19): the latency bound (:func:`earliest_switch_s`,
:func:`switch_step`) and a replanning policy (a decision of :class:`ReplanState` before it plans). The history
limit never forgets the plan being flown (the one :meth:`ReplanState.switch` last continued), however many
plans are made before a rest is swapped in.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .arguments import finite_number
from .constants import TOLERANCE
from .errors import InfeasibleRemainderError, ScenarioError
from .mission import Mission
from .plans import Plan

#: Plans kept to continue in flight (the flown one may be a few plans back), count.
PLAN_HISTORY = 8
#: Waypoints after the one a vehicle flies to that a rest leaves as they are (:func:`earliest_switch_s`).
KEPT_WAYPOINTS = 2
#: Time after the planned arrival at the last kept waypoint before a rest may take over, s.
EARLIEST_SLACK_S = 1.0
#: How long past now a hold must still last for a rest to take over in it, s (the switch margin, a
#: step, and the write of the rest all land inside the hold).
HOVER_SWITCH_LEAD_S = 20.0


@dataclass(frozen=True, eq=False)
class Switch:
    """Where a rest takes over the flown plan: the flown plan's committed state at step i.

    :param step: i, the switch step (a step of the flown plan, ``first_step <= i <= N``).
    :param time_s: ``t_i = i delta``, mission time, s.
    :param cell: ``(ix, iy)`` grid cell of the flown plan's waypoint s_i.
    :param xy_m: (2,) flown position at ``t_i``, m, map frame.
    :param velocity_mps: (2,) flown velocity at ``t_i``, m/s, map frame.
    """

    step: int
    time_s: float
    cell: tuple[int, int]
    xy_m: np.ndarray
    velocity_mps: np.ndarray


def _check_seconds(**values: object) -> None:
    """Refuse, by name, a value that is not a finite number (of seconds)."""
    for name, value in values.items():
        finite_number(name, value, "a finite number of seconds")


def earliest_switch_s(arrival_s: np.ndarray, flown_to: int, kept: int = KEPT_WAYPOINTS, *,
                      restarts_on_write: bool = False) -> float:
    """The earliest mission time a vehicle flying a mission can take a rest over, s: the planned arrival
    at the ``kept``-th waypoint after the one it flies to, plus :data:`EARLIEST_SLACK_S`; the rest keeps
    those items and the ones before.

    A vehicle that restarts the leg it flies at every mission write, whatever the write changes
    (``restarts_on_write``: ArduCopter, issue 19 item 1), gains nothing from waypoints kept beyond the
    one it flies to: none are kept (``kept`` = 0), so the rest takes over from that waypoint on, flying
    or in a hold (where the arrival is past: at once). Measured on ArduCopter SITL at 10 m/s: one item
    written (unchanged, even behind the vehicle) made it brake towards its stopping point and lose about
    4 s, spline or straight legs alike; keeping two waypoints had the same dip at the write and took the
    rest over 34 s after the change instead of 10 s. The waypoint flown to itself stays: rewritten, the
    item at its seq may become another kind (a speed item), and ArduCopter, restarting there, skipped
    ahead to a later waypoint (measured: from item 4 to 34 of 84, 250 m off the plan); the rest may also
    take over sooner, on the leg to it, moving that waypoint where it begins (:func:`earliest_cut_s`). In a long hold the
    rest starts where the vehicle holds (:func:`switches_in_hold`). PX4 keeps two (its rest is a whole
    list, stored at once: the waypoints kept are the margin for the upload). The vehicle session
    (:meth:`uav_cell_planner.mavlink.session.VehicleSession.flight_clock`) applies it, passing the next
    waypoint as ``flown_to`` when the one flown to is too close for the leg to restart well
    (:mod:`uav_cell_planner.mavlink.restart_gate`).

    :param arrival_s: (W,) planned arrival of the mission's waypoints, mission time s, increasing.
    :param flown_to: index into ``arrival_s`` of the waypoint being flown to (past the end: the last).
    :param kept: waypoints after it that stay as they are (0 with ``restarts_on_write``).
    :raises ScenarioError: no waypoints.
    """
    arrivals = np.asarray(arrival_s, dtype=np.float64)
    if arrivals.ndim != 1 or arrivals.size == 0:
        raise ScenarioError(f"arrival_s must hold the waypoints' arrival times, got shape {arrivals.shape}")
    if restarts_on_write:
        kept = 0
    return float(arrivals[min(int(flown_to) + kept, arrivals.size - 1)]) + EARLIEST_SLACK_S


def earliest_cut_s(earliest_s: float, now_s: float, margin_s: float,
                   cut: tuple[float, float] | None) -> float:
    """The earliest switch, s, when the rest may also cut the leg the vehicle flies (a vehicle that
    restarts its leg at every write: its NAV item moves to where the rest begins): the sooner of
    ``earliest_s`` (:func:`earliest_switch_s`: after the waypoint kept) and ``room_s`` after the write,
    which goes out after ``now_s + margin_s`` (the rest planned and sent) and no sooner than
    ``write_from_s``, where ``cut`` is ``(write_from_s, room_s)``
    (:func:`uav_cell_planner.mavlink.restart_gate.restart_switch`: the restarted leg needs that room);
    ``earliest_s`` when there is no cut (None)."""
    if cut is None:
        return float(earliest_s)
    write_from, room = cut
    _check_seconds(now_s=now_s, margin_s=margin_s, write_from_s=write_from, room_s=room)
    return min(float(earliest_s), max(float(now_s) + float(margin_s), float(write_from)) + float(room))


def switches_in_hold(hover_until_s: float | None, now_s: float) -> bool:
    """A rest takes over in the hold the vehicle keeps, starting there at rest: the vehicle holds at the
    waypoint it flew to until ``hover_until_s`` (mission time, s; None: it does not hold), at least
    :data:`HOVER_SWITCH_LEAD_S` past ``now_s`` (the margin, a step and the write all land in the hold).
    ArduCopter restarts its hold at the write, which costs nothing at rest, and the closed loop ends it
    at the rest's departure. A hold that ends sooner is left as the flown plan leaves it."""
    return hover_until_s is not None and math.isfinite(now_s) and hover_until_s >= now_s + HOVER_SWITCH_LEAD_S


def switch_step(
    flown: Plan, now_s: float, margin_s: float = 0.0, *, earliest_s: float = 0.0, mission: Mission | None = None,
    after_first_step: bool = False,
) -> int:
    """The switch rule: the first step i with ``i delta >= max(now_s + margin_s, earliest_s)`` (to 1e-9 step).

    :param flown: the plan being flown (a whole plan or a remainder).
    :param now_s: mission time now, s.
    :param margin_s: time the switch needs (planning, upload, ...), s, >= 0.
    :param earliest_s: earliest mission time the vehicle can take a rest over, s (0: no constraint).
    :param mission: the mission of the rest (default ``flown.mission``); its ``delta`` must be the flown one's.
    :param after_first_step: a rest that continues a chain of plans flown (the node): it takes over after
        the flown plan's first step, so an earlier switch becomes ``flown.first_step + 1`` (a rest at that
        very step would replace the flown plan, not continue it). False (:meth:`~.planner.Planner.replan`):
        a switch before ``flown.first_step`` is refused, at it a rest replaces the flown plan from its start.
    :raises ScenarioError: a bad argument, another ``delta``, or (not ``after_first_step``) a switch before
        the flown plan's first step.
    :raises InfeasibleRemainderError: the switch is past the deadline T (the caller keeps the flown plan).
    """
    mission = mission or flown.mission
    _check_seconds(now_s=now_s, margin_s=margin_s, earliest_s=earliest_s)
    if margin_s < 0:
        raise ScenarioError(f"margin_s must be >= 0 s, got {margin_s!r}")
    if mission.delta != flown.mission.delta:
        raise ScenarioError(f"delta {mission.delta:g} s differs from the flying plan's {flown.mission.delta:g} s: "
                            f"the step times cannot change in flight")
    delta = mission.delta
    i = max(0, math.ceil(max(now_s + margin_s, earliest_s) / delta - TOLERANCE))
    if after_first_step:
        i = max(i, flown.first_step + 1)
    elif i < flown.first_step:
        raise ScenarioError(f"switch step {i} (t = {i * delta:g} s) is before the flying plan's first step "
                            f"{flown.first_step}")
    if i > min(mission.n_steps, flown.mission.n_steps):
        held = f", not before {earliest_s:g} s" if earliest_s > now_s + margin_s else ""
        raise InfeasibleRemainderError(
            f"remainder infeasible: the switch at t = {i * delta:g} s (step {i}, now {now_s:g} s + margin "
            f"{margin_s:g} s{held}) is past the deadline T = {mission.duration:g} s; keep the previous plan"
        )
    return i


def switch_at(
    flown: Plan, now_s: float, margin_s: float = 0.0, *, earliest_s: float = 0.0, mission: Mission | None = None,
    after_first_step: bool = False,
) -> Switch:
    """The committed state of :func:`switch_step`'s step (same arguments and errors): the flown plan's
    waypoint cell there and its flown position and velocity at ``t_i``."""
    i = switch_step(flown, now_s, margin_s, earliest_s=earliest_s, mission=mission,
                    after_first_step=after_first_step)
    t_i = i * flown.mission.delta
    xy, velocity = flown.state_at(t_i)
    return Switch(step=i, time_s=t_i, cell=flown.cell_at(i), xy_m=xy, velocity_mps=velocity)


class ReplanState:
    """The in-flight replanning state of a planner that publishes numbered plans (the node).

    For every recent plan number it keeps the **chain**: the plans flown from step 0 until that plan
    takes over, itself last (a first plan: itself alone), and the chain's mission start. A rest planned
    while plan k flies continues plan k's chain; it takes over at :meth:`switch`'s step, on plan k's
    mission clock (:meth:`mission_start_ns`).

    :param history: plans kept: after plan n is recorded, plans older than ``n - history`` are forgotten
        (a flight of a forgotten plan is no longer continued), except the plan being flown: the one
        :meth:`switch` last continued (the flight clock's plan), until another one is flown or :meth:`clear`.
    """

    def __init__(self, history: int = PLAN_HISTORY) -> None:
        if isinstance(history, bool) or not isinstance(history, int) or history < 0:
            raise ScenarioError(f"history must be a count of plans >= 0, got {history!r}")
        self.history = history
        self._chains: dict[int, tuple[Plan, ...]] = {}
        self._start_ns: dict[int, int] = {}
        self._flying: int | None = None  # the plan a flight flies (last continued by switch()): never forgotten

    def __contains__(self, sequence: object) -> bool:
        """True if plan ``sequence``'s chain is held (its flight can be continued)."""
        return sequence in self._chains

    def __len__(self) -> int:
        return len(self._chains)

    @property
    def sequences(self) -> tuple[int, ...]:
        """The plan numbers held, oldest first."""
        return tuple(sorted(self._chains))

    def chain(self, sequence: int) -> tuple[Plan, ...]:
        """The plans flown from step 0 until plan ``sequence`` takes over, itself last (increasing start times).

        :raises KeyError: ``sequence`` is not held (never recorded, forgotten, or cleared).
        """
        return self._chains[sequence]

    def mission_start_ns(self, sequence: int) -> int:
        """Mission start of plan ``sequence``'s chain, ns (:raises KeyError: not held)."""
        return self._start_ns[sequence]

    def record(self, sequence: int, chain: Sequence[Plan], mission_start_ns: int) -> None:
        """Hold plan ``sequence`` (the newest plan number) with its ``chain`` (itself last) and mission
        start, ns; then forget the plans older than ``sequence - history``, except the plan being flown."""
        plans = tuple(chain)
        if not plans:
            raise ScenarioError(f"plan {sequence}: a chain holds at least the plan itself")
        starts = [p.start_time_s for p in plans]
        if any(b <= a for a, b in zip(starts, starts[1:])):
            raise ScenarioError(f"plan {sequence}: the plans of a chain take over at increasing times, got start "
                                f"times {starts} s")
        self._chains[sequence], self._start_ns[sequence] = plans, int(mission_start_ns)
        for old in [k for k in self._chains if k < sequence - self.history and k != self._flying]:
            del self._chains[old], self._start_ns[old]

    def keep(self, sequence: int) -> None:
        """Plan ``sequence`` is the one a flight flies or prepares to fly (before its mission clock runs):
        :meth:`record` never forgets it (as the plan :meth:`switch` last continued), however many whole
        plans are made meanwhile (a stream of layouts during the take-off and run-up). Not held: ignored."""
        if sequence in self._chains:
            self._flying = sequence

    def clear(self) -> None:
        """Forget every chain (the node's cleanup)."""
        self._chains.clear()
        self._start_ns.clear()
        self._flying = None

    def switch(self, sequence: int, mission: Mission, now_s: float, margin_s: float = 0.0,
               earliest_s: float = 0.0, cut: tuple[float, float] | None = None) -> Switch:
        """Where a rest of ``mission`` continuing plan ``sequence``'s flight takes over, and from which state.

        The flown plan is the chain's last; the rest keeps its mission clock, so ``delta`` and the
        duration T cannot change; the step is :func:`switch_step`'s with ``after_first_step``. Plan
        ``sequence`` is from now on the plan being flown: :meth:`record` never forgets it.

        :param now_s: the flight's mission time now, s; ``margin_s``: the time a switch needs, s, >= 0;
            ``earliest_s``: the earliest mission time the vehicle can take a rest over, s.
        :param cut: ``(write_from_s, room_s)`` of a rest that may cut the leg the vehicle flies (a vehicle
            that restarts its leg at every write): the switch may then come from :func:`earliest_cut_s`
            on; None: no cut.
        :raises KeyError: ``sequence`` is not held.
        :raises ScenarioError: another delta or T, or a bad argument; InfeasibleRemainderError: the
            switch is past T (the caller keeps the flown plan).
        """
        flown = self._chains[sequence][-1]
        self._flying = sequence
        if (mission.delta, mission.duration) != (flown.mission.delta, flown.mission.duration):
            raise ScenarioError(f"delta and duration cannot change in flight (flying delta = {flown.mission.delta:g} s, "
                                f"T = {flown.mission.duration:g} s)")
        earliest = earliest_cut_s(earliest_s, now_s, margin_s, cut)
        return switch_at(flown, now_s, margin_s, earliest_s=earliest, mission=mission, after_first_step=True)
