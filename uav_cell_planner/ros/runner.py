"""``main()`` of every node of the package: init, spin, clean shutdown (ros2/examples minimal_publisher style)."""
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

#: Exit code of a user error (bad parameter, unreadable scenario), as argparse uses it.
EXIT_USAGE = 2


def run_node(make_node: Callable[[], Node], prog: str, args: list[str] | None = None) -> int:
    """Create the node, spin it until SIGINT or SIGTERM, destroy it; returns the exit code.

    0 after SIGINT/SIGTERM (rclpy's handlers shut the context down and end ``spin``); 2 with one
    ``<prog>: error: ...`` line on stderr when the ROS arguments (``--ros-args ...``: a params file
    that cannot be read, ``-p x:=``, a bad remap) or the parameters are invalid.
    """
    try:
        init_ros(args)  # installs the SIGINT and SIGTERM handlers
    except BadRosArguments as err:
        print(f"{prog}: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    node = None
    code = 0
    try:
        node = make_node()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ScenarioError, InvalidParameterValueException, InvalidParameterTypeException) as err:
        print(f"{prog}: error: {user_message(err)}", file=sys.stderr)
        code = EXIT_USAGE
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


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
