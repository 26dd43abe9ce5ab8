"""MCAP flight log of the planner, file side: writing, reading and the rosbag2 details (see doc/mcap.md).

Pure MCAP: bytes, schemas, channels and metadata; no ROS import (``make lint``'s contracts). The ROS
side -- building and decoding the messages, the node's recorder, ``--check``, ``--summary`` and
``--publish`` -- is :mod:`uav_cell_planner.ros.flight_log` and :mod:`uav_cell_planner.ros.adapters.recorder`.

- :mod:`.recorder` -- :class:`McapRecorder` (ROS 2 profile, crash-safe chunks), over :mod:`.bag_writer`;
- :mod:`.recover` -- :func:`recover`, a damaged or truncated log rewritten with what is intact;
- :mod:`.reader` -- :func:`read_log`, tolerant of a truncated tail, strict about damage; what it gives: :mod:`.contents`;
- :mod:`.topics` -- the log's topics, their types and QoS; :mod:`.plan_inputs` -- a plan's record;
- :mod:`.msgdefs`, :mod:`.rosbag2_format` -- the rosbag2 file details (schemas, QoS and bag metadata).
"""
from .reader import LogReadError, read_log
from .recorder import McapRecorder, RecorderError
from .recover import recover

__all__ = ["LogReadError", "McapRecorder", "RecorderError", "read_log", "recover"]
