"""Picking a ROS domain id that no other process on this machine uses (for demos, benchmarks, tests)."""
from __future__ import annotations

import os
import socket

#: Domain ids handed out by :func:`free_domain_id`.
DOMAIN_IDS = range(1, 101)


def domain_in_use(domain: int, participants: int = 4) -> bool:
    """True if a DDS participant of some process already holds domain ``domain`` on this machine.

    Detected by the RTPS unicast discovery ports (7400 + 250 d + 10 + 2 p, RTPS 9.6.1.1) of the
    first ``participants`` participant ids: a live participant has its port bound.
    """
    for participant in range(participants):
        probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            probe.bind(("0.0.0.0", 7410 + 250 * domain + 2 * participant))
        except OSError:
            return True
        finally:
            probe.close()
    return False


def free_domain_id(first: int | None = None) -> int:
    """The first domain id in 1..100, from ``first`` (default: derived from the pid) on, not in use."""
    start = (os.getpid() if first is None else first - 1) % len(DOMAIN_IDS)
    for k in range(len(DOMAIN_IDS)):
        domain = DOMAIN_IDS[(start + k) % len(DOMAIN_IDS)]
        if not domain_in_use(domain):
            return domain
    raise RuntimeError(f"every ROS domain id {DOMAIN_IDS.start}..{DOMAIN_IDS.stop - 1} is in use")
