"""The planner node's adapters: the ROS side of the vehicle link (MAVLink itself is :mod:`uav_cell_planner.mavlink`)."""
