"""Console entry points of the nodes (``planner``, ``layout_publisher``; see ``setup.py``).

Each installs :mod:`.stop_signals` first and only then imports its node module, whose imports
(rclpy, the message packages, numpy) take a few hundred milliseconds: a SIGINT or SIGTERM in that
time is recorded and ends the process with exit code 0 instead of a ``KeyboardInterrupt``
traceback or a kill by signal; once ``main`` returns, both signals are ignored while the
interpreter exits. This module imports nothing else at load time: the imports inside the two
functions below are that early-signal trick on purpose (the one exception to the package's rule of
imports at module top), not a way around a dependency.
"""
from __future__ import annotations

from . import stop_signals


def planner() -> int:
    """``planner``: the planner node and its adapters (:func:`uav_cell_planner.ros.planner_main.main`)."""
    stop_signals.install()
    try:
        from .planner_main import main  # after install(): see the module docstring

        return main()
    finally:
        stop_signals.ignore()


def layout_publisher() -> int:
    """``layout_publisher``: the layout publisher node (:func:`uav_cell_planner.ros.layout_publisher.main`)."""
    stop_signals.install()
    try:
        from .layout_publisher import main  # after install(): see the module docstring

        return main()
    finally:
        stop_signals.ignore()
