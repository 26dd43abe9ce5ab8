"""The ``map`` frame (local ENU tangent plane, REP 103) <-> WGS-84 geodetic coordinates.

The map frame is anchored at a geodetic origin: its (0, 0, 0) is the point at latitude
``lat_deg``, longitude ``lon_deg`` and ellipsoidal height ``alt_m``; x points east, y north,
z up along the ellipsoid normal there. The conversion is pymap3d's exact ECEF-based one
(WGS-84 ellipsoid), not a flat-earth approximation, so it is good to far below a centimetre
over tens of kilometres (see ``test/test_mavlink_geodesy.py``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymap3d


@dataclass(frozen=True)
class GeoOrigin:
    """Geodetic anchor of the map frame.

    :param lat_deg: latitude of the map origin, degrees north, in [-90, 90].
    :param lon_deg: longitude of the map origin, degrees east, in [-180, 180].
    :param alt_m: WGS-84 ellipsoidal height of the map origin (the ground there), m.
    """

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    def __post_init__(self) -> None:
        for name, value, bound in (("origin_lat", self.lat_deg, 90.0), ("origin_lon", self.lon_deg, 180.0)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and -bound <= value <= bound):
                raise ValueError(f"{name} must be a finite angle in [-{bound:g}, {bound:g}] degrees, got {value!r}")
        if not (isinstance(self.alt_m, (int, float)) and math.isfinite(self.alt_m)):
            raise ValueError(f"origin_alt must be a finite height in m, got {self.alt_m!r}")


#: Default origin: ArduPilot SITL's default home (CMAC, Canberra), so a SITL vehicle starts at map (0, 0).
DEFAULT_ORIGIN = GeoOrigin(lat_deg=-35.363262, lon_deg=149.165237, alt_m=584.0)


def map_to_geodetic(xy_m: np.ndarray, origin: GeoOrigin, up_m: float | np.ndarray = 0.0
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Map-frame points to geodetic coordinates.

    :param xy_m: (P, 2) east, north, m, map frame.
    :param origin: the map frame's geodetic anchor.
    :param up_m: height above the tangent plane, m (scalar or (P,)).
    :returns: ``(lat_deg, lon_deg, alt_m)``, each (P,); alt is WGS-84 ellipsoidal height.
    """
    xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
    up = np.broadcast_to(np.asarray(up_m, dtype=np.float64), (xy.shape[0],))
    lat, lon, alt = pymap3d.enu2geodetic(xy[:, 0], xy[:, 1], up, origin.lat_deg, origin.lon_deg, origin.alt_m)
    return np.asarray(lat, dtype=np.float64), np.asarray(lon, dtype=np.float64), np.asarray(alt, dtype=np.float64)


def geodetic_to_map(lat_deg: np.ndarray, lon_deg: np.ndarray, alt_m: float | np.ndarray, origin: GeoOrigin
                    ) -> np.ndarray:
    """Geodetic coordinates to map-frame points.

    :param lat_deg: (P,) latitude, degrees.
    :param lon_deg: (P,) longitude, degrees.
    :param alt_m: WGS-84 ellipsoidal height, m (scalar or (P,)).
    :returns: (P, 3) east, north, up, m, map frame.
    """
    lat = np.atleast_1d(np.asarray(lat_deg, dtype=np.float64))
    lon = np.atleast_1d(np.asarray(lon_deg, dtype=np.float64))
    alt = np.broadcast_to(np.asarray(alt_m, dtype=np.float64), lat.shape)
    e, n, u = pymap3d.geodetic2enu(lat, lon, alt, origin.lat_deg, origin.lon_deg, origin.alt_m)
    return np.column_stack([np.asarray(e), np.asarray(n), np.asarray(u)]).astype(np.float64)


def geodetic_to_map_xy(lat_deg: np.ndarray, lon_deg: np.ndarray, origin: GeoOrigin,
                       up_m: float | np.ndarray = 0.0) -> np.ndarray:
    """Inverse of the horizontal part of :func:`map_to_geodetic`: the (P, 2) map points, m, whose
    point ``up_m`` above the tangent plane has latitude/longitude ``lat_deg``/``lon_deg``.

    (A waypoint carries only latitude, longitude and a height above home; the ellipsoidal height
    of that map point is found by a few fixed-point steps, each ~1e-4 relative closer.)
    """
    lat = np.atleast_1d(np.asarray(lat_deg, dtype=np.float64))
    lon = np.atleast_1d(np.asarray(lon_deg, dtype=np.float64))
    up = np.broadcast_to(np.asarray(up_m, dtype=np.float64), lat.shape)
    h = origin.alt_m + up
    for _ in range(4):
        e, n, u = pymap3d.geodetic2enu(lat, lon, h, origin.lat_deg, origin.lon_deg, origin.alt_m)
        h = h + (up - np.asarray(u))
    return np.column_stack([np.asarray(e), np.asarray(n)]).astype(np.float64)


def degrees_to_e7(deg: np.ndarray) -> np.ndarray:
    """Degrees to the int32 ``degrees * 1e7`` of MISSION_ITEM_INT (rounded to nearest)."""
    return np.rint(np.asarray(deg, dtype=np.float64) * 1e7).astype(np.int64)


def e7_to_degrees(e7: np.ndarray) -> np.ndarray:
    """The int32 ``degrees * 1e7`` of MISSION_ITEM_INT to degrees."""
    return np.asarray(e7, dtype=np.float64) / 1e7
