"""Standard flight patterns as :class:`~fwctl.plan.path.BernsteinPath` objects, and
:func:`shape_path`, which makes one by name (:data:`SHAPES`).

Every shape is sampled from its analytic definition and planned with the minimum-snap QP of
:func:`~fwctl.plan.qp.plan_geometry` (degree 7, C³, periodic when closed). Circle and
helix use the analytic arc length between samples as segment durations (σ ≈ s) and the helix
also gets its analytic end derivatives; patterns built from lines and arcs (racetrack,
figure-eight, lawnmower) are smoothed by the QP, so their curvature ramps instead of jumping
and peaks about 5–10 % above 1/r where a straight meets an arc.

Frames and units: NED metres. ``center_ne_m`` is the (north, east) centre, ``down_m`` the NED
down coordinate of the pattern (−100 is 100 m above home), ``heading_rad`` turns the pattern
about the down axis (0: long axis / legs along north; positive towards east). "Clockwise" is as
seen from above (north → east → south → west).

Accuracy (measured, see tests/test_geometry.py): a circle with the default 24 segments has
curvature 1/r to ~1e-8 relative and radius error ~6e-9·r; with 16 segments ~1.4e-7.
"""

from __future__ import annotations

import math

import numpy as np

from fwctl.errors import ConfigError
from fwctl.plan.budget import check_segments
from fwctl.plan.choices import SHAPES  # the patterns shape_path knows by name (defined where --help reads them)
from fwctl.plan.path import BernsteinPath
from fwctl.plan.qp import plan_geometry


def _check_positive(**values) -> None:
    for name, v in values.items():
        if not (np.isfinite(v) and v > 0):
            raise ConfigError(f"{name} must be positive and finite, got {v!r}")


