"""``uav-cell-replay --summary``: a log's state, time span, topics (counts, QoS), plans and flights, as text.

The plans come from the ``/uav_cell_planner/plan_inputs`` records, each with the figures of the
``/diagnostics`` status that reports it (same J); the flights from the vehicle adapter's last
``finished`` / ``failed`` status per plan on ``/diagnostics``; the replanning policy's counters from its
last ``uav_cell_planner: replanning`` status (doc/ros.md, "Replanning policy").
"""
from __future__ import annotations

from typing import Iterator

from ...log import topics as T
from ...log.plan_inputs import PlanInputs
from ...log.contents import LogContents, RecordedMessage
from ..interfaces import FLIGHT_DIAGNOSTIC, REPLAN_DIAGNOSTIC
from .codec import UndecodableMessage, deserialize, format_time
from .parameter_events import event_values


#: Diagnostic keys shown with a plan (the node's names; matched case-insensitively).
DIAGNOSTIC_KEYS = ("J", "capacity", "outage", "smooth_capacity", "smooth_outage")


def _diagnostic_figures(msg: RecordedMessage) -> dict[str, str]:
    """The :data:`DIAGNOSTIC_KEYS` values of the first status of a DiagnosticArray that has a ``J``."""
    wanted = {k.lower(): k for k in DIAGNOSTIC_KEYS}
    try:
        statuses = deserialize(msg).status
    except UndecodableMessage:
        return {}
    for status in statuses:
        values = {kv.key.strip().lower(): kv.value for kv in status.values}
        if "j" in values:
            return {wanted[k]: values[k] for k in wanted if k in values}
    return {}


def _plan_diagnostics(inputs: PlanInputs, candidates: list[RecordedMessage]) -> dict[str, str]:
    """Figures of the diagnostics that report this plan (same J), if any."""
    for msg in candidates:
        figures = _diagnostic_figures(msg)
        try:
            j = float(figures.get("J", "nan"))
        except ValueError:
            continue
        if abs(j - inputs.objective_value) <= 1e-9 * max(1.0, abs(j)):
            return figures
    return {}


#: What a finished (or failed) flight reports in ``--summary``, from its /diagnostics status.
FLIGHT_FIGURES = ("arrival_s", "arrival_error_pct", "error_median_m", "error_p95_m", "error_max_m", "speed_max_mps",
                  "speed_commands", "pauses", "runup_s")


def _statuses(diagnostics: list[RecordedMessage], name: str) -> Iterator[tuple[dict[str, str], str]]:
    """(values, message) of every DiagnosticStatus called ``name`` on /diagnostics, in order (records that
    do not decode are passed over)."""
    for record in diagnostics:
        try:
            msg = deserialize(record)
        except Exception:
            continue
        for status in msg.status:
            if status.name == name:
                yield {kv.key: kv.value for kv in status.values}, status.message


def flight_reports(diagnostics: list[RecordedMessage]) -> list[dict[str, str]]:
    """The last ``finished`` / ``failed`` status of each flight (by plan) on /diagnostics, in order."""
    flights: dict[str, dict[str, str]] = {}
    for values, message in _statuses(diagnostics, FLIGHT_DIAGNOSTIC):
        if values.get("status") in ("finished", "failed"):
            flights[values.get("plan", "?")] = values | {"message": message}
    return list(flights.values())


def replanning_report(diagnostics: list[RecordedMessage]) -> dict[str, str]:
    """The values of the last replanning-policy status on /diagnostics (empty: none recorded)."""
    last: dict[str, str] = {}
    for values, _ in _statuses(diagnostics, REPLAN_DIAGNOSTIC):
        last = values
    return last


def summary_lines(contents: LogContents, name: str = "") -> list[str]:
    """The ``--summary`` text: file state (complete, truncated, damaged: each damaged part), time span,
    topics with counts and QoS, the plans."""
    lines = [f"file: {name}" if name else "file:"]
    header = contents.header
    state = contents.state() + ("" if contents.complete else "; use --recover")
    lines.append(f"  state: {state}; profile {header.profile if header else '?'!r}, "
                 f"library {header.library if header else '?'!r}")
    lines.extend(f"  damaged: {d.describe()}" for d in contents.damage)
    if contents.messages:
        first = min(m.log_time_ns for m in contents.messages)
        last = max(m.log_time_ns for m in contents.messages)
        lines.append(f"  time span: {format_time(first)} .. {format_time(last)} ({(last - first) / 1e9:.3f} s)")
    lines.append(f"  messages: {len(contents.messages)}")
    lines.append("topics:")
    qos = T.topic_qos(contents)
    counts: dict[str, int] = {}
    for msg in contents.messages:
        counts[msg.topic] = counts.get(msg.topic, 0) + 1
    for topic, type_name in contents.topics().items():
        q = qos[topic]
        lines.append(f"  {topic:34s} {type_name:38s} {counts.get(topic, 0):6d} msgs  "
                     f"({'reliable' if q.reliable else 'best_effort'}, "
                     f"{'transient_local' if q.transient_local else 'volatile'}, depth {q.depth})")
    records = contents.on(T.PLAN_INPUTS)
    diagnostics = contents.on(T.DIAGNOSTICS)
    lines.append(f"plans: {len(records)}")
    for i, record in enumerate(records):
        try:
            inputs = PlanInputs.from_values(event_values(deserialize(record)))
        except Exception as err:  # a damaged record must not hide the others
            lines.append(f"  plan ? at {format_time(record.log_time_ns)}: unreadable record ({err})")
            continue
        since = records[i - 1].log_time_ns if i > 0 else -1
        until = records[i + 1].log_time_ns if i + 1 < len(records) else None
        window = [d for d in diagnostics if d.log_time_ns > since and (until is None or d.log_time_ns < until)]
        figures = _plan_diagnostics(inputs, window)
        m = inputs.mission
        lines.append(
            f"  plan {inputs.index} at {format_time(record.log_time_ns)}: {inputs.objective}/{inputs.smoothing}, "
            f"T={m.duration:g} s, J={inputs.objective_value:.6g}, flown capacity={inputs.capacity:.6g} bps/Hz, "
            f"flown outage={inputs.outage:.4g}"
            + ("; diagnostics: " + ", ".join(f"{k}={v}" for k, v in figures.items()) if figures else "")
        )
    flights = flight_reports(diagnostics)
    lines.append(f"flights: {len(flights)} (vehicle_pose: {len(contents.on(T.VEHICLE_POSE))} msgs, "
                 f"flight_progress: {len(contents.on(T.FLIGHT_PROGRESS))} msgs)")
    for values in flights:
        shown = ", ".join(f"{k}={values[k]}" for k in FLIGHT_FIGURES if k in values)
        lines.append(f"  plan {values.get('plan', '?')}: {values['status']}: {values['message']}"
                     + (f"; {shown}" if shown else ""))
    policy = replanning_report(diagnostics)
    if policy:
        reasons = ", ".join(f"{key[len('count_'):]} {value}" for key, value in policy.items()
                            if key.startswith("count_") and value != "0")
        lines.append(f"replanning: {policy.get('decisions', '?')} decisions, {policy.get('rewrites', '?')} rests "
                     f"written in flight (min_gain {policy.get('min_gain', '?')}, min_interval "
                     f"{policy.get('min_interval_s', '?')} s)" + (f"; by reason: {reasons}" if reasons else ""))
    return lines
