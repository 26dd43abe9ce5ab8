"""Map frame <-> WGS-84: published reference values, exact hand-derived cases, round trips."""
from __future__ import annotations

import math

import numpy as np
import pytest

from uav_cell_planner.mavlink.geodesy import (GeoOrigin, degrees_to_e7, e7_to_degrees, geodetic_to_map,
                                              geodetic_to_map_xy, map_to_geodetic)

WGS84_A = 6378137.0
WGS84_F = 1 / 298.257223563
WGS84_E2 = WGS84_F * (2 - WGS84_F)

# MATLAB Mapping Toolbox documentation, geodetic2enu / enu2geodetic example: the Matterhorn seen
# from Zermatt. Published to 0.1 m and 1e-4 degrees (rounded), so compared at that precision.
ZERMATT = GeoOrigin(46.017, 7.750, 1673.0)
MATTERHORN_GEO = (45.976, 7.658, 4531.0)
MATTERHORN_ENU = (-7134.8, -4556.3, 2852.4)


def test_matlab_geodetic2enu_example():
    enu = geodetic_to_map([MATTERHORN_GEO[0]], [MATTERHORN_GEO[1]], MATTERHORN_GEO[2], ZERMATT)[0]
    np.testing.assert_allclose(enu, MATTERHORN_ENU, atol=0.05 + 1e-9)


def test_matlab_enu2geodetic_example():
    lat, lon, alt = map_to_geodetic(np.array([MATTERHORN_ENU[:2]]), ZERMATT, up_m=MATTERHORN_ENU[2])
    # 0.05 m of published rounding is ~5e-7 degrees; the published inputs themselves are 1e-3 degrees.
    assert abs(lat[0] - MATTERHORN_GEO[0]) < 1e-6 and abs(lon[0] - MATTERHORN_GEO[1]) < 1e-6
    assert abs(alt[0] - MATTERHORN_GEO[2]) < 0.1


def test_hand_derived_wgs84_on_the_equator():
    """Origin (0, 0, 0): ECEF of a point on the ellipsoid gives its ENU directly (e = y, n = z, u = x - a)."""
    origin = GeoOrigin(0.0, 0.0, 0.0)
    dlon = math.radians(0.25)           # ~27.8 km east along the equator
    east = geodetic_to_map([0.0], [0.25], 0.0, origin)[0]
    np.testing.assert_allclose(east, [WGS84_A * math.sin(dlon), 0.0, WGS84_A * (math.cos(dlon) - 1)], atol=1e-6)
    phi = math.radians(0.2)             # ~22 km north along the meridian
    n_phi = WGS84_A / math.sqrt(1 - WGS84_E2 * math.sin(phi) ** 2)
    north = geodetic_to_map([0.2], [0.0], 0.0, origin)[0]
    expected = [0.0, n_phi * (1 - WGS84_E2) * math.sin(phi), n_phi * math.cos(phi) - WGS84_A]
    np.testing.assert_allclose(north, expected, atol=1e-6)


@pytest.mark.parametrize("origin", [GeoOrigin(-35.363262, 149.165237, 584.0), GeoOrigin(47.3977, 8.5456, 488.0),
                                    GeoOrigin(69.69, -20.0, 0.0)])
def test_round_trip_is_sub_centimetre_over_tens_of_km(origin):
    rng = np.random.default_rng(3)
    xy = rng.uniform(-40_000, 40_000, size=(500, 2))
    lat, lon, alt = map_to_geodetic(xy, origin, up_m=120.0)
    back = geodetic_to_map(lat, lon, alt, origin)
    assert np.abs(back[:, :2] - xy).max() < 1e-3   # far below 1 cm
    assert np.abs(back[:, 2] - 120.0).max() < 1e-3
    # The tangent plane is not a flat-earth shortcut: 40 km out it is ~125 m above the ellipsoid.
    assert alt.max() > origin.alt_m + 120.0 + 100.0
    # A waypoint keeps only lat/lon (+ height above home): the horizontal inverse recovers the map point.
    np.testing.assert_allclose(geodetic_to_map_xy(lat, lon, origin, up_m=120.0), xy, atol=1e-3)


def test_e7_quantisation_is_about_a_centimetre():
    origin = GeoOrigin(47.0, 8.0, 400.0)
    xy = np.random.default_rng(0).uniform(-1000, 1000, size=(200, 2))
    lat, lon, alt = map_to_geodetic(xy, origin)
    back = geodetic_to_map(e7_to_degrees(degrees_to_e7(lat)), e7_to_degrees(degrees_to_e7(lon)), alt, origin)
    err = np.hypot(*(back[:, :2] - xy).T)
    assert err.max() < 0.011 and err.max() > 0.001
    assert degrees_to_e7([-35.3632621]).tolist() == [-353632621]


@pytest.mark.parametrize("kwargs, word", [(dict(lat_deg=91.0, lon_deg=0.0), "origin_lat"),
                                          (dict(lat_deg=0.0, lon_deg=float("nan")), "origin_lon"),
                                          (dict(lat_deg=0.0, lon_deg=0.0, alt_m=float("inf")), "origin_alt")])
def test_bad_origin_is_named(kwargs, word):
    with pytest.raises(ValueError, match=word):
        GeoOrigin(**kwargs)
