"""Fixtures shared by the test modules: pytest finds them here, a test only names them.

- ``ros_domain`` (module scope): the module's private ROS domain id (see :mod:`ros_helpers`),
  set in ``os.environ`` with localhost-only discovery for the module's duration;
- ``ros_context`` (module scope): an initialised rclpy Context in that domain, without signal
  handlers (pytest keeps SIGINT).

ROS is imported only when a test asks for one of them, so the pure tests never load rclpy.
"""
from __future__ import annotations

import os
from typing import Any, Iterator

import pytest


@pytest.fixture(scope="module")
def ros_domain() -> Iterator[int]:
    """The module's private ROS domain id, set in os.environ for the module's duration."""
    from ros_helpers import allocate_domain_id

    domain = allocate_domain_id()
    saved = {k: os.environ.get(k) for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOCALHOST_ONLY")}
    os.environ.pop("ROS_LOCALHOST_ONLY", None)
    os.environ.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    try:
        yield domain
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


@pytest.fixture(scope="module")
def ros_context(ros_domain: int) -> Iterator[Any]:
    """An initialised rclpy Context in the module's domain (no signal handlers: pytest keeps SIGINT)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    context = Context()
    rclpy.init(context=context, domain_id=ros_domain, signal_handler_options=SignalHandlerOptions.NO)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)
