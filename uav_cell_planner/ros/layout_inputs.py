"""The layouts the planner node holds: the MBS positions and the UE layout, with where the UEs came from.

``mbs_layout`` and ``ue_layout`` are PoseArrays (static positions); a ``ue_state`` PointCloud2 (:mod:`.ue_state`)
gives the UE positions with their velocities and stamp, and the latest of ``ue_layout`` and ``ue_state``
is the UE layout. Positions are map-frame metres (x east, y north), velocities m/s, stamps ROS time ns.
:meth:`LayoutInputs.accept` decodes and checks a message (the frame, finite values, inside the mission
area: else :class:`~uav_cell_planner.core.ScenarioError`, the held layout unchanged) and tells whether it
changes what is held (a republished layout gives no new plan).
"""
from __future__ import annotations

import numpy as np

from ..core import ScenarioError
from ..core.layout import check_positions_inside
from . import conversions as conv
from . import ue_state
from .interfaces import MBS_LAYOUT_TOPIC, UE_LAYOUT_TOPIC, UE_STATE_TOPIC

#: The UE motion of the last accepted ``ue_state``: (its positions array, velocities (K, 2) m/s, stamp ns).
UeMotion = tuple[np.ndarray, np.ndarray, int]


class LayoutInputs:
    """The held layouts (see the module docstring); both None until received."""

    def __init__(self) -> None:
        self.xy: dict[str, np.ndarray | None] = {UE_LAYOUT_TOPIC: None, MBS_LAYOUT_TOPIC: None}
        #: Used while its positions array is the UE layout (a ``ue_layout`` PoseArray replaces it: static UEs).
        self.ue_motion: UeMotion | None = None

    @property
    def ue(self) -> np.ndarray | None:
        """(K, 2) UE positions held, m."""
        return self.xy[UE_LAYOUT_TOPIC]

    @property
    def mbs(self) -> np.ndarray | None:
        """(M, 2) MBS positions held, m."""
        return self.xy[MBS_LAYOUT_TOPIC]

    def missing(self) -> list[str]:
        """The layout topics not received yet (``ue_layout`` standing for the UE layout)."""
        return [topic for topic, xy in self.xy.items() if xy is None]

    def clear(self) -> None:
        """Forget both layouts (the node's cleanup)."""
        self.xy = {UE_LAYOUT_TOPIC: None, MBS_LAYOUT_TOPIC: None}
        self.ue_motion = None

    def accept(self, topic: str, data: bytes, frame_id: str,
               area: tuple[float, float, float, float]) -> tuple[np.ndarray, bool]:
        """Decode the CDR ``data`` of ``topic`` and hold it: ``(its positions, True)``, or ``(..., False)`` if
        it is the layout held (bit for bit, :meth:`holds`; nothing changes).

        :param frame_id: the frame the layouts must be in.
        :param area: ``(x_min, y_min, x_max, y_max)`` of the mission, m: every position must lie inside.
        :raises ScenarioError: a message in another frame, with NaN/inf, outside the area or empty, or a
            ``ue_state`` stamped before the one held (out of order) (named).
        """
        if topic == UE_STATE_TOPIC:
            state = ue_state.ue_state_from_cdr(data, frame_id, topic)
            xy = state.xy
            held_stamp = self.ue_motion[2] if self.ue_motion is not None else 0
            if state.stamp_ns != 0 and held_stamp != 0 and state.stamp_ns < held_stamp:
                raise ScenarioError(
                    f"{topic}: stamp {state.stamp_ns / 1e9:.3f} s is before that of the UE state held "
                    f"({held_stamp / 1e9:.3f} s): a state out of order is not taken")
        else:
            xy = conv.layout_xy_from_cdr(data, frame_id, topic)
        check_positions_inside(f"{topic}:", xy, area)
        motion = (state.velocity, state.stamp_ns) if topic == UE_STATE_TOPIC else None
        if self.holds(topic, xy, motion):
            return xy, False
        if topic == UE_STATE_TOPIC:  # the UE layout, with its velocities
            self.xy[UE_LAYOUT_TOPIC], self.ue_motion = xy, (xy, state.velocity, state.stamp_ns)
        else:
            self.xy[topic] = xy
        return xy, True

    def holds(self, topic: str, xy: np.ndarray, motion: tuple[np.ndarray, int] | None) -> bool:
        """True if the layout of ``topic`` is the one held, bit for bit: the positions, and for the UEs
        where they came from (``ue_layout``: static, ``motion`` None; ``ue_state``: the same velocities and
        stamp, ``motion`` = (velocities, stamp ns))."""
        held = self.xy[UE_LAYOUT_TOPIC if topic == UE_STATE_TOPIC else topic]
        if held is None or not np.array_equal(held, xy):  # (np.array_equal compares the shapes too)
            return False
        if topic == MBS_LAYOUT_TOPIC:
            return True
        from_state = self.ue_motion is not None and self.ue_motion[0] is held
        if motion is None or not from_state:
            return motion is None and not from_state
        assert self.ue_motion is not None
        _, velocity, stamp_ns = self.ue_motion
        return stamp_ns == motion[1] and np.array_equal(velocity, motion[0])
