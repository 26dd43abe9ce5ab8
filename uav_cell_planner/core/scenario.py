"""Scenario documents of doc/model.md (a mission and a layout) to and from plain dictionaries.

This module does no I/O: :mod:`uav_cell_planner.scenario_file` reads and writes YAML/JSON.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .errors import ScenarioError
from .layout import Layout
from .mission import DEFAULT_MISSION, Mission

#: Free-text keys that are kept but not interpreted.
FREE_TEXT_KEYS = ("name", "description", "seed", "comment")
_TOP_KEYS = {"area", "grid_step", "start", "goal", "duration", "delta", "v_max", "carrier_mhz",
             "uav", "mbs", "ues", "outage_threshold", *FREE_TEXT_KEYS}
_SUB_KEYS = {"uav": {"height", "power_dbm"}, "mbs": {"height", "power_dbm", "positions"}, "ues": {"height", "positions", "velocities"}}


@dataclass(frozen=True, eq=False)
class Scenario:
    """A mission with its layout and the free-text keys of the document."""

    mission: Mission
    layout: Layout
    meta: dict[str, Any] = field(default_factory=dict)


def scenario_from_dict(doc: Any) -> Scenario:
    """Parse a scenario document; unknown keys and missing positions are :class:`ScenarioError`."""
    if not isinstance(doc, dict):
        raise ScenarioError(f"a scenario must be a mapping of keys, got {type(doc).__name__}")
    unknown = sorted(set(map(str, doc)) - _TOP_KEYS)
    if unknown:
        raise ScenarioError(f"unknown scenario key(s): {', '.join(unknown)} (allowed: {', '.join(sorted(_TOP_KEYS))})")
    for key, allowed in _SUB_KEYS.items():
        sub = doc.get(key, {})
        if not isinstance(sub, dict):
            raise ScenarioError(f"{key} must be a mapping with keys {', '.join(sorted(allowed))}, got {sub!r}")
        bad = sorted(set(map(str, sub)) - allowed)
        if bad:
            raise ScenarioError(f"unknown key(s) in {key}: {', '.join(bad)} (allowed: {', '.join(sorted(allowed))})")
    for key in ("mbs", "ues"):
        if "positions" not in doc.get(key, {}):
            raise ScenarioError(f"{key}.positions is required: a list of [x, y] positions in metres")
    fields: dict[str, Any] = {}
    if "area" in doc:
        area = doc["area"]
        try:
            (x_min, y_min), (x_max, y_max) = area
        except (TypeError, ValueError):
            raise ScenarioError(f"area must be [[x_min, y_min], [x_max, y_max]], got {area!r}") from None
        fields["area"] = (x_min, y_min, x_max, y_max)
    for key in ("grid_step", "start", "goal", "duration", "delta", "v_max", "carrier_mhz", "outage_threshold"):
        if key in doc:
            fields[key] = doc[key]
    for prefix in ("uav", "mbs", "ues"):
        name = "ue" if prefix == "ues" else prefix
        for sub in ("height", "power_dbm"):
            if sub in doc.get(prefix, {}):
                fields[f"{name}_{sub}"] = doc[prefix][sub]
    mission = Mission(**fields)
    # ues.velocities: one [vx, vy] per UE, m/s, map frame, at mission time 0 (absent: static UEs).
    layout = Layout(mbs_xy=doc["mbs"]["positions"], ue_xy=doc["ues"]["positions"],
                    ue_velocity=doc["ues"].get("velocities"))
    layout.check_inside(mission)
    meta = {k: doc[k] for k in FREE_TEXT_KEYS if k in doc}
    return Scenario(mission=mission, layout=layout, meta=meta)


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """The document of ``scenario`` with every key explicit (plain lists and floats)."""
    m = scenario.mission
    layout = scenario.layout
    if layout.is_moving and layout.time_s != 0.0:
        layout = layout.at(0.0, m.area)  # a file's positions and velocities hold at mission time 0
    x_min, y_min, x_max, y_max = m.area
    doc: dict[str, Any] = dict(scenario.meta)
    doc.update({
        "area": [[x_min, y_min], [x_max, y_max]],
        "grid_step": m.grid_step,
        "start": list(m.start),
        "goal": list(m.goal),
        "duration": m.duration,
        "delta": m.delta,
        "v_max": m.v_max,
        "carrier_mhz": m.carrier_mhz,
        "uav": {"height": m.uav_height, "power_dbm": m.uav_power_dbm},
        "mbs": {"height": m.mbs_height, "power_dbm": m.mbs_power_dbm, "positions": layout.mbs_xy.tolist()},
        "ues": {"height": m.ue_height, "positions": layout.ue_xy.tolist()},
        "outage_threshold": m.outage_threshold,
    })
    if layout.ue_velocity is not None:  # a static layout's document is exactly as before
        doc["ues"]["velocities"] = layout.ue_velocity.tolist()
    return doc


__all__ = ["Scenario", "scenario_from_dict", "scenario_to_dict", "DEFAULT_MISSION", "FREE_TEXT_KEYS"]
