"""Opening a pymavlink connection as our ground station (MAVLink 2, common dialect, optionally signed)."""
from __future__ import annotations

import os
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from .signing import SIGNING_KEY_BYTES, reject_unsigned
from .urls import check_url

#: Our MAVLink identity: a ground station (sysid 255, MAV_COMP_ID_MISSIONPLANNER).
GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = mavlink.MAV_COMP_ID_MISSIONPLANNER


def open_link(url: str, source_system: int = GCS_SYSTEM_ID, source_component: int = GCS_COMPONENT_ID,
              signing_key: bytes | None = None) -> Any:
    """A pymavlink connection speaking MAVLink 2 (common dialect) on ``url`` (see :func:`check_url`).

    :param signing_key: 32-byte MAVLink 2 signing key: sign everything we send and accept only
        messages signed with it. None: unsigned (messages signed by the vehicle are still read).
    :raises OSError: the link cannot be opened (e.g. TCP connection refused).
    :raises ValueError: a malformed ``url`` or key.
    """
    url = check_url(url)
    if signing_key is not None and (not isinstance(signing_key, bytes) or len(signing_key) != SIGNING_KEY_BYTES):
        raise ValueError(f"signing_key must be {SIGNING_KEY_BYTES} bytes (see signing_key()), "
                         f"got {type(signing_key).__name__} of length {len(signing_key)}")
    # pymavlink picks the wire protocol from the environment when the dialect is loaded.
    os.environ.setdefault("MAVLINK20", "1")
    conn = mavutil.mavlink_connection(url, source_system=source_system, source_component=source_component,
                                      dialect="common", autoreconnect=False, retries=0, reconnect_delay=0.1)
    if signing_key is not None:
        conn.setup_signing(signing_key, sign_outgoing=True, allow_unsigned_callback=reject_unsigned)
    return conn
