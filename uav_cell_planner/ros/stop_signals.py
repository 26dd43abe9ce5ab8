"""SIGINT and SIGTERM as a request to stop, never an exception: the nodes' clean-shutdown rule.

Python turns SIGINT into a ``KeyboardInterrupt`` raised wherever the main thread happens to be
(inside an import, a callback, a ``finally`` that is closing the log) and SIGTERM kills the
process outright; either way a stop at the wrong moment ended in a traceback or a non-zero exit.
:func:`install` replaces both by a handler that only records the request. The console entry
points (:mod:`.entry_points`) install it before importing rclpy, so that a stop during the imports
is recorded too; :func:`~.runner.run_node` installs it again (idempotent) and then lets
``rclpy.init`` add rclpy's own handler, which shuts the context down (waking ``spin``) and chains
to this one. Standard library only: importing this module must stay cheap.
"""
from __future__ import annotations

import signal
import threading
from types import FrameType

#: The signals that stop a node.
STOP_SIGNALS: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM)

_requested: list[int] = []  # signal numbers received, in order


def _record(signum: int, frame: FrameType | None) -> None:
    _requested.append(signum)


def install() -> None:
    """Make SIGINT and SIGTERM only record a stop request (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in STOP_SIGNALS:
        if signal.getsignal(sig) is not _record:
            signal.signal(sig, _record)


def ignore() -> None:
    """Ignore SIGINT and SIGTERM from now on (main thread only): for the very end, once the node is
    stopped. Python's finalization resets the handlers it set to the default action (a second
    SIGTERM while the interpreter exits would kill it, exit -15), but leaves ignored signals ignored."""
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)


def requested() -> bool:
    """True once SIGINT or SIGTERM was received since :func:`install`."""
    return bool(_requested)


def received() -> list[str]:
    """Names of the stop signals received, in order (e.g. ``['SIGTERM']``)."""
    return [signal.Signals(s).name for s in _requested]
