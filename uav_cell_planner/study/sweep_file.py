"""Sweep files: the swept dimensions of ``uav-cell-reproduce`` as YAML (or JSON).

Every key is optional; a command-line argument given explicitly wins over the file::

    mbs: [4, 5, 6]            # MBS counts (one family each)
    ues: [100, 1000]          # UE counts: one sub-sweep each (out/ues100_grid100m/, ...)
    grid_step: [100, 50]      # decision-grid steps, m: one sub-sweep each
    networks: 1000            # layouts per MBS count
    t_min: 80                 # smallest T, s (default: the minimum feasible duration)
    t_max: 320                # largest T, s
    t_step: 8                 # step of T, s (a multiple of delta)
    methods: [pf, sum_rate, p5, pf_bezier]
    seed_offset: 0            # added to every layout seed
    design: paired            # or independent
    mission:                  # overrides of the default mission (doc/model.md keys but duration)
      area: [0, 0, 2000, 2000]
      goal: [2000, 2000]
      delta: 1.6

A scalar is accepted where a list is (``ues: 100``).
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import yaml

from ..core import ScenarioError

#: Keys of a sweep file, and the kind of value each takes.
SWEEP_KEYS: dict[str, str] = {
    "mbs": "int list", "ues": "int list", "grid_step": "float list", "networks": "int", "t_min": "float",
    "t_max": "float", "t_step": "float", "methods": "str list", "seed_offset": "int", "design": "str",
    "mission": "mapping",
}


def _coerce(name: str, kind: str, value: Any, where: str) -> Any:
    base = kind.split()[0]
    if kind == "mapping":
        if not isinstance(value, dict):
            raise ScenarioError(f"{where}: {name} must be a mapping of mission keys, got {value!r}")
        if "duration" in value:
            raise ScenarioError(f"{where}: mission.duration is swept (t_min, t_max, t_step), not a mission key here")
        return dict(value)
    if kind.endswith("list"):
        items = value if isinstance(value, list) else [value]
        if not items:
            raise ScenarioError(f"{where}: {name} must not be empty")
        return [_coerce(name, base, v, where) for v in items]
    converters = {"int": int, "float": float, "str": str}
    if isinstance(value, bool) or (base != "str" and isinstance(value, str)) or isinstance(value, (list, dict)):
        raise ScenarioError(f"{where}: {name} must be {'an' if base == 'int' else 'a'} {base}, got {value!r}")
    if base == "int" and isinstance(value, float) and not value.is_integer():
        raise ScenarioError(f"{where}: {name} must be an integer, got {value!r}")
    return converters[base](value)


def load_sweep_file(path: str | Path) -> dict[str, Any]:
    """The sweep file's keys, typed (lists for the list keys).

    :raises ScenarioError: unreadable or invalid file, an unknown key, or a value of the wrong type.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise ScenarioError(f"cannot read sweep file {path}: {err.strerror or err}") from None
    try:
        doc = json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
    except (yaml.YAMLError, json.JSONDecodeError) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ScenarioError(f"sweep file {path} is not valid YAML/JSON: {first}") from None
    if doc is None:
        return {}
    if not isinstance(doc, dict):
        raise ScenarioError(f"sweep file {path} must be a mapping of sweep keys, got {type(doc).__name__}")
    unknown = sorted(set(doc) - set(SWEEP_KEYS))
    if unknown:
        raise ScenarioError(f"sweep file {path}: unknown key(s) {', '.join(map(str, unknown))}; "
                            f"known: {', '.join(SWEEP_KEYS)}")
    return {name: _coerce(name, SWEEP_KEYS[name], value, f"sweep file {path}") for name, value in doc.items()}
