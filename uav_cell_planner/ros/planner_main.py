"""The composition root of ``planner``: the one place that builds the node's adapters.

:data:`ADAPTERS` are the implementations of the adapter interface (:mod:`.adapter`) that
``planner`` attaches, in order: the MCAP recorder first (so that it sees what the others publish
from their start), then the vehicle link. :func:`main` hands them to :class:`~.planner_node.PlannerNode`
and spins it (:func:`~.runner.run_node`). Nothing else imports an adapter: the interface, the node
and the adapters only know :mod:`.adapter`.
"""
from __future__ import annotations

import sys

from .adapter import AdapterFactory
from .adapters.recorder import NodeRecorder
from .adapters.vehicle import NodeVehicle
from .planner_node import PlannerNode
from .runner import run_node

#: The adapters of ``planner``, in order of construction (and activation).
ADAPTERS: tuple[AdapterFactory, ...] = (NodeRecorder, NodeVehicle)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``planner``: spin until SIGINT/SIGTERM (exit 0); bad parameters exit 2 with one line."""
    return run_node(lambda: PlannerNode(adapters=ADAPTERS), "planner", args)


if __name__ == "__main__":
    sys.exit(main())
