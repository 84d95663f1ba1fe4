"""Geodetic (WGS-84 latitude, longitude, altitude) ↔ local NED (docs/conventions.md).

Local frame: NED (m) at a geodetic origin ``(lat_deg, lon_deg, altitude_m)`` (altitude AMSL).
Horizontal coordinates are the exact WGS-84 local tangent plane at the origin, evaluated at the
origin's height (so north/east depend on latitude/longitude only); down is the altitude
difference, down = −(altitude − origin altitude), so a point at constant altitude stays at
constant down (the Earth-curvature drop of the tangent plane is not applied). Horizontal error
against the true tangent-plane projection is below 1 mm over tens of km; a flat-earth
equirectangular formula would be off by ~0.7 m at 3 km.
"""

from __future__ import annotations

import math

import numpy as np

DEFAULT_HOME = (47.397742, 8.545594, 488.0)
"""The home (lat_deg, lon_deg, altitude_m AMSL) of a simulated flight when none is given: PX4
SITL's default home (``PX4_HOME_LAT``, ``PX4_HOME_LON``, ``PX4_HOME_ALT``, Zurich), so that fwctl's
flights and PX4's simulated ones land on the same map."""

WGS84_A = 6378137.0  # semi-major axis, m
WGS84_F = 1.0 / 298.257223563  # flattening
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)  # first eccentricity squared


def _ecef(lat_rad, lon_rad, h):
    """Earth-centred, Earth-fixed position (m) of geodetic points (rad, rad, m)."""
    s = np.sin(lat_rad)
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * s * s)
    return np.stack([(n + h) * np.cos(lat_rad) * np.cos(lon_rad), (n + h) * np.cos(lat_rad) * np.sin(lon_rad),
                     (n * (1.0 - WGS84_E2) + h) * s], axis=-1)


def _ne_tangent(lat_rad, lon_rad, origin) -> np.ndarray:
    """(north, east) m in the tangent plane at ``origin``, all points taken at the origin's height."""
    lat0, lon0, h0 = math.radians(origin[0]), math.radians(origin[1]), float(origin[2])
    d = _ecef(lat_rad, lon_rad, h0) - _ecef(np.array(lat0), np.array(lon0), h0)
    sl, cl, so, co = math.sin(lat0), math.cos(lat0), math.sin(lon0), math.cos(lon0)
    north = -sl * co * d[..., 0] - sl * so * d[..., 1] + cl * d[..., 2]
    east = -so * d[..., 0] + co * d[..., 1]
    return np.stack([north, east], axis=-1)


def radii_of_curvature(lat_rad: float) -> tuple[float, float]:
    """(meridian, prime-vertical) WGS-84 radii of curvature (m) at geodetic latitude ``lat_rad``
    (rad): a small northward step dn (m) is dn / r_meridian rad of latitude, a small eastward
    step de is de / (r_prime_vertical cos φ) rad of longitude."""
    s2 = math.sin(lat_rad) ** 2
    w = math.sqrt(1.0 - WGS84_E2 * s2)
    return WGS84_A * (1.0 - WGS84_E2) / w**3, WGS84_A / w


def geodetic_to_ned(lat_deg, lon_deg, altitude_m, origin) -> np.ndarray:
    """NED (m) of geodetic points (deg, deg, m AMSL) relative to ``origin`` (lat_deg, lon_deg,
    altitude_m); shape broadcast(inputs) + (3,). See the module docstring for the frame."""
    if np.ndim(lat_deg) == 0 and np.ndim(lon_deg) == 0 and np.ndim(altitude_m) == 0:
        return _geodetic_to_ned_one(float(lat_deg), float(lon_deg), float(altitude_m), origin)
    lat = np.radians(np.asarray(lat_deg, dtype=float))
    lon = np.radians(np.asarray(lon_deg, dtype=float))
    alt = np.asarray(altitude_m, dtype=float)
    lat, lon, alt = np.broadcast_arrays(lat, lon, alt)
    ne = _ne_tangent(lat, lon, origin)
    return np.concatenate([ne, -(alt - float(origin[2]))[..., None]], axis=-1)


def _geodetic_to_ned_one(lat_deg: float, lon_deg: float, altitude_m: float, origin) -> np.ndarray:
    """:func:`geodetic_to_ned` of one point in scalar arithmetic (the same formulas; what a
    simulator stepping one state at a time wants)."""
    lat0, lon0, h0 = math.radians(origin[0]), math.radians(origin[1]), float(origin[2])
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)

    def ecef(la, lo):
        s = math.sin(la)
        n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * s * s)
        return ((n + h0) * math.cos(la) * math.cos(lo), (n + h0) * math.cos(la) * math.sin(lo),
                (n * (1.0 - WGS84_E2) + h0) * s)

    p, o = ecef(lat, lon), ecef(lat0, lon0)
    d0, d1, d2 = p[0] - o[0], p[1] - o[1], p[2] - o[2]
    sl, cl, so, co = math.sin(lat0), math.cos(lat0), math.sin(lon0), math.cos(lon0)
    return np.array([-sl * co * d0 - sl * so * d1 + cl * d2, -so * d0 + co * d1, -(altitude_m - h0)])


def ned_to_geodetic(ned, origin) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`geodetic_to_ned`: (lat_deg, lon_deg, altitude_m AMSL) of NED points (m)."""
    p = np.asarray(ned, dtype=float)
    lat0 = math.radians(origin[0])
    rn, re = radii_of_curvature(lat0)
    h0 = float(origin[2])
    lat = lat0 + p[..., 0] / (rn + h0)
    lon = math.radians(origin[1]) + p[..., 1] / ((re + h0) * math.cos(lat0))
    for _ in range(6):  # Newton with the (near-diagonal) flat-earth Jacobian
        err = _ne_tangent(lat, lon, origin) - p[..., :2]
        lat = lat - err[..., 0] / (rn + h0)
        lon = lon - err[..., 1] / ((re + h0) * np.cos(lat))
    return np.degrees(lat), np.degrees(lon), h0 - p[..., 2]


MEAN_EARTH_RADIUS_M = 6371008.8  # IUGG mean radius (2a + b) / 3


def surface_distance_m(a, b) -> float:
    """Great-circle distance (m) between two geodetic points ``(lat_deg, lon_deg, ...)`` on a
    sphere of the mean Earth radius (within 0.5 % of the WGS-84 geodesic, at any distance; the
    tangent plane of :func:`geodetic_to_ned` is only meant for a local flight area)."""
    lat1, lon1, lat2, lon2 = (math.radians(float(v)) for v in (a[0], a[1], b[0], b[1]))
    h = math.sin((lat2 - lat1) / 2) ** 2 + math.cos(lat1) * math.cos(lat2) * math.sin((lon2 - lon1) / 2) ** 2
    return 2.0 * MEAN_EARTH_RADIUS_M * math.asin(min(1.0, math.sqrt(h)))
