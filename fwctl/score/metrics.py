"""Per-flight tracking metrics (docs/scoring.md; the paper's table "NMPC airspeed tracking and AoA
performance").

:func:`compute_metrics` turns a :class:`~fwctl.score.flight.Flight` into a dict of named
:class:`Metric` values. Metric names carry their unit (``_m_s``, ``_deg``, ``_m``, ``_s``,
``_ms``); a metric whose inputs are unknown (no reference, no path, no solver statistics, no
stall angle, unknown actuator limit) is absent from the result rather than NaN.

Time integrals and durations: actuator inputs are held between samples (zero-order hold, each
sample lasts until the next one); α is a continuous state, so the time near stall is measured on
the linear interpolation between samples (exact for a ramp). Intervals longer than
:data:`GAP_FACTOR` times the median sample interval are data gaps and count for nothing. Means
and RMS values are plain sample means over finite samples (uniform sampling in the sim).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fwctl.errors import ConfigError
from fwctl.model.layout import INPUT
from fwctl.model.rotation import quat_angle
from fwctl.score.flight import Flight

SATURATION_TOL = 1e-3
"""An input within this distance of a limit (its own unit: 1 for throttle, rad) is saturated."""

_CANDIDATE_BUDGET = 400_000
"""Rows x candidate segments handled at once by :meth:`PolylinePath.project` (memory bound)."""

DIRECT_SEARCH_PAIRS = 4_000_000
"""Up to this many query rows x path vertices, :meth:`PolylinePath.project` finds the nearest
vertices by direct comparison (NumPy) instead of a KD-tree: the same candidates, without importing
SciPy's spatial package (about as long as scoring a short flight)."""

_DIRECT_CHUNK = 250_000
"""Rows x vertices compared at once by the direct search (memory bound)."""

GAP_FACTOR = 10.0
"""A sample interval longer than this multiple of the median interval is a gap in the data."""


@dataclass(frozen=True)
class Metric:
    """One scored number: ``value`` in ``unit`` (``"-"`` for counts and ratios)."""

    value: float
    unit: str
    description: str


def _sat_name(input_name: str) -> str:
    return f"saturation_time_{input_name}_s"


METRIC_INFO: dict[str, tuple[str, str]] = {
    "duration_s": ("s", "scored duration"),
    "airspeed_error_mean_m_s": ("m/s", "mean |V_a - V_a,ref|"),
    "airspeed_error_max_m_s": ("m/s", "max |V_a - V_a,ref|"),
    "alpha_max_deg": ("deg", "maximum angle of attack"),
    "time_near_stall_s": ("s", "time with alpha within the stall margin of alpha_stall"),
    "beta_mean_abs_deg": ("deg", "mean |sideslip|"),
    "beta_max_abs_deg": ("deg", "max |sideslip|"),
    "position_rmse_m": ("m", "3D position RMSE to the reference point"),
    "position_rmse_horizontal_m": ("m", "horizontal (north-east) position RMSE"),
    "position_rmse_vertical_m": ("m", "vertical (down) position RMSE"),
    "position_error_max_m": ("m", "max 3D distance to the reference point"),
    "cross_track_rmse_m": ("m", "RMS distance to the nearest point of the reference path"),
    "cross_track_max_m": ("m", "max distance to the nearest point of the reference path"),
    "along_track_lag_m": ("m", "mean path distance from the aircraft's nearest path point to the "
                               "reference point (positive: aircraft behind)"),
    "attitude_error_mean_deg": ("deg", "mean geodesic angle between attitude and reference"),
    "attitude_error_max_deg": ("deg", "max geodesic angle between attitude and reference"),
    **{_sat_name(n): ("s", f"time with {n} within {SATURATION_TOL:g} of a limit") for n in INPUT.element_names},
    "throttle_integral_s": ("s", "integral of delta_t over time"),
    "solver_time_median_ms": ("ms", "median NMPC solve wall time"),
    "solver_time_p99_ms": ("ms", "99th percentile NMPC solve wall time"),
    "sqp_iterations_mean": ("-", "mean SQP iterations per solve"),
    "solver_fallbacks": ("-", "number of solves that fell back (failed)"),
}
"""Every metric :func:`compute_metrics` can produce: name -> (unit, description), in table order."""

METRIC_ORDER: tuple[str, ...] = tuple(METRIC_INFO)


def _metric(name: str, value: float) -> Metric:
    unit, description = METRIC_INFO[name]
    return Metric(float(value), unit, description)


