"""cli adapters of uav_cell_planner."""
