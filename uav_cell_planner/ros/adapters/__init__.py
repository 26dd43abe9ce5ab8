"""The planner node's adapters, the implementations of :mod:`uav_cell_planner.ros.adapter`.

- :mod:`.recorder` -- :class:`~.recorder.NodeRecorder`, the MCAP flight log;
- :mod:`.vehicle` -- :class:`~.vehicle.NodeVehicle`, the ROS side of the MAVLink link over the
  ROS-free :class:`~uav_cell_planner.mavlink.session.VehicleSession` (upload and flight), with
  :mod:`.vehicle_params` (its parameters), :mod:`.vehicle_status` (its /diagnostics),
  :mod:`.vehicle_outputs` (mission files, MAVLink records) and :mod:`.flight` (its flight thread).

Only the composition root (:mod:`uav_cell_planner.ros.planner_main`) builds them; they never
import each other (``make lint``'s import contracts) and meet through the node's topics.
"""