def _place(ne: np.ndarray, down, center_ne_m, heading_rad: float) -> np.ndarray:
    """Rotate local (along, across) points by heading and shift to the centre; NED (n, 3)."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    north = center_ne_m[0] + c * ne[:, 0] - s * ne[:, 1]
    east = center_ne_m[1] + s * ne[:, 0] + c * ne[:, 1]
    return np.column_stack([north, east, np.broadcast_to(down, north.shape)])


def _closed_from_samples(pts: np.ndarray) -> BernsteinPath:
    return plan_geometry(pts, closed=True)


def circle(radius_m: float, *, down_m: float = -100.0, center_ne_m=(0.0, 0.0), clockwise: bool = True,
           start_angle_rad: float = 0.0, segments: int = 24) -> BernsteinPath:
    """Level circle of radius ``radius_m`` (m) at ``down_m``; starts at bearing
    ``start_angle_rad`` from the centre (0 = north of it). Closed, periodic C³."""
    _check_positive(radius_m=radius_m)
    if segments < 6:
        raise ConfigError(f"a circle needs at least 6 segments, got {segments}")
    sign = 1.0 if clockwise else -1.0
    phi = start_angle_rad + sign * 2 * np.pi * np.arange(segments) / segments
    ne = radius_m * np.column_stack([np.cos(phi), np.sin(phi)])
    T = np.full(segments, 2 * np.pi * radius_m / segments)
    return plan_geometry(_place(ne, down_m, center_ne_m, 0.0), closed=True, segment_lengths=T)


def ellipse(a_m: float, b_m: float, *, down_m: float = -100.0, center_ne_m=(0.0, 0.0),
            heading_rad: float = 0.0, clockwise: bool = True, segments: int = 32) -> BernsteinPath:
    """Level ellipse with semi-axis ``a_m`` along the heading and ``b_m`` across (m). Closed."""
    _check_positive(a_m=a_m, b_m=b_m)
    sign = 1.0 if clockwise else -1.0
    # sample at equal arc-length steps of the analytic ellipse (dense quadrature)
    t = np.linspace(0.0, 2 * np.pi, 4097)
    speed = np.hypot(a_m * np.sin(t), b_m * np.cos(t))
    arc = np.concatenate(([0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))))
    ts = np.interp(np.arange(segments) / segments * arc[-1], arc, t)
    ne = np.column_stack([a_m * np.cos(ts), sign * b_m * np.sin(ts)])
    return _closed_from_samples(_place(ne, down_m, center_ne_m, heading_rad))


def _sample_chain(prims, spacing_m: float, what: str = "this pattern") -> np.ndarray:
    """Points every ~spacing along a chain of ('line', p0, p1) / ('arc', c, r, θ0, θ1)
    primitives in local (along, across) coordinates; each primitive's end point is left out
    (it is the next one's start). θ is measured from +along towards +across. ``what`` names the
    pattern and its size in the error when it is too large."""
    def arc_length(prim) -> float:
        if prim[0] == "line":
            return float(np.linalg.norm(np.asarray(prim[2], float) - np.asarray(prim[1], float)))
        return abs(prim[4] - prim[3]) * prim[2]

    check_segments(sum(arc_length(p) / spacing_m + 2 for p in prims), what)
    out = []
    for prim in prims:
        if prim[0] == "line":
            p0, p1 = np.asarray(prim[1], float), np.asarray(prim[2], float)
            n = max(1, int(math.ceil(np.linalg.norm(p1 - p0) / spacing_m)))
            out.extend(p0 + (p1 - p0) * i / n for i in range(n))
        else:
            c, r, th0, th1 = np.asarray(prim[1], float), prim[2], prim[3], prim[4]
            n = max(2, int(math.ceil(abs(th1 - th0) * r / spacing_m)))
            out.extend(c + r * np.array([math.cos(th), math.sin(th)])
                       for th in th0 + (th1 - th0) * np.arange(n) / n)
    return np.array(out)


def figure8(radius_m: float, *, center_distance_m: float | None = None, down_m: float = -100.0,
            center_ne_m=(0.0, 0.0), heading_rad: float = 0.0, spacing_m: float | None = None) -> BernsteinPath:
    """Figure-eight (closed): two lobes of radius ``radius_m`` (m) whose centres lie
    ``center_distance_m`` apart (default 4·radius) along the heading, joined by two straight
    legs crossing at the centre. The first lobe (ahead) is flown counter-clockwise, the second
    clockwise, as seen from above. Sampled every ``spacing_m`` (default r·π/8) and smoothed by
    the QP, so the curvature ramps between legs and lobes; the peak curvature slightly
    exceeds 1/r (see tests)."""
    _check_positive(radius_m=radius_m)
    r = float(radius_m)
    dist = 4.0 * r if center_distance_m is None else float(center_distance_m)
    if not (np.isfinite(dist) and dist > 2 * r):
        raise ConfigError(f"figure8 centre distance must exceed twice the radius, got {dist!r}")
    spacing = np.pi * r / 8 if spacing_m is None else float(spacing_m)
    _check_positive(spacing_m=spacing)
    d = 0.5 * dist
    beta = math.asin(r / d)
    leg = d * math.cos(beta)
    t1 = leg * np.array([math.cos(beta), math.sin(beta)])
    t2 = leg * np.array([math.cos(beta), -math.sin(beta)])
    prims = [
        ("line", (0.0, 0.0), t1),
        ("arc", (d, 0.0), r, np.pi / 2 + beta, -np.pi / 2 - beta),
        ("line", t2, (0.0, 0.0)),
        ("line", (0.0, 0.0), -t2),
        ("arc", (-d, 0.0), r, np.pi / 2 - beta, 3 * np.pi / 2 + beta),
        ("line", -t1, (0.0, 0.0)),
    ]
    ne = _sample_chain(prims, spacing, f"a figure eight of radius {r:g} m and centre distance {dist:g} m")
    return _closed_from_samples(_place(ne, down_m, center_ne_m, heading_rad))


def spiral(radius_m: float, turns: float, *, climb_per_turn_m: float | None = None,
           climb_rate_m_s: float | None = None, airspeed_m_s: float | None = None,
           down_m: float = -100.0, center_ne_m=(0.0, 0.0), clockwise: bool = True,
           start_angle_rad: float = 0.0, segments_per_turn: int = 24) -> BernsteinPath:
    """Climbing helix (open): ``turns`` turns of radius ``radius_m`` starting at ``down_m``.

    Give either ``climb_per_turn_m`` (m gained per turn; negative descends) or
    ``climb_rate_m_s`` with ``airspeed_m_s`` (speed along the path): then the climb per turn is
    h = 2πr (c/V)/√(1 − (c/V)²). Parameterised as (r cos φ, r sin φ, down − h φ/2π), so the
    curvature is r/(r² + a²) and |torsion| is a/(r² + a²), a = h/2π. End tangents and
    curvature vectors are imposed from the analytic helix.
    """
    _check_positive(radius_m=radius_m, turns=turns)
    if (climb_per_turn_m is None) == (climb_rate_m_s is None):
        raise ConfigError("give exactly one of climb_per_turn_m or climb_rate_m_s (with airspeed_m_s)")
    if climb_per_turn_m is None:
        if airspeed_m_s is None:
            raise ConfigError("climb_rate_m_s needs airspeed_m_s")
        _check_positive(airspeed_m_s=airspeed_m_s)
        ratio = climb_rate_m_s / airspeed_m_s
        if not abs(ratio) < 1:
            raise ConfigError("climb rate must be smaller than the airspeed")
        climb_per_turn_m = 2 * np.pi * radius_m * ratio / math.sqrt(1 - ratio * ratio)
    if not np.isfinite(climb_per_turn_m):
        raise ConfigError("climb per turn must be finite")
    n_seg = max(2, check_segments(math.ceil(turns * segments_per_turn) if turns < 1e12 else math.inf,
                                  f"a spiral of {turns:g} turns"))
    sign = 1.0 if clockwise else -1.0
    a = climb_per_turn_m / (2 * np.pi)
    rate = math.hypot(radius_m, a)  # ds/dφ
    phi = np.linspace(0.0, 2 * np.pi * turns, n_seg + 1)
    ang = start_angle_rad + sign * phi

    def at(phi_v: float, ang_v: float):
        p = np.array([center_ne_m[0] + radius_m * math.cos(ang_v), center_ne_m[1] + radius_m * math.sin(ang_v),
                      down_m - a * phi_v])
        d1 = np.array([-sign * radius_m * math.sin(ang_v), sign * radius_m * math.cos(ang_v), -a]) / rate
        d2 = np.array([-radius_m * math.cos(ang_v), -radius_m * math.sin(ang_v), 0.0]) / rate**2
        d3 = np.array([sign * radius_m * math.sin(ang_v), -sign * radius_m * math.cos(ang_v), 0.0]) / rate**3
        return p, np.stack([d1, d2, d3])

    pts = np.array([at(f, g)[0] for f, g in zip(phi, ang)])
    jd = np.full((n_seg + 1, 3, 3), np.nan)
    jd[0] = at(phi[0], ang[0])[1]
    jd[-1] = at(phi[-1], ang[-1])[1]
    T = np.full(n_seg, rate * (phi[1] - phi[0]))
    return plan_geometry(pts, closed=False, segment_lengths=T, joint_derivatives=jd)


def racetrack(length_m: float, radius_m: float, *, down_m: float = -100.0, center_ne_m=(0.0, 0.0),
              heading_rad: float = 0.0, clockwise: bool = True, spacing_m: float | None = None) -> BernsteinPath:
    """Racetrack (stadium): two straights of ``length_m`` joined by half circles of
    ``radius_m`` (m). Sampled every ``spacing_m`` (default r·π/8) and smoothed by the QP, so
    the curvature ramps up smoothly at the ends of the straights instead of jumping. Closed."""
    _check_positive(length_m=length_m, radius_m=radius_m)
    spacing = np.pi * radius_m / 8 if spacing_m is None else float(spacing_m)
    _check_positive(spacing_m=spacing)
    half, r = 0.5 * float(length_m), float(radius_m)
    # clockwise seen from above (along = north for heading 0, across = east)
    prims = [
        ("line", (-half, -r), (half, -r)),
        ("arc", (half, 0.0), r, -np.pi / 2, np.pi / 2),
        ("line", (half, r), (-half, r)),
        ("arc", (-half, 0.0), r, np.pi / 2, 3 * np.pi / 2),
    ]
    ne = _sample_chain(prims, spacing, f"a racetrack of length {float(length_m):g} m and radius {r:g} m")
    if not clockwise:
        ne[:, 1] = -ne[:, 1]
    return _closed_from_samples(_place(ne, down_m, center_ne_m, heading_rad))


def lawnmower(width_m: float, spacing_m: float, legs: int, turn_radius_m: float, *, down_m: float = -100.0,
              start_ne_m=(0.0, 0.0), heading_rad: float = 0.0, turn_right: bool = True,
              sample_spacing_m: float | None = None) -> BernsteinPath:
    """Survey pattern (open): ``legs`` parallel legs of length ``width_m`` (m) along the heading,
    ``spacing_m`` apart, the first starting at ``start_ne_m``; legs are joined by turns of
    radius ``turn_radius_m`` (quarter circle, straight of spacing − 2r, quarter circle), so
    spacing must be at least 2·turn radius. The first turn is to the right when
    ``turn_right``. Samples are smoothed by the QP."""
    _check_positive(width_m=width_m, spacing_m=spacing_m, turn_radius_m=turn_radius_m)
    if int(legs) != legs or legs < 1:
        raise ConfigError(f"legs must be a positive integer, got {legs!r}")
    r = float(turn_radius_m)
    if spacing_m < 2 * r - 1e-9:
        raise ConfigError(f"leg spacing {spacing_m} m is below twice the turn radius {r} m")
    ds = np.pi * r / 8 if sample_spacing_m is None else float(sample_spacing_m)
    _check_positive(sample_spacing_m=ds)
    side = 1.0 if turn_right else -1.0
    pts = []
    n_leg = max(1, int(math.ceil(width_m / ds)))
    n_q = max(2, int(math.ceil(0.5 * np.pi * r / ds)))
    gap = spacing_m - 2 * r
    n_gap = int(math.ceil(gap / ds)) if gap > 1e-9 else 0
    check_segments(legs * (width_m / ds + 1) + (legs - 1) * (2 * n_q + gap / ds + 1), f"a lawnmower of {legs} legs")
    for leg in range(int(legs)):
        y = side * leg * spacing_m
        forward = leg % 2 == 0
        x0, x1 = (0.0, width_m) if forward else (width_m, 0.0)
        for i in range(n_leg):
            pts.append((x0 + (x1 - x0) * i / n_leg, y))
        if leg == legs - 1:
            pts.append((x1, y))
            break
        dirx = 1.0 if forward else -1.0
        # first quarter circle: centre at (x1, y + side r)
        cx, cy = x1, y + side * r
        for i in range(n_q):
            th = np.pi / 2 * i / n_q
            pts.append((cx + dirx * r * math.sin(th), cy - side * r * math.cos(th)))
        for i in range(n_gap):
            pts.append((x1 + dirx * r, y + side * (r + gap * i / n_gap)))
        cy2 = y + side * (r + gap)
        for i in range(n_q):
            th = np.pi / 2 * i / n_q
            pts.append((x1 + dirx * r * math.cos(th), cy2 + side * r * math.sin(th)))
    ne = np.array(pts)
    return plan_geometry(_place(ne, down_m, start_ne_m, heading_rad), closed=False,
                         start_tangent=(math.cos(heading_rad), math.sin(heading_rad), 0.0))


def shape_path(shape: str, *, airspeed_m_s: float, radius_m: float = 150.0, length_m: float | None = None,
               width_m: float | None = None, turns: float = 3.0, climb_rate_m_s: float = 2.0, legs: int = 4,
               spacing_m: float | None = None, heading_deg: float = 0.0, altitude_m: float = 100.0,
               clockwise: bool = True) -> BernsteinPath:
    """The geometry of a named pattern (functions of :mod:`fwctl.plan.shapes`), at altitude
    ``altitude_m`` above home (down = −altitude), centred on home (lawnmower: starting there).

    circle (radius), ellipse (semi-axes length/2 along the heading, default 2.25·radius, and
    width/2 across, default 1.5·radius, so the tightest turn has the radius), figure8 (lobe radius; lobe centres ``length`` apart,
    default 4·radius), spiral (radius, turns, climb rate at the airspeed), racetrack (straights
    of ``length``, default 400 m, half circles of radius), lawnmower (legs of ``length``, default
    400 m, ``spacing`` apart, default 2·radius, ``legs`` legs, turn radius = radius).
    """
    down = -float(altitude_m)
    hd = math.radians(heading_deg)
    r = float(radius_m)
    if shape == "circle":
        return circle(r, down_m=down, clockwise=clockwise)
    if shape == "ellipse":
        # defaults: semi-axes 2.25 r and 1.5 r, whose tightest radius of curvature b²/a is r
        a = 0.5 * length_m if length_m is not None else 2.25 * r
        b = 0.5 * width_m if width_m is not None else 1.5 * r
        return ellipse(a, b, down_m=down, heading_rad=hd, clockwise=clockwise)
    if shape == "figure8":
        return figure8(r, center_distance_m=length_m, down_m=down, heading_rad=hd)
    if shape == "spiral":
        return spiral(r, turns, climb_rate_m_s=climb_rate_m_s, airspeed_m_s=airspeed_m_s, down_m=down,
                             clockwise=clockwise)
    if shape == "racetrack":
        return racetrack(400.0 if length_m is None else length_m, r, down_m=down, heading_rad=hd,
                                clockwise=clockwise)
    if shape == "lawnmower":
        return lawnmower(400.0 if length_m is None else length_m, 2.0 * r if spacing_m is None else spacing_m,
                                int(legs), r, down_m=down, heading_rad=hd, turn_right=clockwise)
    raise ConfigError(f"unknown shape {shape!r} (known: {', '.join(SHAPES)})")
