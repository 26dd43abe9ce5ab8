"""Reading and writing scenario files (YAML, or JSON with the same keys)."""
from __future__ import annotations

import json
from pathlib import Path

import yaml

from .core.errors import ScenarioError
from .core.scenario import Scenario, scenario_from_dict, scenario_to_dict


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file; any problem is a :class:`ScenarioError` naming it."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise ScenarioError(f"cannot read scenario file {path}: {err.strerror or err}") from None
    try:
        doc = json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
    except (yaml.YAMLError, json.JSONDecodeError) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ScenarioError(f"scenario file {path} is not valid {'JSON' if path.suffix.lower() == '.json' else 'YAML'}: {first}") from None
    return scenario_from_dict(doc)


def save_scenario(scenario: Scenario, path: str | Path) -> None:
    """Write ``scenario`` with every key explicit (JSON for ``.json``, else YAML)."""
    path = Path(path)
    doc = scenario_to_dict(scenario)
    if path.suffix.lower() == ".json":
        path.write_text(json.dumps(doc, indent=2) + "\n")
    else:
        path.write_text(yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))
