"""Numerical constants shared by the core."""

#: Tolerance of doc/model.md for "is a grid point" (grid units), "T is a multiple of delta"
#: (in steps) and the speed check (m/s).
TOLERANCE = 1e-9
