"""MAVLink connection strings: pymavlink's ``udpout:HOST:PORT`` (and the other forms) and MAVSDK's
``udp://HOST:PORT``, checked and normalised to what pymavlink opens (:func:`check_url`)."""
from __future__ import annotations

URL_PREFIXES = ("udpin:", "udpout:", "udp:", "udpbcast:", "tcp:", "tcpin:")
#: MAVSDK-style URL schemes and the pymavlink connection they mean (MAVSDK's ``udp://`` listens).
MAVSDK_SCHEMES = {"udp": "udpin", "udpin": "udpin", "udpout": "udpout", "tcp": "tcp", "tcpin": "tcpin"}


def check_url(url: str) -> str:
    """The pymavlink connection string of ``url``, else ValueError naming it.

    Accepted: pymavlink's ``udpout:HOST:PORT``, ``udpin:``, ``udp:``, ``udpbcast:``, ``tcp:``,
    ``tcpin:``, and MAVSDK's ``udp://HOST:PORT`` (listen: ``udpin``; an empty host is 0.0.0.0),
    ``udpin://``, ``udpout://``, ``tcp://``, ``tcpin://``.
    """
    if not isinstance(url, str):
        raise ValueError(f"MAVLink URL must be a string, got {url!r}")
    given = url
    if "://" in url:
        scheme, rest = url.split("://", 1)
        if scheme not in MAVSDK_SCHEMES:
            raise ValueError(f"MAVLink URL scheme {scheme}:// is not supported (use udp://, udpin://, udpout://, "
                             f"tcp:// or tcpin://, or pymavlink's udpout:HOST:PORT), got {given!r}")
        host = rest.rsplit(":", 1)[0] if ":" in rest else rest
        if not host and MAVSDK_SCHEMES[scheme] == "udpin":
            rest = "0.0.0.0" + rest
        url = f"{MAVSDK_SCHEMES[scheme]}:{rest}"
    if not url.startswith(URL_PREFIXES) or url.count(":") != 2:
        raise ValueError(f"MAVLink URL must look like udpout:HOST:PORT, udpin:HOST:PORT, tcp:HOST:PORT, "
                         f"tcpin:HOST:PORT or MAVSDK's udp://HOST:PORT, got {given!r}")
    host, port = url.split(":")[1:]
    if not host or "/" in host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"MAVLink URL needs a host and a port in 1..65535, got {given!r}")
    return url