# --- time helpers -------------------------------------------------------------------------------

def _interval_weights(t: np.ndarray) -> np.ndarray:
    """Length (s) of each interval [t_i, t_{i+1}] (n-1,), gaps set to zero."""
    dt = np.diff(t)
    if dt.size == 0:
        return dt
    positive = dt[dt > 0]
    if positive.size:
        dt = np.where(dt > GAP_FACTOR * np.median(positive), 0.0, dt)
    return dt


def hold_time(t: np.ndarray, condition: np.ndarray) -> float:
    """Time (s) during which a held (zero-order hold) boolean condition is true."""
    dt = _interval_weights(t)
    return float(np.sum(dt[np.asarray(condition[:-1], bool)]))


def hold_integral(t: np.ndarray, values: np.ndarray) -> float:
    """Zero-order-hold integral of ``values`` over ``t`` (NaN samples contribute nothing)."""
    dt = _interval_weights(t)
    v = np.asarray(values, float)[:-1]
    ok = np.isfinite(v)
    return float(np.sum(v[ok] * dt[ok]))


def time_above(t: np.ndarray, x: np.ndarray, threshold: float) -> float:
    """Time (s) with the linear interpolation of ``x`` at or above ``threshold``.

    Intervals with a non-finite endpoint count for nothing.
    """
    dt = _interval_weights(t)
    a, b = np.asarray(x, float)[:-1], np.asarray(x, float)[1:]
    ok = np.isfinite(a) & np.isfinite(b)
    a, b, dt = a[ok], b[ok], dt[ok]
    both = (a >= threshold) & (b >= threshold)
    frac = np.zeros_like(dt)
    frac[both] = 1.0
    down = (a >= threshold) & (b < threshold)
    frac[down] = (a[down] - threshold) / (a[down] - b[down])
    up = (a < threshold) & (b >= threshold)
    frac[up] = (b[up] - threshold) / (b[up] - a[up])
    return float(np.sum(frac * dt))


# --- geometry -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class PathProjection:
    """Nearest points on a polyline: ``distance`` (n,) m and arc length ``s`` (n,) m. NaN rows
    where the query point is not finite."""

    distance: np.ndarray
    s: np.ndarray


