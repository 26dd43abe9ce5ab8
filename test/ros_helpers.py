"""Shared pieces of the ROS tests: an isolated ROS domain, executables in their own process group, a probe node.

Use in a test module::

    from ros_helpers import NodeProcess, Probe, executable

    def test_x(ros_context, tmp_path):  # the fixtures ros_context and ros_domain are in conftest.py
        probe = Probe(ros_context)
        with NodeProcess([executable("planner"), "--ros-args", "-p", "duration:=160"], tmp_path) as proc:
            ...
            assert proc.stop() == 0

Isolation: each test module gets its own ``ROS_DOMAIN_ID`` in 1..100 (starting from one derived
from the pid, the first one that no other test process on this machine holds, by a lock file, and
that no earlier module of this process used) and
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, both in this process (before ``rclpy.init``) and in
the environment of every :class:`NodeProcess`. Node processes run in their own session and are
stopped by process group, so nothing is left running after a test, whatever happens.
"""
from __future__ import annotations

import atexit
import fcntl
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, Sequence

from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Path as PathMsg

from uav_cell_planner.core import Layout
from uav_cell_planner.ros import conversions as conv
from uav_cell_planner.ros.domain import DOMAIN_IDS, domain_in_use
from uav_cell_planner.ros.interfaces import (DIAGNOSTICS_QOS, DIAGNOSTICS_TOPIC, LATCHED_QOS, MBS_LAYOUT_TOPIC,
                                             PLANNED_PATH_TOPIC, UE_LAYOUT_TOPIC, WAYPOINT_PATH_TOPIC)
from uav_cell_planner.ros.planner_node import DIAGNOSTIC_NAME

_LOCK_DIR = Path(tempfile.gettempdir()) / "uav_cell_planner_ros_domains"
#: Domain ids this process has taken, with their locks: held until the process ends and never
#: handed out twice, so a module never shares a domain with anything an earlier module left behind.
_TAKEN: dict[int, Any] = {}


def allocate_domain_id() -> int:
    """A ROS domain id in 1..100 that no other process using this helper holds and this one has not used."""
    _LOCK_DIR.mkdir(exist_ok=True)
    first = os.getpid() % len(DOMAIN_IDS)
    for k in range(len(DOMAIN_IDS)):
        domain = DOMAIN_IDS[(first + k) % len(DOMAIN_IDS)]
        if domain in _TAKEN or domain_in_use(domain):
            continue
        handle = open(_LOCK_DIR / f"{domain}.lock", "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _TAKEN[domain] = handle
        return domain
    raise RuntimeError(f"all ROS domain ids {DOMAIN_IDS.start}..{DOMAIN_IDS.stop - 1} are taken")


def ros_environment(domain_id: int) -> dict[str, str]:
    """os.environ for a process in domain ``domain_id`` with localhost-only discovery."""
    env = dict(os.environ)
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; the discovery range replaces it
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    return env


_REPO = Path(__file__).resolve().parents[1]
_SCRIPTS: dict[str, str] = {}  # console script name -> path of the script written for it


def console_scripts() -> dict[str, str]:
    """``name -> "module:function"`` of the console scripts that ``setup.py`` of the tree under test declares."""
    return dict(re.findall(r'"([\w-]+) = ([\w.]+:\w+)"', (_REPO / "setup.py").read_text()))


def executable(name: str) -> str:
    """Path of console script ``name`` as ``setup.py`` of the tree under test declares it.

    Written (once per test process, into a temporary directory) the way pip writes console scripts,
    with this interpreter: the venv's installed scripts may come from another checkout or an older
    ``setup.py`` (an editable install made before an entry point moved). Names that ``setup.py``
    does not declare are looked up next to the interpreter (the venv's bin).
    """
    entry = console_scripts().get(name)
    if entry is None:
        found = shutil.which(name, path=str(Path(sys.executable).parent))
        if found is None:
            raise FileNotFoundError(f"executable {name!r} not found next to {sys.executable}; is it installed?")
        return found
    if name not in _SCRIPTS:
        module, function = entry.split(":")
        directory = Path(tempfile.mkdtemp(prefix="uav_cell_planner_scripts_"))
        atexit.register(shutil.rmtree, directory, ignore_errors=True)
        script = directory / name
        script.write_text(f"#!{sys.executable}\nimport sys\nfrom {module} import {function}\n"
                          f"if __name__ == '__main__':\n    sys.exit({function}())\n")
        script.chmod(0o755)
        _SCRIPTS[name] = str(script)
    return _SCRIPTS[name]


class SilentAdapter:
    """A :class:`~uav_cell_planner.ros.adapter.PlannerAdapter` that does nothing: the base of the tests'
    adapters that only play one role (e.g. a flight clock)."""

    def on_plan(self, event):
        pass

    def on_message(self, record):
        pass

    def diagnostics(self):
        return []

    def close(self):
        pass


class NodeProcess:
    """An executable started in its own process group, output to a log file; stopped by group.

    :param command: argv, e.g. ``[executable("planner"), "--ros-args", "-p", "duration:=160.0"]``.
    :param log_dir: where ``<name>.log`` (stdout and stderr) goes.
    :param env: environment (default: os.environ, which the ``ros_domain`` fixture has set, unbuffered,
        with ``ROS_LOG_DIR`` = ``log_dir``).
    """

    def __init__(self, command: Sequence[str], log_dir: Path | str, env: dict[str, str] | None = None) -> None:
        self.command = list(command)
        name = Path(self.command[0]).name
        self.log_path = Path(log_dir) / f"{name}-{time.monotonic_ns()}.log"
        self._log = open(self.log_path, "wb")
        if env is None:  # ROS_LOG_DIR: node logs (and default MCAP logs) stay in the test's directory
            env = dict(os.environ, PYTHONUNBUFFERED="1", ROS_LOG_DIR=str(log_dir))
        self.process = subprocess.Popen(self.command, stdin=subprocess.DEVNULL, stdout=self._log,
                                        stderr=subprocess.STDOUT, env=env, start_new_session=True)

    @property
    def alive(self) -> bool:
        """True while the process runs."""
        return self.process.poll() is None

    def output(self) -> str:
        """Everything the process wrote so far (stdout and stderr)."""
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def wait(self, timeout: float) -> int:
        """Wait for the process to end by itself; returns its exit code (raises TimeoutExpired)."""
        return self.process.wait(timeout)

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """Send ``sig`` to the process group and wait; SIGKILL the group after ``timeout``. Returns the exit code."""
        if self.alive:
            self._signal_group(sig)
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                self._signal_group(signal.SIGKILL)
                self.process.wait(5.0)
        self._signal_group(signal.SIGKILL)  # anything the process left behind in its group
        self._log.close()
        return self.process.returncode

    def _signal_group(self, sig: int) -> None:
        try:
            os.killpg(self.process.pid, sig)
        except ProcessLookupError:
            pass

    def __enter__(self) -> "NodeProcess":
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop(signal.SIGKILL if exc[0] is not None else signal.SIGINT)


class Probe:
    """A test node with its own executor: subscribe, publish, call services, spin until a condition holds."""

    def __init__(self, context: Context, name: str = "test_probe") -> None:
        self.node = Node(f"{name}_{os.getpid()}_{time.monotonic_ns() % 1_000_000}", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)

    def collect(self, msg_type: type, topic: str, qos: Any) -> list:
        """Subscribe; returns the list the received messages are appended to."""
        received: list = []
        self.node.create_subscription(msg_type, topic, received.append, qos)
        return received

    def spin_until(self, condition: Callable[[], bool], timeout: float) -> bool:
        """Spin until ``condition()`` is true (True) or ``timeout`` s pass (False)."""
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.01)
        return True

    def spin_for(self, seconds: float) -> None:
        """Spin for ``seconds`` (to see that nothing more arrives)."""
        self.spin_until(lambda: False, seconds)

    def result(self, future: Any, timeout: float) -> Any:
        """Spin until ``future`` is done; its result (AssertionError on timeout)."""
        assert self.spin_until(future.done, timeout), f"no answer within {timeout} s"
        return future.result()

    def wait_for_subscribers(self, publisher: Any, count: int, timeout: float) -> bool:
        """Spin until ``publisher`` has at least ``count`` matched subscriptions."""
        return self.spin_until(lambda: publisher.get_subscription_count() >= count, timeout)

    def close(self) -> None:
        """Destroy the node and the executor."""
        self.executor.remove_node(self.node)
        self.node.destroy_node()
        self.executor.shutdown()


