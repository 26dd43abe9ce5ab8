"""The ROS side of the MCAP flight log (the file side, pure MCAP, is :mod:`uav_cell_planner.log`).

- :mod:`.planner_log` -- :class:`~.planner_log.PlannerLog`, what the node records and when (the contract);
- :mod:`.codec` -- rclpy messages <-> recorded bytes, type names and QoS profiles;
- :mod:`.parameter_events` -- the parameter and plan-inputs records (``ParameterEvent`` snapshots);
- :mod:`.visuals` -- the layout markers and the SIR heat map;
- :mod:`.check`, :mod:`.summary`, :mod:`.replay` -- ``uav-cell-replay --check / --summary / --publish``.

The node's recorder adapter is :mod:`uav_cell_planner.ros.adapters.recorder`.
"""
