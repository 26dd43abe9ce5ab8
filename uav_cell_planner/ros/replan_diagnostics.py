"""The replanning policy's decisions as a ``diagnostic_msgs/DiagnosticStatus`` (``uav_cell_planner: replanning``).

The node puts this status in every ``/diagnostics`` array (after its planner status) and publishes one at
once for every decision, so each decision is on ``/diagnostics`` and, through the recorder, in the MCAP log.
The heartbeat repeats the last decision: ``decision`` (its number, counting from 1) tells them apart.
Keys (doc/ros.md, "Replanning policy"):

- ``decision`` (number), ``outcome`` (``replanned``, ``skipped``, ``planned``, ``refused``), ``reason``
  (:data:`~uav_cell_planner.core.replan_policy.REASONS`), the message is the decision's line;
- ``mission_time_s`` (the flight's, s; empty with no flight), ``gain`` (fraction, empty when not
  evaluated), ``rest_J`` and ``flown_J`` (the remainder's objective of each, from ``switch_step``),
  ``interval_left_s`` (s), ``pending`` (a skipped change waits for the interval), ``plan`` (the plan
  number published for it, 0 for none);
- the thresholds ``min_gain`` (fraction) and ``min_interval_s`` (s);
- the counters: ``decisions``, ``rewrites`` (rests published in flight), and ``count_<reason>`` for each reason.
"""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticStatus

from ..core.replan_policy import REASONS, Decision, ReplanPolicy
from .conversions import diagnostic_status
from .interfaces import REPLAN_DIAGNOSTIC


def _text(value: float | None) -> object:
    return "" if value is None else value


def replan_status(policy: ReplanPolicy, last: Decision | None, plan: int, hardware_id: str) -> DiagnosticStatus:
    """The status of ``policy`` with its ``last`` decision (None: none yet) and ``plan``, the number of the
    plan published for it (0: none); level OK, WARN for a refused rest."""
    values: dict[str, object] = {"decision": 0 if last is None else last.number}
    if last is not None:
        values |= {
            "outcome": last.outcome, "reason": last.reason, "mission_time_s": _text(last.time_s),
            "gain": _text(last.gain), "rest_J": _text(last.rest_value), "flown_J": _text(last.flown_value),
            "switch_step": last.switch_step, "interval_left_s": last.interval_left_s,
            "pending": str(policy.pending).lower(), "plan": plan,
        }
    values |= {"min_gain": policy.min_gain, "min_interval_s": policy.min_interval_s,
               "decisions": policy.decisions, "rewrites": policy.rewrites}
    values |= {f"count_{reason}": policy.counts[reason] for reason in REASONS}
    level = "WARN" if last is not None and last.outcome == "refused" else "OK"
    message = "no decision yet" if last is None else last.message
    return diagnostic_status(level, REPLAN_DIAGNOSTIC, message, hardware_id, values)
