"""``main()`` of every node of the package: init, spin, clean shutdown (ros2/examples minimal_publisher style).

The shutdown rule: a SIGINT or SIGTERM at any moment -- during the imports, ``rclpy.init``, the
node's construction, a plan, a publish, the destruction of the node -- ends the process with exit
code 0 and no traceback. "Any moment" starts with the first line of the console entry point
(:mod:`.entry_points`); before it only the interpreter's own start-up runs (about 30 ms), where the
operating system's defaults apply, as for any program. :mod:`.stop_signals` makes both signals a recorded request (no
``KeyboardInterrupt``); rclpy's handler, installed by ``rclpy.init`` and chained to it, shuts the
context down, which ends ``spin`` (and the spin loop looks at the request at least every
:data:`STOP_POLL_S`, in case that wake-up is lost). What a shut-down context makes fail on the way (a publish on an
invalidated context, ``spin`` failing to build its wait set, a parameter event during
construction: ``RCLError``) is part of stopping, not an error, once a stop was requested or the
context is no longer ok; any other exception still propagates.
"""
from __future__ import annotations

import os
import re
import sys
import tempfile
from typing import Callable

import rclpy
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node

from ..core import ScenarioError
from . import stop_signals

#: Longest wait of the spin loop before it looks at the stop request again, s (wall).
STOP_POLL_S = 0.2
#: Exit code of a user error (bad parameter, unreadable scenario, bad ROS arguments), as argparse uses it.
EXIT_USAGE = 2


def run_node(make_node: Callable[[], Node], prog: str, args: list[str] | None = None) -> int:
    """Create the node, spin it until SIGINT or SIGTERM, destroy it; returns the exit code.

    0 after SIGINT/SIGTERM, whenever it arrives (see the module docstring); 2 with one
    ``<prog>: error: ...`` line on stderr when the ROS arguments (``--ros-args ...``: a params file
    that cannot be read, ``-p x:=``, a bad remap) or the parameters are invalid.
    """
    stop_signals.install()  # the entry points did already, before the imports; idempotent
    try:
        return _run(make_node, prog, args)
    finally:
        stop_signals.ignore()  # done: a second signal now must not kill the exiting interpreter


def _run(make_node: Callable[[], Node], prog: str, args: list[str] | None) -> int:
    if stop_signals.requested():
        return 0
    try:
        init_ros(args)  # adds rclpy's SIGINT/SIGTERM handler (shuts the context down), chained to ours
    except BadRosArguments as err:
        print(f"{prog}: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    node = None
    code = 0
    try:
        if not stopping():
            node = make_node()
        if not stopping():
            _spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ScenarioError, InvalidParameterValueException, InvalidParameterTypeException) as err:
        print(f"{prog}: error: {user_message(err)}", file=sys.stderr)
        code = EXIT_USAGE
    except Exception:
        if not stopping():
            raise
    finally:
        if node is not None:
            _destroy(node, prog)
        rclpy.try_shutdown()
    return code


def _spin(node: Node) -> None:
    """``rclpy.spin(node)`` that also ends on a recorded stop request, seen within :data:`STOP_POLL_S`.

    rclpy's signal handler wakes the executor's wait set through a guard condition, but not always:
    a node stuck in ``rcl_wait`` after a SIGTERM was seen here in about 1 of 10 stops of
    ``layout_publisher``. A finite wait returns to Python, which runs the recorded stop's handler.
    """
    executor = rclpy.get_global_executor()
    executor.add_node(node)
    try:
        while not stopping():
            executor.spin_once(timeout_sec=STOP_POLL_S)
    finally:
        executor.remove_node(node)


def stopping() -> bool:
    """True once a stop was requested (SIGINT/SIGTERM) or the default context was shut down."""
    return stop_signals.requested() or not rclpy.ok()


def _destroy(node: Node, prog: str) -> None:
    """Destroy ``node`` (closing its adapters: the MCAP log is finished here); never raises while stopping."""
    try:
        node.destroy_node()
    except Exception as err:
        if not stopping():
            raise
        if not isinstance(err, (_rclpy.RCLError, _rclpy.InvalidHandle)):  # those: the context is gone, as expected
            print(f"{prog}: warning: while shutting down: {' '.join(str(err).split()) or type(err).__name__}",
                  file=sys.stderr)


class BadRosArguments(ValueError):
    """rcl refused the ROS arguments (``--ros-args ...``); ``str()`` is one line naming the argument."""


def init_ros(args: list[str] | None = None) -> None:
    """``rclpy.init(args=args)``, with bad ROS arguments as one :class:`BadRosArguments` line.

    rcl logs its own ``[ERROR] ... Failed to parse global arguments`` (and sometimes a warning) on
    stderr before raising; stderr (fd 2) is captured during the call: written back unchanged on
    success, folded into the one line on failure.

    :raises BadRosArguments: e.g. ``bad ROS arguments: couldn't parse params file '--params-file
        /x.yaml': Error opening YAML file``.
    """
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with tempfile.TemporaryFile() as capture:
            os.dup2(capture.fileno(), 2)
            try:
                rclpy.init(args=args)
                failure = None
            except _rclpy.RCLError as err:
                failure = err
            finally:
                os.dup2(saved, 2)
            capture.seek(0)
            log = capture.read()
    finally:
        os.close(saved)
    if failure is not None:
        raise BadRosArguments(f"bad ROS arguments: {rcl_message(failure)}{rcl_hint(log)}") from None
    if log:
        os.write(2, log)


_RCL_LOCATION = re.compile(r",? at /\S+:\d+")


def rcl_message(err: Exception) -> str:
    """One line of an RCLError from ``rcl_init``, without source locations and rcl's filler.

    ``failed to initialize rcl: Couldn't parse params file: '--params-file /x.yaml'. Error: Error
    opening YAML file, at /project/src/parser.c:271, at .../arguments.c:415`` becomes
    ``couldn't parse params file '--params-file /x.yaml': Error opening YAML file``.
    """
    text = _RCL_LOCATION.sub("", " ".join(str(err).split()))
    text = text.removeprefix("failed to initialize rcl: ")
    what, _, detail = text.partition(". Error: ")
    what = re.sub(r"^Couldn't parse (.*?): ('.*')$", r"couldn't parse \1 \2", what)
    detail = "" if detail.strip() in ("", "error not set") else detail.strip()
    return f"{what}: {detail}" if detail else what


def rcl_hint(log: bytes) -> str:
    """rcl's warnings from a failed init (e.g. ``Namespace not remapped to a fully qualified name``), as a suffix."""
    warnings = [m.group(1).strip() for m in re.finditer(rb"\[WARN\] \[[^\]]*\] \[rcl\]: (.*)", log)]
    return "".join(f" (rcl: {w.decode(errors='replace')})" for w in warnings)


def user_message(err: Exception) -> str:
    """One line for a parameter error: the validation reason without rclpy's wrapping."""
    text = str(err.args[0]) if err.args else str(err)
    if "Reason: " in text:  # InvalidParameterValueException: '... Reason: <reason>: <name>'
        text = text.split("Reason: ", 1)[1]
        text = text.rsplit(": ", 1)[0] if ": " in text else text
    return " ".join(text.split())
