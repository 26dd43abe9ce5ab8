"""log adapters of uav_cell_planner."""
