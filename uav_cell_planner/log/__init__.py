"""MCAP flight log of the planner and its replay (see doc/mcap.md).

- :mod:`.recorder` -- :class:`McapRecorder` (ROS 2 profile, crash-safe chunks), :func:`recover`;
- :mod:`.planner_log` -- :class:`PlannerLog`, what the node records and when (the contract);
- :mod:`.node_recorder` -- the planner-node extension ``uav_cell_planner.log.node_recorder:attach``;
- :mod:`.reader` -- :func:`read_log`, tolerant of a truncated tail;
- :mod:`.check`, :mod:`.replay` -- ``uav-cell-replay --check / --summary / --publish``;
- :mod:`.visuals` -- layout markers and the SIR heat map; :mod:`.topics` -- topics, types, QoS;
- :mod:`.msgdefs`, :mod:`.rosbag2_format`, :mod:`.cdr` -- the rosbag2 file details.
"""
from .planner_log import PlannerLog
from .reader import LogReadError, read_log
from .recorder import McapRecorder, RecorderError, recover

__all__ = ["LogReadError", "McapRecorder", "PlannerLog", "RecorderError", "read_log", "recover"]
