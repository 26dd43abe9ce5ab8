"""``main()`` of every node of the package: init, spin, clean shutdown (ros2/examples minimal_publisher style)."""
from __future__ import annotations

import sys
from typing import Callable

import rclpy
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from ..core import ScenarioError

#: Exit code of a user error (bad parameter, unreadable scenario), as argparse uses it.
EXIT_USAGE = 2


def run_node(make_node: Callable[[], Node], prog: str, args: list[str] | None = None) -> int:
    """Create the node, spin it until SIGINT or SIGTERM, destroy it; returns the exit code.

    0 after SIGINT/SIGTERM (rclpy's handlers shut the context down and end ``spin``); 2 with one
    ``<prog>: error: ...`` line on stderr when the parameters are invalid.
    """
    rclpy.init(args=args)  # installs the SIGINT and SIGTERM handlers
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


def user_message(err: Exception) -> str:
    """One line for a parameter error: the validation reason without rclpy's wrapping."""
    text = str(err.args[0]) if err.args else str(err)
    if "Reason: " in text:  # InvalidParameterValueException: '... Reason: <reason>: <name>'
        text = text.split("Reason: ", 1)[1]
        text = text.rsplit(": ", 1)[0] if ": " in text else text
    return " ".join(text.split())
