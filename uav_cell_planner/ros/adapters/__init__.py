"""The planner node's adapters, the implementations of :mod:`uav_cell_planner.ros.adapter`.

- :mod:`.recorder` -- :class:`~.recorder.NodeRecorder`, the MCAP flight log;
- :mod:`.vehicle` -- :class:`~.vehicle.NodeVehicle`, the MAVLink link (upload and flight), and
  :mod:`.flight`, its flight on the mission clock.

Only the composition root (:mod:`uav_cell_planner.ros.planner_main`) builds them; they never
import each other (``make lint``'s import contracts) and meet through the node's topics.
"""
