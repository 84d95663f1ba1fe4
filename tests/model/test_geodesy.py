"""Geodetic ↔ local NED (fwctl.model.geodesy), the one conversion used by waypoint files, log
readers and the plan-to-log origin offset."""

import math

import numpy as np
import pytest

from fwctl.io.log_flight import origin_offset_ned
from fwctl.io.log_types import TransformContext, apply_transform
from fwctl.model.geodesy import WGS84_A, WGS84_E2, geodetic_to_ned, ned_to_geodetic, radii_of_curvature

ORIGIN = (47.397742, 8.545594, 488.0)


def test_geodetic_small_offsets_match_wgs84_radii():
    lat0 = math.radians(ORIGIN[0])
    w = math.sqrt(1 - WGS84_E2 * math.sin(lat0) ** 2)
    assert radii_of_curvature(lat0) == pytest.approx((WGS84_A * (1 - WGS84_E2) / w**3, WGS84_A / w), rel=1e-15)
    r_merid, r_prime = (r + ORIGIN[2] for r in radii_of_curvature(lat0))
    d = 1e-3  # degrees: ~111 m north, ~75 m east; second-order terms are below 1 mm
    ned = geodetic_to_ned(ORIGIN[0] + d, ORIGIN[1], ORIGIN[2] + 10.0, ORIGIN)
    np.testing.assert_allclose(ned, [math.radians(d) * r_merid, 0.0, -10.0], atol=2e-3)
    ned = geodetic_to_ned(ORIGIN[0], ORIGIN[1] + d, ORIGIN[2], ORIGIN)
    assert ned[1] == pytest.approx(math.radians(d) * r_prime * math.cos(lat0), abs=2e-3)
    # a parallel curves towards the pole in the tangent plane: north = e²/(2 R_p) tan φ0
    assert ned[0] == pytest.approx(ned[1] ** 2 * math.tan(lat0) / (2 * r_prime), rel=1e-2)


def test_geodetic_roundtrip_over_kilometres():
    rng = np.random.default_rng(2)
    ned = rng.uniform(-5000.0, 5000.0, (50, 3)) * [1, 1, 0.05]
    lat, lon, alt = ned_to_geodetic(ned, ORIGIN)
    back = geodetic_to_ned(lat, lon, alt, ORIGIN)
    np.testing.assert_allclose(back, ned, atol=1e-6)
    lat, lon, alt = ned_to_geodetic(np.array([0.0, 3000.0, 0.0]), ORIGIN)
    assert alt == pytest.approx(ORIGIN[2])


def test_across_the_antimeridian():
    origin = (-16.5, 179.999, 10.0)
    ned = geodetic_to_ned(-16.5, -179.999, 10.0, origin)
    assert ned[1] == pytest.approx(math.radians(0.002) * 6378137.0 * math.cos(math.radians(16.5)), rel=5e-3)
    assert abs(ned[0]) < 0.01


def test_log_positions_and_plan_origin_use_the_same_conversion():
    rng = np.random.default_rng(6)
    lat = ORIGIN[0] + rng.uniform(-0.02, 0.02, 20)
    lon = ORIGIN[1] + rng.uniform(-0.02, 0.02, 20)
    alt = ORIGIN[2] + rng.uniform(0.0, 200.0, 20)
    ctx = TransformContext(warn=lambda msg: None, t_s=np.arange(20.0), origin=ORIGIN)
    raw = np.column_stack([lat * 1e7, lon * 1e7, alt * 1e3])  # MAVLink GLOBAL_POSITION_INT units
    np.testing.assert_allclose(apply_transform("global_int_to_ned", raw, ctx),
                               geodetic_to_ned(lat, lon, alt, ORIGIN), atol=1e-9)
    np.testing.assert_array_equal(origin_offset_ned((lat[0], lon[0], alt[0]), ORIGIN),
                                  geodetic_to_ned(lat[:1], lon[:1], alt[:1], ORIGIN)[0])


def test_surface_distance_matches_known_great_circles():
    from fwctl.model.geodesy import surface_distance_m
    # one degree of latitude along a meridian: 111.2 km on the mean sphere (WGS-84: 110.6-111.7 km)
    assert abs(surface_distance_m((0.0, 10.0), (1.0, 10.0)) - 111_195.0) < 5.0
    # antipodes: half the circumference
    assert abs(surface_distance_m((0.0, 0.0), (0.0, 180.0)) - math.pi * 6371008.8) < 1.0
    # Zurich - Canberra: 16 513 km on the geodesic; the sphere is within 0.5 %
    d = surface_distance_m((47.397743, 8.545594), (-35.28, 149.13))
    assert abs(d - 16_513e3) < 0.005 * 16_513e3
    # short distances agree with the local tangent plane
    from fwctl.model.geodesy import geodetic_to_ned
    ned = geodetic_to_ned(47.40, 8.55, 500.0, (47.397743, 8.545594, 500.0))
    assert abs(surface_distance_m((47.397743, 8.545594), (47.40, 8.55)) - math.hypot(ned[0], ned[1])) < 1.0
