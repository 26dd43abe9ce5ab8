"""Error types of the planning core."""


class ScenarioError(ValueError):
    """A scenario (or a request on it) is invalid; the message names the value and what was expected."""


class InfeasibleMissionError(ScenarioError):
    """The goal cannot be reached from the start in exactly N steps with the available actions."""
