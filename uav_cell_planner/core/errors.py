"""Error types of the planning core."""


class ScenarioError(ValueError):
    """A scenario (or a request on it) is invalid; the message names the value and what was expected."""


class InfeasibleMissionError(ScenarioError):
    """The goal cannot be reached from the start in exactly N steps with the available actions."""


class InfeasibleRemainderError(InfeasibleMissionError):
    """The rest of a mission cannot be planned from the committed state in the steps left.

    Raised by :meth:`~uav_cell_planner.core.Planner.plan_remainder` and ``replan``; nothing is changed,
    so the caller keeps flying its previous plan.
    """