#: Timeout of :class:`PlannerGraph`'s waits, s (anything that should take well under a second).
GRAPH_TIMEOUT = 20.0


class PlannerGraph:
    """The probe's side of the planner's interfaces: layout publishers, path and diagnostics collectors."""

    def __init__(self, probe: Probe) -> None:
        self.probe = probe
        node = probe.node
        self.mbs_pub = node.create_publisher(PoseArray, MBS_LAYOUT_TOPIC, LATCHED_QOS)
        self.ue_pub = node.create_publisher(PoseArray, UE_LAYOUT_TOPIC, LATCHED_QOS)
        self.paths = probe.collect(PathMsg, PLANNED_PATH_TOPIC, LATCHED_QOS)
        self.waypoints = probe.collect(PathMsg, WAYPOINT_PATH_TOPIC, LATCHED_QOS)
        self.diagnostics = probe.collect(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)

    def publish(self, layout: Layout, frame_id: str = "map") -> None:
        self.mbs_pub.publish(conv.xy_to_pose_array(layout.mbs_xy, 30.0, frame_id, 0))
        self.ue_pub.publish(conv.xy_to_pose_array(layout.ue_xy, 2.0, frame_id, 0))

    def wait_paths(self, count: int) -> None:
        assert self.probe.spin_until(lambda: len(self.paths) >= count and len(self.waypoints) >= count, GRAPH_TIMEOUT), (
            f"expected {count} planned paths, got {len(self.paths)}")

    def planner_statuses(self, since: int = 0) -> list[DiagnosticStatus]:
        return [s for a in self.diagnostics[since:] for s in a.status if s.name == DIAGNOSTIC_NAME]

    def wait_status(self, since: int, level: bytes, fragment: str) -> DiagnosticStatus:
        def found() -> DiagnosticStatus | None:
            return next((s for s in self.planner_statuses(since) if s.level == level and fragment in s.message), None)
        assert self.probe.spin_until(lambda: found() is not None, GRAPH_TIMEOUT), (
            f"no diagnostics of level {level!r} with {fragment!r}; got {[s.message for s in self.planner_statuses(since)]}")
        return found()
