"""uav_cell_planner: deadline-constrained trajectories for UAV-assisted cellular networks.

The numerical core lives in :mod:`uav_cell_planner.core` (numpy only, no ROS);
``ros``, ``mavlink``, ``log``, ``study`` and ``cli`` are adapters around it.
"""

__version__ = "0.1.0"
