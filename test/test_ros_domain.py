"""Free ROS domain ids: a domain whose RTPS discovery port is bound counts as in use."""
from __future__ import annotations

import socket

from uav_cell_planner.ros.domain import domain_in_use, free_domain_id


def test_a_bound_discovery_port_marks_its_domain_in_use():
    domain = free_domain_id()
    assert not domain_in_use(domain)
    holder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        holder.bind(("0.0.0.0", 7410 + 250 * domain + 2 * 1))  # participant 1 of that domain
        assert domain_in_use(domain)
        assert free_domain_id(domain) != domain
    finally:
        holder.close()
    assert not domain_in_use(domain)
