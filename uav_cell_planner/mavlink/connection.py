"""Opening a pymavlink connection as our ground station (MAVLink 2, common dialect, optionally signed)."""
from __future__ import annotations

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
    conn = mavutil.mavlink_connection(url, source_system=source_system, source_component=source_component,
                                      autoreconnect=False, retries=0, reconnect_delay=0.1)
    _speak_mavlink2(conn, source_system, source_component)
    if signing_key is not None:
        conn.setup_signing(signing_key, sign_outgoing=True, allow_unsigned_callback=reject_unsigned)
    return conn


def _speak_mavlink2(conn: Any, source_system: int, source_component: int) -> None:
    """Give ``conn`` the MAVLink 2 common dialect itself, for this connection only.

    pymavlink picks the wire protocol of the dialect it loads from ``os.environ["MAVLINK20"]``, for the
    whole process; instead the connection gets its own v2.0 ``MAVLink`` object, and its
    ``WIRE_PROTOCOL_VERSION`` says 2.0 (so that pymavlink's auto-switch on a v2 frame, which sets that
    variable, never runs). The environment is untouched.
    """
    conn.mav = mavlink.MAVLink(conn, srcSystem=source_system, srcComponent=source_component)
    conn.mav.robust_parsing = conn.robust_parsing
    conn.WIRE_PROTOCOL_VERSION = mavlink.WIRE_PROTOCOL_VERSION
