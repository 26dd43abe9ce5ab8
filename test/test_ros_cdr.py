"""The vectorised CDR of Path and PoseArray equals rclpy's serialization (plain unit tests, no graph)."""
from __future__ import annotations

import numpy as np
import pytest
from nav_msgs.msg import Path
from rclpy.serialization import deserialize_message, serialize_message

from uav_cell_planner.core import DEFAULT_MISSION, Planner, ScenarioError, Trajectory, random_layout, sample_times
from uav_cell_planner.ros import cdr
from uav_cell_planner.ros import conversions as conv

FRAMES = ["", "a", "ab", "abc", "map", "abcd", "abcdefg", "abcdefgh", "base_link_9", "wörld"]  # every alignment


@pytest.fixture(scope="module")
def flown() -> Trajectory:
    plan = Planner(DEFAULT_MISSION, random_layout(2, 4, 50, DEFAULT_MISSION.area)).plan("pf")
    return plan.trajectory(sample_times(DEFAULT_MISSION.duration, 1.0))


@pytest.mark.parametrize("frame_id", FRAMES)
@pytest.mark.parametrize("count", [0, 1, 2, 241])
def test_path_bytes_deserialize_to_the_message_built_by_rclpy(flown, frame_id, count):
    part = Trajectory(flown.times_s[:count], flown.xy_m[:count], flown.velocity_mps[:count])
    start_ns = 1_797_000_000_123_456_789
    expected = conv.trajectory_to_path(part, 120.0, frame_id, start_ns)
    data = conv.trajectory_to_path_cdr(part, 120.0, frame_id, start_ns)
    assert len(data) == len(serialize_message(expected))
    assert deserialize_message(data, Path) == expected


def test_path_bytes_are_deterministic(flown):
    # rclpy leaves padding bytes uninitialised; these are zero, so equal paths give equal bytes.
    a = conv.trajectory_to_path_cdr(flown, 120.0, "map", 5)
    b = conv.trajectory_to_path_cdr(flown, 120.0, "map", 5)
    assert a == b and a[:4] == cdr.ENCAPSULATION


@pytest.mark.parametrize("frame_id", FRAMES)
@pytest.mark.parametrize("count", [0, 1, 3, 100])
def test_pose_array_positions_are_read_from_rclpy_bytes(frame_id, count):
    xy = random_layout(7, 1, max(count, 1), DEFAULT_MISSION.area).ue_xy[:count]
    msg = conv.xy_to_pose_array(xy, 2.0, frame_id, 1_234_567_890_123)
    frame, stamp_ns, xyz = cdr.decode_pose_array(serialize_message(msg))
    assert frame == frame_id and stamp_ns == 1_234_567_890_123
    np.testing.assert_array_equal(xyz[:, :2], xy)
    np.testing.assert_array_equal(xyz[:, 2], np.full(count, 2.0))


def test_truncated_or_foreign_bytes_are_refused():
    data = serialize_message(conv.xy_to_pose_array(np.ones((3, 2)), 2.0, "map", 0))
    with pytest.raises(cdr.CdrError, match="needs"):
        cdr.decode_pose_array(data[:-8])
    with pytest.raises(cdr.CdrError, match="not a little-endian CDR"):
        cdr.decode_pose_array(b"\x00\x00" + data[2:])
    with pytest.raises(ScenarioError, match="ue_layout: "):
        conv.layout_xy_from_cdr(data[:10], "map", "ue_layout")
