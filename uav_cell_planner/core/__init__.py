"""The planning core of doc/model.md: numpy only, no ROS, no I/O.

Typical use::

    from uav_cell_planner.core import Mission, Planner, random_layout
    planner = Planner(Mission(), random_layout(seed=1, n_mbs=4, n_ues=100))
    plan = planner.plan("pf")            # plan.waypoints_xy, plan.objective_value
    flown = plan.trajectory()            # Bezier-smoothed, sampled at i * delta
    print(planner.evaluate(flown))       # capacity and outage
"""
from .actions import ALL_ACTIONS, available_actions
from .errors import InfeasibleMissionError, InfeasibleRemainderError, ScenarioError
from .evaluation import Evaluation, evaluate, evaluate_moving
from .grid import Grid
from .joining import joined_trajectory
from .layout import Layout, random_layout, random_ue_velocities
from .mission import DEFAULT_MISSION, PER_PLAN_FIELDS, Mission, minimum_steps
from .objectives import OBJECTIVES, check_objective
from .planner import Planner, plan
from .plans import SMOOTHING, Plan, RemainderPlan
from .radio import RadioModel, hata_suburban_db
from .scenario import Scenario, scenario_from_dict, scenario_to_dict
from .trajectory import Trajectory, bezier_trajectory, mission_stamps_ns, sample_times, waypoint_trajectory

__all__ = [
    "ALL_ACTIONS", "available_actions", "InfeasibleMissionError", "InfeasibleRemainderError", "ScenarioError",
    "Evaluation", "evaluate", "evaluate_moving", "Grid", "Layout", "random_layout", "random_ue_velocities", "DEFAULT_MISSION", "PER_PLAN_FIELDS", "Mission", "minimum_steps", "OBJECTIVES",
    "check_objective", "SMOOTHING", "Plan", "Planner", "RemainderPlan", "joined_trajectory", "plan", "RadioModel", "hata_suburban_db", "Scenario",
    "scenario_from_dict", "scenario_to_dict", "Trajectory", "bezier_trajectory", "mission_stamps_ns", "sample_times",
    "waypoint_trajectory",
]
