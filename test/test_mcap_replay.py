"""uav-cell-replay: --check reproduces recorded plans and names the one that differs; --summary; errors."""
import subprocess
import sys

import pytest

from mcap_support import record_core_plans
from uav_cell_planner.cli.replay import main
from uav_cell_planner.core import Mission, Planner, random_layout
from uav_cell_planner.log import topics as T
from uav_cell_planner.ros.cdr import serialize_exact
from uav_cell_planner.ros.flight_log.codec import deserialize
from uav_cell_planner.log.reader import read_log
from uav_cell_planner.log.recorder import McapRecorder
from uav_cell_planner.log.topics import topic_qos


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    path = tmp_path_factory.mktemp("replay") / "run.mcap"
    record_core_plans(path, seeds=(4, 5, 6), mission=Mission(duration=200.0), output_period_s=0.5)
    return path


def rewrite(src, dst, edit):
    """Copy a log message by message; ``edit(plan_number, message)`` returns the bytes to write (the number of
    the last plan record before the message, from 1 as the node numbers them; 0 before the first)."""
    contents = read_log(src)
    qos = topic_qos(contents)
    rec = McapRecorder().open(dst)
    for topic, type_name in contents.topics().items():
        rec.add_topic(topic, type_name, qos[topic])
    plan = 0
    for msg in contents.messages:
        plan += msg.topic == T.PLAN_INPUTS
        rec.write(msg.topic, msg.type_name, edit(plan, msg), msg.log_time_ns, msg.publish_time_ns)
    rec.close()
    return contents


def test_check_reproduces_every_plan(log, capsys):
    assert main([str(log), "--check"]) == 0
    out = capsys.readouterr().out
    assert "check: 3 of 3 plans reproduced exactly" in out
    assert out.count("reproduced (max position error 0 m)") == 3


def _shift_pose(index, topic, field):
    def edit(plan, msg):
        if plan != index or msg.topic != topic:
            return msg.data
        path = deserialize(msg)
        if field == "x":
            path.poses[5].pose.position.x += 1e-6
        else:
            path.poses[7].header.stamp.nanosec += 1
        return serialize_exact(path)
    return edit


@pytest.mark.parametrize("topic,field,expected", [
    (T.WAYPOINT_PATH, "x", "waypoint_path pose 5 at"),
    (T.PLANNED_PATH, "stamp", "planned_path pose 7 stamp"),
])
def test_tampered_path_fails_check_and_names_the_plan(log, tmp_path, capsys, topic, field, expected):
    bad = tmp_path / "tampered.mcap"
    contents = rewrite(log, bad, _shift_pose(2, topic, field))
    assert main([str(bad), "--check"]) == 1
    out = capsys.readouterr().out
    plan_time = contents.on(T.PLAN_INPUTS)[1].log_time_ns
    differs = [line for line in out.splitlines() if "DIFFERS" in line]
    assert len(differs) == 1 and differs[0].startswith("plan 2 at ") and f"({plan_time} ns)" in differs[0]
    assert expected in differs[0]
    assert "check: 2 of 3 plans reproduced exactly -- FAILED" in out


def test_check_fails_when_a_plan_layout_is_not_in_the_log(log, tmp_path, capsys):
    def edit(plan, msg):
        if plan == 2 and msg.topic == T.MBS_LAYOUT:  # recorded after plan 2, used by plan 3
            layout = deserialize(msg)
            layout.poses[0].position.y += 1.0
            return serialize_exact(layout)
        return msg.data
    bad = tmp_path / "layout.mcap"
    rewrite(log, bad, edit)
    assert main([str(bad), "--check"]) == 1
    differs = [line for line in capsys.readouterr().out.splitlines() if "DIFFERS" in line]
    assert len(differs) == 1 and differs[0].startswith("plan 3 at ")
    assert "mbs_layout of the plan not found in the log" in differs[0]


def test_summary_lists_topics_and_plans_with_figures(log, capsys):
    assert main([str(log), "--summary"]) == 0
    out = capsys.readouterr().out
    assert "state: complete; profile 'ros2'" in out
    assert f"{T.PLANNED_PATH:34s} {'nav_msgs/msg/Path':38s}      3 msgs  (reliable, transient_local, depth 1)" in out
    mission = Mission(duration=200.0)
    planner = Planner(mission, random_layout(5, 4, 30, mission.area))
    plan = planner.plan("pf")
    ev = planner.evaluate(plan.trajectory())
    assert "plan 2 at" in out  # seed 5: the second plan, numbered from 1 as the node numbers its plans
    line = [ln for ln in out.splitlines() if ln.strip().startswith("plan 2 at")][0]
    assert f"J={plan.objective_value:.6g}" in line and f"flown capacity={ev.capacity:.6g} bps/Hz" in line


def test_user_errors_are_one_line_exit_2(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_text("hello")
    for args in ([str(tmp_path / "missing.mcap")], [str(junk), "--check"]):
        run = subprocess.run([sys.executable, "-m", "uav_cell_planner.cli.replay", *args], capture_output=True,
                             text=True, timeout=60)
        assert run.returncode == 2 and "Traceback" not in run.stderr
        assert len(run.stderr.strip().splitlines()) == 1 and args[0] in run.stderr


def test_recover_option_writes_a_checkable_file(log, tmp_path, capsys):
    data = log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) - 200])  # summary and footer gone
    fixed = tmp_path / "fixed.mcap"
    assert main([str(cut), "--recover", str(fixed)]) == 0
    assert "truncated" in capsys.readouterr().out
    assert main([str(fixed), "--check"]) == 0
