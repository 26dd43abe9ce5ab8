"""Adapters attached to the planner node at start-up (MAVLink upload, MCAP recording, ...).

An extension is named ``"package.module:attach"``; ``attach(node)`` receives the
:class:`~uav_cell_planner.ros.planner_node.PlannerNode` after its own set-up and may

- declare its own parameters and validate them in its own ``add_on_set_parameters_callback``
  (the planner's callback ignores names it does not own);
- append to ``node.plan_listeners`` (each new plan, after it is published),
  ``node.message_hooks`` (every message received on the layout topics, with its exact
  serialized bytes, and every message the node publishes) and
  ``node.diagnostic_providers`` (extra DiagnosticStatus entries on /diagnostics);
- return an object whose ``close()`` is called when the node is destroyed (or None).

Plugging an adapter in is one line in :data:`EXTENSIONS`.
"""
from __future__ import annotations

import importlib
from typing import Any, Sequence

#: Extensions attached to every ``planner`` node, in order.
EXTENSIONS: tuple[str, ...] = (
    "uav_cell_planner.log.node_recorder:attach",  # first: it sets node.mcap_log for the uploader
    "uav_cell_planner.mavlink.node_uploader:attach",
)


def load_extensions(node: Any, names: Sequence[str]) -> list[Any]:
    """Import and attach each of ``names`` to ``node``; returns the handles to close, in attach order.

    :raises ValueError: a name is not ``module:function``.
    """
    handles = []
    for name in names:
        module_name, _, function_name = name.partition(":")
        if not module_name or not function_name:
            raise ValueError(f"extension {name!r} must be 'package.module:function'")
        attach = getattr(importlib.import_module(module_name), function_name)
        handle = attach(node)
        if handle is not None:
            handles.append(handle)
    return handles


def close_extensions(handles: Sequence[Any]) -> None:
    """Close ``handles`` in reverse attach order (those without ``close`` are skipped)."""
    for handle in reversed(list(handles)):
        close = getattr(handle, "close", None)
        if callable(close):
            close()