class PolylinePath:
    """A reference path as a polyline of NED points (m, 3) with arc length ``s`` (m,).

    Projection is exact (nearest point over all segments) and vectorised: the k nearest vertices
    (found by direct comparison for small queries, :data:`DIRECT_SEARCH_PAIRS`, else by a KD-tree)
    are proposed, their adjacent segments are projected, and rows for which a nearer segment
    could still exist (the k-th vertex is closer than the best distance plus half the longest
    segment) are re-queried with a larger k.
    """

    def __init__(self, points: np.ndarray, s: np.ndarray | None = None):
        pts = np.asarray(points, float)
        finite = np.all(np.isfinite(pts), axis=1)
        pts = pts[finite]
        if pts.shape[0] < 2:
            raise ConfigError("a reference path needs at least 2 finite points")
        self.points = pts
        self.s = (np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
                  if s is None else np.asarray(s, float)[finite])
        self._a = pts[:-1]
        self._d = np.diff(pts, axis=0)
        self._len2 = np.einsum("ij,ij->i", self._d, self._d)
        self._half_max = 0.5 * float(np.sqrt(self._len2.max()))
        self._tree = None  # a KD-tree on the vertices, built when a query is too large to compare directly
        gap = float(np.linalg.norm(pts[-1] - pts[0]))
        self.length = float(self.s[-1] - self.s[0])
        self.closed = gap <= max(2.0 * self._half_max, 1e-9) and self.length > 4.0 * gap
        if self.closed:
            self.length += gap

    def project(self, query: np.ndarray, *, s_hint: np.ndarray | None = None, k: int = 8) -> PathProjection:
        """Nearest path point of each row of ``query`` (n, 3) NED, m.

        With ``s_hint`` (n,) (the reference's arc length), where the path passes (almost) as
        near a second time elsewhere, the branch whose arc length is closer to the hint wins
        (see :meth:`_pick_branch`): this picks the right lap of a repeated circle.
        """
        q_all = np.asarray(query, float)
        n = q_all.shape[0]
        dist_out = np.full(n, np.nan)
        s_out = np.full(n, np.nan)
        rows = np.flatnonzero(np.all(np.isfinite(q_all), axis=1))
        m = self.points.shape[0]
        kk = min(k, m)
        hint_all = None if s_hint is None else np.asarray(s_hint, float)
        direct = rows.size * m <= DIRECT_SEARCH_PAIRS
        while rows.size:
            pending = []
            chunk = max(1, _CANDIDATE_BUDGET // (2 * kk))  # bounds the (rows, 2k, 3) temporaries
            for start in range(0, rows.size, chunk):
                part = rows[start:start + chunk]
                dist, s_best, ok = self._project_rows(q_all[part], kk, m,
                                                      None if hint_all is None else hint_all[part], direct)
                dist_out[part[ok]] = dist[ok]
                s_out[part[ok]] = s_best[ok]
                pending.append(part[~ok])
            rows = np.concatenate(pending)
            kk = min(2 * kk, m)
        return PathProjection(dist_out, s_out)

    def _nearest_vertices(self, q: np.ndarray, k: int, direct: bool) -> tuple[np.ndarray, np.ndarray]:
        """(distances, indices), each (len(q), k), of the ``k`` nearest vertices of each row of
        ``q``, nearest first: compared directly, or queried from the KD-tree."""
        if not direct:
            if self._tree is None:
                from scipy.spatial import cKDTree  # only for large queries: small ones need no SciPy

                self._tree = cKDTree(self.points)
            return self._tree.query(q, k=k)
        m = self.points.shape[0]
        dist = np.empty((len(q), k))
        index = np.empty((len(q), k), dtype=np.intp)
        step = max(1, _DIRECT_CHUNK // m)
        axes = [np.ascontiguousarray(self.points[:, c]) for c in range(3)]
        for start in range(0, len(q), step):
            part = q[start:start + step]
            # squared distances, one coordinate at a time (the same sum, in the same order, as
            # summing the (rows, vertices, 3) squares over their last axis, at a third of the time)
            d2 = np.subtract.outer(part[:, 0], axes[0])
            d2 *= d2
            for c in (1, 2):
                dc = np.subtract.outer(part[:, c], axes[c])
                dc *= dc
                d2 += dc
            idx = np.argpartition(d2, k - 1, axis=1)[:, :k] if k < m else np.broadcast_to(np.arange(m), d2.shape)
            dk = np.take_along_axis(d2, idx, axis=1)
            order = np.argsort(dk, axis=1, kind="stable")
            dist[start:start + step] = np.sqrt(np.take_along_axis(dk, order, axis=1))
            index[start:start + step] = np.take_along_axis(idx, order, axis=1)
        return dist, index

    def _project_rows(self, q: np.ndarray, kk: int, m: int, hint: np.ndarray | None, direct: bool = False):
        """One round of candidate projection for rows ``q`` with ``kk`` nearest vertices;
        ``ok`` marks rows whose answer is proven exact (no farther vertex can beat it)."""
        dv, iv = self._nearest_vertices(q, kk, direct)
        dv = dv.reshape(len(q), -1)
        iv = iv.reshape(len(q), -1)
        cand = np.clip(np.concatenate([iv - 1, iv], axis=1), 0, m - 2)
        a, d, l2 = self._a[cand], self._d[cand], self._len2[cand]
        with np.errstate(invalid="ignore", divide="ignore"):
            u = np.einsum("ijk,ijk->ij", q[:, None, :] - a, d) / l2
        u = np.clip(np.nan_to_num(u, nan=0.0), 0.0, 1.0)
        proj = a + u[..., None] * d
        dist = np.linalg.norm(q[:, None, :] - proj, axis=2)
        s_cand = self.s[cand] + u * (self.s[cand + 1] - self.s[cand])
        r = np.arange(len(q))
        best = np.argmin(dist, axis=1)
        if hint is not None:
            best = self._pick_branch(dist, s_cand, best, dist[r, best], hint)
        d_best = dist[r, best]
        ok = (kk >= m) | (dv[:, -1] > d_best + 2.0 * self._half_max)
        return d_best, s_cand[r, best], ok

    def _pick_branch(self, dist, s_cand, best, d_best, hint):
        """Choose between path branches that pass (almost) equally near a point.

        A branch is a set of candidates within ``branch_gap`` of each other in arc length;
        another branch is eligible when its distance is within the tolerance of the nearest one,
        and wins when its arc length is closer to ``hint``. Within the chosen branch the nearest
        candidate is kept, so the projection stays exact.
        """
        r = np.arange(dist.shape[0])
        s_best = s_cand[r, best]
        l_max = 2.0 * self._half_max
        tol = (l_max + 0.5 * d_best)[:, None]
        branch_gap = np.maximum(10.0 * l_max, 4.0 * (d_best + l_max))[:, None]
        other = (np.abs(self.wrap(s_cand - s_best[:, None])) > branch_gap) & \
                (dist <= d_best[:, None] + tol)
        gap_hint = np.where(other, np.abs(self.wrap(s_cand - hint[:, None])), np.inf)
        alt = np.argmin(gap_hint, axis=1)
        use_alt = np.isfinite(hint) & np.isfinite(gap_hint[r, alt]) & \
            (gap_hint[r, alt] < np.abs(self.wrap(s_best - hint)))
        s_alt = s_cand[r, alt]
        in_alt = np.abs(self.wrap(s_cand - s_alt[:, None])) <= branch_gap
        best_alt = np.argmin(np.where(in_alt, dist, np.inf), axis=1)
        return np.where(use_alt, best_alt, best)

    def wrap(self, ds: np.ndarray) -> np.ndarray:
        """Arc-length difference wrapped to (-L/2, L/2] on a closed path; unchanged otherwise."""
        if not self.closed:
            return ds
        return ds - self.length * np.round(ds / self.length)


# --- metrics ------------------------------------------------------------------------------------

def _finite(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, float)
    return x[np.isfinite(x)]


def compute_metrics(
    flight: Flight,
    *,
    t_from: float | None = None,
    t_to: float | None = None,
    skip_s: float = 0.0,
    stall_margin_deg: float = 3.0,
) -> dict[str, Metric]:
    """Score one flight over the window [max(t_from, t_0) + skip_s, t_to] (s, flight time base).

    ``skip_s`` drops the initial transient after the window start. ``stall_margin_deg``: α is
    "near stall" when α ≥ α_stall − margin. Returns metric name -> :class:`Metric` in
    :data:`METRIC_ORDER`; metrics whose data are unknown are left out. Raises ConfigError when
    the window holds fewer than two samples.
    """
    sel = flight.window_mask(t_from, t_to, skip_s)
    t = flight.t_s[sel]
    values: dict[str, float] = {"duration_s": t[-1] - t[0]}
    values.update(_air_data_metrics(flight, sel, t, stall_margin_deg))
    values.update(_position_metrics(flight, sel))
    values.update(_path_metrics(flight, sel))
    values.update(_attitude_metrics(flight, sel))
    values.update(_input_metrics(flight, sel, t))
    if flight.solver_t_s is not None and flight.solve_time_s is not None:
        values.update(_solver_metrics(flight, flight.solver_mask(t_from, t_to, skip_s)))
    return {k: _metric(k, values[k]) for k in METRIC_ORDER if k in values}


def _air_data_metrics(flight: Flight, sel: np.ndarray, t: np.ndarray,
                      stall_margin_deg: float) -> dict[str, float]:
    """Airspeed error against the reference (m/s), maximum α and time near stall, |β| (deg)."""
    out: dict[str, float] = {}
    if flight.ref_airspeed_m_s is not None:
        err = _finite(np.abs(flight.airspeed_m_s[sel] - flight.ref_airspeed_m_s[sel]))
        if err.size:
            out["airspeed_error_mean_m_s"] = err.mean()
            out["airspeed_error_max_m_s"] = err.max()
    alpha = flight.alpha_rad[sel]
    if np.isfinite(alpha).any():
        out["alpha_max_deg"] = np.degrees(np.nanmax(alpha))
        if flight.alpha_stall_rad is not None and np.isfinite(flight.alpha_stall_rad):
            threshold = flight.alpha_stall_rad - np.radians(stall_margin_deg)
            out["time_near_stall_s"] = time_above(t, alpha, threshold)
    beta = _finite(np.abs(flight.beta_rad[sel]))
    if beta.size:
        out["beta_mean_abs_deg"] = np.degrees(beta.mean())
        out["beta_max_abs_deg"] = np.degrees(beta.max())
    return out


def _position_metrics(flight: Flight, sel: np.ndarray) -> dict[str, float]:
    """RMS and maximum distance (m) to the reference point: 3D, horizontal, vertical."""
    if flight.ref_position_ned is None:
        return {}
    e = flight.position_ned[sel] - flight.ref_position_ned[sel]
    ok = np.all(np.isfinite(e), axis=1)
    if not ok.any():
        return {}
    e = e[ok]
    h2 = e[:, 0] ** 2 + e[:, 1] ** 2
    v2 = e[:, 2] ** 2
    return {"position_rmse_m": np.sqrt(np.mean(h2 + v2)),
            "position_rmse_horizontal_m": np.sqrt(np.mean(h2)),
            "position_rmse_vertical_m": np.sqrt(np.mean(v2)),
            "position_error_max_m": np.sqrt(np.max(h2 + v2))}


def _path_metrics(flight: Flight, sel: np.ndarray) -> dict[str, float]:
    """Cross-track error to the reference path (m) and the along-track lag behind the reference
    point (m), projecting onto the lap the reference's arc length points to."""
    if flight.path_points is None:
        return {}
    out: dict[str, float] = {}
    path = PolylinePath(flight.path_points, flight.path_s)
    s_ref = None
    if flight.ref_s_m is not None:
        s_ref = flight.ref_s_m[sel]
    elif flight.ref_position_ned is not None:
        s_ref = path.project(flight.ref_position_ned[sel]).s
    proj = path.project(flight.position_ned[sel], s_hint=s_ref, k=16)
    ct = _finite(proj.distance)
    if ct.size:
        out["cross_track_rmse_m"] = np.sqrt(np.mean(ct ** 2))
        out["cross_track_max_m"] = ct.max()
    if s_ref is not None:
        lag = _finite(path.wrap(s_ref - proj.s))
        if lag.size:
            out["along_track_lag_m"] = lag.mean()
    return out


def _attitude_metrics(flight: Flight, sel: np.ndarray) -> dict[str, float]:
    """Mean and maximum geodesic angle (deg) between attitude and reference attitude."""
    if flight.ref_q_wxyz is None:
        return {}
    ang = _finite(quat_angle(flight.q_wxyz[sel], flight.ref_q_wxyz[sel]))
    if not ang.size:
        return {}
    return {"attitude_error_mean_deg": np.degrees(ang.mean()),
            "attitude_error_max_deg": np.degrees(ang.max())}


def _input_metrics(flight: Flight, sel: np.ndarray, t: np.ndarray) -> dict[str, float]:
    """Time (s) each input spends within :data:`SATURATION_TOL` of a known limit, and the
    throttle's time integral (s)."""
    out: dict[str, float] = {}
    inputs = flight.inputs[sel]
    for i, name in enumerate(INPUT.element_names):
        u = inputs[:, i]
        lo, hi = flight.input_lower[i], flight.input_upper[i]
        if not np.isfinite(u).any() or not (np.isfinite(lo) or np.isfinite(hi)):
            continue
        with np.errstate(invalid="ignore"):
            sat = np.zeros(u.shape, bool)
            if np.isfinite(lo):
                sat |= u <= lo + SATURATION_TOL
            if np.isfinite(hi):
                sat |= u >= hi - SATURATION_TOL
        out[_sat_name(name)] = hold_time(t, sat)
    if np.isfinite(inputs[:, 0]).any():
        out["throttle_integral_s"] = hold_integral(t, inputs[:, 0])
    return out


def _solver_metrics(flight: Flight, ssel: np.ndarray) -> dict[str, float]:
    """Median and 99th percentile solve time (ms), mean SQP iterations, number of fallbacks,
    over the solves ``ssel`` (on ``solver_t_s``)."""
    out: dict[str, float] = {}
    st = _finite(flight.solve_time_s[ssel])
    if st.size:
        out["solver_time_median_ms"] = 1e3 * np.median(st)
        out["solver_time_p99_ms"] = 1e3 * np.percentile(st, 99)
    if flight.sqp_iterations is not None:
        it = _finite(flight.sqp_iterations[ssel])
        if it.size:
            out["sqp_iterations_mean"] = it.mean()
    if flight.fallback is not None:
        fb = _finite(flight.fallback[ssel])
        out["solver_fallbacks"] = np.count_nonzero(fb)
    return out


def score_row(flight: Flight, **window: float | None) -> tuple[str, dict[str, str], dict[str, Metric]]:
    """``(name, labels, metrics)`` of one flight, the row type of :mod:`fwctl.score.table`;
    keyword arguments go to :func:`compute_metrics` (t_from, t_to, skip_s, stall_margin_deg)."""
    return flight.name, dict(flight.labels), compute_metrics(flight, **window)
