"""The recorder's files in the ROS 2 MCAP profile, read back by two independent readers."""
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from geometry_msgs.msg import PoseArray

from mcap_support import record_core_plans
from uav_cell_planner.log import topics as T
from uav_cell_planner.log.msgdefs import full_definition, type_hash
from uav_cell_planner.log.recorder import McapRecorder, RecorderError
from uav_cell_planner.log.rosbag2_format import Qos


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("log") / "run.mcap"
    layouts = record_core_plans(path, seeds=(1, 2, 3))
    return path, layouts


def test_rosbags_decodes_every_message_and_layouts_are_byte_identical(recorded):
    path, layouts = recorded
    ue_written = [ue for ue, _ in layouts]
    mbs_written = [mbs for _, mbs in layouts]
    seen: dict[str, list[bytes]] = {}
    with AnyReader([Path(path)]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types == {topic: type_name for topic, (type_name, _) in T.TOPICS.items()}
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)  # every message decodes with the stored schema
            seen.setdefault(connection.topic, []).append(bytes(raw))
        latched = {c.topic: c.ext.offered_qos_profiles[0].durability.name for c in reader.connections}
    assert seen[T.UE_LAYOUT] == ue_written
    assert seen[T.MBS_LAYOUT] == mbs_written
    assert len(seen[T.PLANNED_PATH]) == len(seen[T.WAYPOINT_PATH]) == 3
    assert latched[T.PLANNED_PATH] == "TRANSIENT_LOCAL" and latched[T.DIAGNOSTICS] == "VOLATILE"


def test_mcap_ros2_decodes_every_message_and_layout_positions_match(recorded):
    path, layouts = recorded
    ue_positions = []
    count = 0
    for item in read_ros2_messages(str(path)):
        count += 1
        if item.channel.topic == T.UE_LAYOUT:
            ue_positions.append([(p.position.x, p.position.y) for p in item.ros_msg.poses])
    expected = [[(p.position.x, p.position.y) for p in deserialize_message(ue, PoseArray).poses] for ue, _ in layouts]
    assert ue_positions == expected
    # 1 parameter snapshot + per plan: 2 layouts, plan inputs, 2 paths, markers, heat map
    assert count == 1 + 3 * 7


def test_file_has_the_ros2_profile_and_rosbag2_metadata(recorded):
    path, _ = recorded
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        header, summary = reader.get_header(), reader.get_summary()
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert header.profile == "ros2"
    for channel in summary.channels.values():
        schema = summary.schemas[channel.schema_id]
        assert channel.message_encoding == "cdr" and schema.encoding == "ros2msg"
        assert schema.data.decode() == full_definition(schema.name)
        qos = yaml.safe_load(channel.metadata["offered_qos_profiles"])
        assert qos[0]["reliability"] == "reliable" and qos[0]["history"] == "keep_last"
        assert channel.metadata["topic_type_hash"] == type_hash(schema.name) != ""
    bag = yaml.safe_load(metadata["rosbag2"]["serialized_metadata"])
    assert bag["version"] == 9 and bag["ros_distro"] == "jazzy" and bag["storage_identifier"] == "mcap"
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in bag["topics_with_message_count"]}
    assert counts == {c.topic: summary.statistics.channel_message_counts.get(cid, 0)
                      for cid, c in summary.channels.items()}
    assert bag["message_count"] == summary.statistics.message_count == 22


def test_schema_text_is_rosbag2s_concatenation():
    text = full_definition("nav_msgs/msg/Path")
    parts = text.split("\n" + "=" * 80 + "\n")
    assert parts[0] == (Path(__import__("sys").prefix) / "share/nav_msgs/msg/Path.msg").read_text()
    # depth first, dependencies of each file in sorted order, each type once
    assert [p.split("\n", 1)[0] for p in parts[1:]] == [
        "MSG: geometry_msgs/PoseStamped", "MSG: geometry_msgs/Pose", "MSG: geometry_msgs/Point",
        "MSG: geometry_msgs/Quaternion", "MSG: std_msgs/Header", "MSG: builtin_interfaces/Time",
    ]


def test_unwritable_paths_raise_a_named_error(tmp_path):
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    for bad in (blocker / "sub" / "log.mcap", tmp_path, Path("/dev/full")):
        with pytest.raises(RecorderError, match=str(bad)):
            McapRecorder().open(bad)


def test_write_after_close_or_unknown_type_returns_false_without_raising(tmp_path):
    errors = []
    rec = McapRecorder(on_error=errors.append).open(tmp_path / "a.mcap")
    assert not rec.write("/x", "no_such_msgs/msg/Nothing", b"\0\1\0\0", 1)
    assert errors and "no_such_msgs" in errors[0]
    assert rec.write("/x", "std_msgs/msg/String", b"\0\1\0\0\1\0\0\0\0\0\0\0", 1, qos=Qos(depth=1))
    assert not rec.write("/x", "std_msgs/msg/Int32", b"\0\1\0\0\0\0\0\0", 2)  # type clash on a topic
    rec.close()
    assert not rec.write("/x", "std_msgs/msg/String", b"\0\1\0\0\1\0\0\0\0\0\0\0", 3)


def test_disk_full_disables_recording_and_planning_goes_on(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "capped.mcap"
    script = Path(__file__).with_name("mcap_fsize_writer.py")
    run = subprocess.run([sys.executable, str(script), str(out), "150000"], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, run.stderr
    assert f"disabled: MCAP log '{out}' disabled after a write error: File too large" in run.stdout
    assert "active False" in run.stdout and "planned 40" in run.stdout
    from uav_cell_planner.log.reader import read_log

    kept = read_log(out)
    assert kept.truncated and len(kept.on(T.PLANNED_PATH)) > 0
    assert np.all(np.diff([m.log_time_ns for m in kept.messages]) >= 0)
