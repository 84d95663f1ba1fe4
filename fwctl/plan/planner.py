"""High-level planning: shape or waypoints → geometry → inversion → feasibility → :class:`Plan`.

Frames and units: NED metres, seconds, radians (degrees only in human-facing text). Wind is
the velocity of the air mass in NED ("towards", as PX4 reports it).

The reference moves along the arc length s of a :class:`~fwctl.plan.geometry.BernsteinPath`.
How fast it moves is the *sampling* (DESIGN §8):

* ``"time"`` — the planned ground speed V (= the planned airspeed, still air); with a wind w
  the airspeed vector is v − w. The plan's nominal reference uses this, with the plan's
  nominal wind (default zero).
* ``"wind-triangle"`` — the airspeed stays at V: the ground speed along the unit tangent t is
  V_g = w·t + sqrt(V² − |w|² + (w·t)²), and the full reference is re-inverted with that wind
  (what a controller re-samples at every step; a tailwind raises V_g and the bank a turn needs).
* ``"wind-aware"`` — the seed paper: V_s = V + w·t along t, the rest of the reference (attitude,
  rates, inputs) keeps its no-wind value.

Time derivatives of the flat output p(s(t)) follow from the path's s-derivatives (up to snap)
and the sampling speed V(s) with its s-derivatives (Faà di Bruno). Along a dense sample the angle
rates (α̇, β̇, Δμ̇, α̈, ...) that enter ω and ω̇ are obtained by differentiating the solution
along s and iterating to a fixed point (three Newton passes); for isolated nodes
(:func:`reference_at`) the local ±h stencil of :class:`~fwctl.plan.flatness.FlatInversion` is used.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.sparse
import scipy.sparse.linalg

from fwctl.aircraft import Aircraft, aircraft_from_dict
from fwctl.errors import ArtifactError, ConfigError, InfeasibleError, SolverError
from fwctl.io import foxglove, topics
from fwctl.io.mcap import ArtifactWriter, read_artifact, write_rows
from fwctl.plan import shapes
from fwctl.plan.feasibility import FeasibilityReport, WindCase, check_feasibility, total_excess
from fwctl.plan.flatness import N_ANGLES, RATE_STEP_S, FlatInversion, ReferenceSample, shift_jet
from fwctl.plan.geometry import BernsteinPath, TimeLaw, plan_geometry

SHAPES = ("circle", "ellipse", "figure8", "spiral", "racetrack", "lawnmower")
SAMPLINGS = ("time", "wind-triangle", "wind-aware")
PLAN_GEOMETRY_SCHEMA = "fwctl.PlanGeometry"
PLAN_FEASIBILITY_SCHEMA = "fwctl.Feasibility"
_PLAN_FORMAT = "fwctl.plan"
_PLAN_FORMAT_VERSION = 1
DEFAULT_SPACING_M = 2.0  # dense reference spacing along s
_PATH_POSES_MAX = 2000


# =================================================================================================
# Shapes
# =================================================================================================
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
        return shapes.circle(r, down_m=down, clockwise=clockwise)
    if shape == "ellipse":
        # defaults: semi-axes 2.25 r and 1.5 r, whose tightest radius of curvature b²/a is r
        a = 0.5 * length_m if length_m is not None else 2.25 * r
        b = 0.5 * width_m if width_m is not None else 1.5 * r
        return shapes.ellipse(a, b, down_m=down, heading_rad=hd, clockwise=clockwise)
    if shape == "figure8":
        return shapes.figure8(r, center_distance_m=length_m, down_m=down, heading_rad=hd)
    if shape == "spiral":
        return shapes.spiral(r, turns, climb_rate_m_s=climb_rate_m_s, airspeed_m_s=airspeed_m_s, down_m=down,
                             clockwise=clockwise)
    if shape == "racetrack":
        return shapes.racetrack(400.0 if length_m is None else length_m, r, down_m=down, heading_rad=hd,
                                clockwise=clockwise)
    if shape == "lawnmower":
        return shapes.lawnmower(400.0 if length_m is None else length_m, 2.0 * r if spacing_m is None else spacing_m,
                                int(legs), r, down_m=down, heading_rad=hd, turn_right=clockwise)
    raise ConfigError(f"unknown shape {shape!r} (known: {', '.join(SHAPES)})")


# =================================================================================================
# Flat jets along the path
# =================================================================================================
def _speed_derivatives(d, wind, airspeed, sampling):
    """Sampling speed V(s) and dV/ds, d²V/ds², d³V/ds³ (m/s, 1/s, 1/(m s), 1/(m² s))."""
    n = d[0].shape[0]
    if sampling == "time":
        z = np.zeros(n)
        return np.full(n, airspeed), z, z, z
    w = np.asarray(wind, dtype=float).reshape(3)
    u, u1, u2, u3 = (d[k] @ w for k in (1, 2, 3, 4))
    if sampling == "wind-aware":
        return airspeed + u, u1, u2, u3
    c = airspeed**2 - float(w @ w)
    q2 = c + u * u
    if np.any(q2 <= 0):
        raise InfeasibleError(f"crosswind component reaches the airspeed {airspeed:g} m/s: no wind triangle")
    Q = np.sqrt(q2)
    V = u + Q
    if np.any(V <= 0):
        raise InfeasibleError(f"wind {np.linalg.norm(w):.1f} m/s leaves no positive ground speed at "
                              f"airspeed {airspeed:g} m/s")
    G1, G2, G3 = 1.0 + u / Q, c / Q**3, -3.0 * c * u / Q**5
    return V, G1 * u1, G2 * u1**2 + G1 * u2, G3 * u1**3 + 3 * G2 * u1 * u2 + G1 * u3


def path_jets(path: BernsteinPath, s, *, airspeed_m_s: float, wind=(0.0, 0.0, 0.0), sampling: str = "time",
              sigma_fn=None):
    """(p (n,3), jet (n,12) = v, a, jerk, snap NED, ṡ (n,), s̈ (n,), s⃛ (n,)) at arc lengths s
    (``sigma_fn``: see :meth:`BernsteinPath.eval_s`)."""
    if sampling not in SAMPLINGS:
        raise ConfigError(f"unknown sampling {sampling!r} (known: {', '.join(SAMPLINGS)})")
    s = np.atleast_1d(np.asarray(s, dtype=float))
    d = path.eval_s(s, 4, sigma_fn=sigma_fn)
    V, V1, V2, V3 = _speed_derivatives(d, wind, airspeed_m_s, sampling)
    s1 = V
    s2 = V * V1
    s3 = V * (V1**2 + V * V2)
    s4 = V * (V1**3 + 4 * V * V1 * V2 + V**2 * V3)
    p1, p2, p3, p4 = d[1], d[2], d[3], d[4]
    c = lambda x: x[:, None]  # noqa: E731
    v = p1 * c(s1)
    a = p2 * c(s1**2) + p1 * c(s2)
    j = p3 * c(s1**3) + p2 * c(3 * s1 * s2) + p1 * c(s3)
    q = p4 * c(s1**4) + p3 * c(6 * s1**2 * s2) + p2 * c(3 * s2**2 + 4 * s1 * s3) + p1 * c(s4)
    return d[0], np.concatenate([v, a, j, q], axis=1), s1, s2, s3


def _difference_matrices(n: int, ds: float, scheme: str):
    """Sparse first/second derivative operators (n x n) on a uniform grid of spacing ds.

    ``periodic``: central 3-point stencils around a closed path. ``central``: central stencils
    with zero end rows (an open path starts and ends in steady flight: zero angle rates there).
    ``backward``: zero rates at s = 0, then backward (BDF2-type) stencils, i.e. marching forward.
    """
    k = np.arange(n)
    if scheme == "periodic":
        rows = np.repeat(k, 3)
        cols = (rows + np.tile([-1, 0, 1], n)) % n
        d1 = np.tile([-0.5, 0.0, 0.5], n) / ds
        d2 = np.tile([1.0, -2.0, 1.0], n) / ds**2
        rows1 = rows2 = rows
        cols1 = cols2 = cols
    elif scheme == "central":
        inner = k[1:-1]
        rows1 = rows2 = np.repeat(inner, 3)
        cols1 = cols2 = rows1 + np.tile([-1, 0, 1], n - 2)
        d1 = np.tile([-0.5, 0.0, 0.5], n - 2) / ds
        d2 = np.tile([1.0, -2.0, 1.0], n - 2) / ds**2
    else:
        kk = k[3:]
        rows1 = np.r_[[1, 1, 2, 2, 2], np.repeat(kk, 3)]
        cols1 = np.r_[[0, 1, 0, 1, 2], (np.repeat(kk, 3) + np.tile([-2, -1, 0], n - 3))]
        d1 = np.r_[[-1.0, 1.0, 0.5, -2.0, 1.5], np.tile([0.5, -2.0, 1.5], n - 3)] / ds
        rows2 = np.r_[[1, 1, 2, 2, 2], np.repeat(kk, 4)]
        cols2 = np.r_[[0, 1, 0, 1, 2], (np.repeat(kk, 4) + np.tile([-3, -2, -1, 0], n - 3))]
        d2 = np.r_[[-1.0, 1.0, 1.0, -2.0, 1.0], np.tile([-1.0, 4.0, -5.0, 2.0], n - 3)] / ds**2
    D1 = scipy.sparse.csr_matrix((d1, (rows1, cols1)), shape=(n, n))
    D2 = scipy.sparse.csr_matrix((d2, (rows2, cols2)), shape=(n, n))
    return D1, D2


def invert_dense(inv: FlatInversion, path: BernsteinPath, s: np.ndarray, *, airspeed_m_s: float,
                 wind=(0.0, 0.0, 0.0), sampling: str = "time", periodic: bool = False,
                 guess: ReferenceSample | None = None, max_iterations: int = 10) -> tuple[ReferenceSample, np.ndarray]:
    """Invert on a uniform grid s (m) by collocation: the angle rates are finite differences of
    the angles along s (ẏ = y' ṡ, ÿ = y'' ṡ² + y' s̈; periodic for closed paths) and all nodes
    are solved together by Newton with the sparse global Jacobian. This treats the parts of the
    inversion that are dynamic rather than algebraic (e.g. sideslip on an aircraft without a
    rudder, whose yaw balance involves β̈) correctly, as a boundary-value problem along the path.
    Starts from node-wise Newton with zero rates (or ``guess``). Returns (sample, ground speed ṡ)."""
    p, jet, s1, s2, _ = path_jets(path, s, airspeed_m_s=airspeed_m_s, wind=wind, sampling=sampling)
    n = s.size
    if n < 3:
        raise ConfigError("a dense inversion needs at least 3 samples")
    ds = float(s[1] - s[0])
    if guess is not None and len(guess) == n:
        z = guess.z.copy()
    else:
        z = inv.solve_with_rates(p, jet, wind, np.zeros((n, 2 * N_ANGLES)), iterations=4).z
    # Angle rates = M y per angle (α, β, Δμ): M1 = diag(ṡ) D1, M2 = diag(ṡ²) D2 + diag(s̈) D1.
    # The inversion is a DAE: α has the (saddle-type) zero dynamics of the pitch axis and is
    # solved as a boundary-value problem (central differences, steady ends); without a rudder β
    # and Δμ follow the stable lateral zero dynamics and are marched forward from a steady
    # start. Closed paths are periodic for every angle.
    if periodic:
        schemes = ("periodic",) * N_ANGLES
    else:
        schemes = ("central",) * N_ANGLES if inv.has_rudder else ("central", "backward", "backward")
    mats = {}
    for sc in set(schemes):
        D1, D2 = _difference_matrices(n, ds, sc)
        M1 = scipy.sparse.diags(s1.astype(float)) @ D1
        M2 = scipy.sparse.diags((s1**2).astype(float)) @ D2 + scipy.sparse.diags(s2.astype(float)) @ D1
        mats[sc] = (M1.tocsr(), M2.tocsr())

    def rates_of(zz):
        y = zz[:, 0:N_ANGLES]
        r1 = np.column_stack([mats[schemes[c]][0] @ y[:, c] for c in range(N_ANGLES)])
        r2 = np.column_stack([mats[schemes[c]][1] @ y[:, c] for c in range(N_ANGLES)])
        return np.concatenate([r1, r2], axis=1)

    nz = z.shape[1]
    bi = np.arange(n)[:, None, None] * nz
    diag_rows = np.broadcast_to(bi + np.arange(nz)[None, :, None], (n, nz, nz)).ravel()
    diag_cols = np.broadcast_to(bi + np.arange(nz)[None, None, :], (n, nz, nz)).ravel()
    coupling = []
    for c in range(N_ANGLES):
        for M, off in ((mats[schemes[c]][0].tocoo(), 0), (mats[schemes[c]][1].tocoo(), N_ANGLES)):
            # entry (k, m, val) couples rows 7k+i to column 7m+c with value Jr[k, i, off+c] * val
            coupling.append(((M.row[:, None] * nz + np.arange(nz)[None, :]).ravel(), np.repeat(M.col * nz + c, nz),
                             M.row, M.data, off + c))
    all_rows = np.concatenate([diag_rows] + [cp[0] for cp in coupling])
    all_cols = np.concatenate([diag_cols] + [cp[1] for cp in coupling])
    ref, r, Jz, Jr = inv.residuals(p, jet, wind, z, rates_of(z))
    for _ in range(max_iterations):
        if np.all(ref.converged):
            break
        vals = [Jz.ravel()] + [(Jr[krow, :, col] * data[:, None]).ravel() for _, _, krow, data, col in coupling]
        J = scipy.sparse.csc_matrix((np.concatenate(vals), (all_rows, all_cols)), shape=(n * nz, n * nz))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", scipy.sparse.linalg.MatrixRankWarning)
            dz = scipy.sparse.linalg.spsolve(J, -r.ravel()).reshape(n, nz)
        if not np.all(np.isfinite(dz)):
            break
        # backtracking on the max-norm of the residual (full steps near the solution); the
        # accepted trial's evaluation is the next iteration's
        r0 = float(np.max(np.abs(r)))
        step = 1.0
        for _ in range(6):
            zt = z + step * dz
            trial = inv.residuals(p, jet, wind, zt, rates_of(zt))
            if np.all(np.isfinite(trial[1])) and float(np.max(np.abs(trial[1]))) < r0:
                break
            step *= 0.5
        z = zt
        ref, r, Jz, Jr = trial
    return ref, s1


# =================================================================================================
# The plan
# =================================================================================================
REFERENCE_TABLE_FIELDS = ("t_s",) + topics.REFERENCE_FIELDS


def reference_columns(s, p, v, quat, omega, airspeed, alpha, beta, bank, u, *, copy: bool = True) -> dict:
    """The ``topics.REFERENCE_FIELDS`` columns from arrays over n points: s (n,) m, p and v (n, 3)
    NED m and m/s, quat (n, 4) w-first, omega (n, 3) rad/s, airspeed, alpha, beta, bank (n,),
    u (n, 4) in the input layout. ``copy=False`` returns views (for per-step callers)."""
    cols = {
        "s_m": s, "north_m": p[:, 0], "east_m": p[:, 1], "down_m": p[:, 2],
        "vn_m_s": v[:, 0], "ve_m_s": v[:, 1], "vd_m_s": v[:, 2],
        "qw": quat[:, 0], "qx": quat[:, 1], "qy": quat[:, 2], "qz": quat[:, 3],
        "p_rad_s": omega[:, 0], "q_rad_s": omega[:, 1], "r_rad_s": omega[:, 2],
        "airspeed_m_s": airspeed, "alpha_rad": alpha, "beta_rad": beta, "bank_rad": bank,
        "delta_t": u[:, 0], "delta_e_rad": u[:, 1], "delta_a_rad": u[:, 2], "delta_r_rad": u[:, 3],
    }
    as_array = np.array if copy else np.asarray
    return {k: as_array(cols[k], dtype=float) for k in topics.REFERENCE_FIELDS}


def _reference_fields(s: np.ndarray, ref: ReferenceSample) -> dict[str, np.ndarray]:
    return reference_columns(s, ref.p, ref.v, ref.quat, ref.omega, ref.airspeed, ref.alpha, ref.beta, ref.bank,
                             ref.u)


@dataclass
class Plan:
    """A planned reference: geometry, aircraft, airspeed, time law, nominal wind, feasibility.

    ``path`` — the BernsteinPath (NED m, including injected jumps); ``airspeed_m_s`` — the
    planned airspeed = ground speed in still air; ``time_law`` — s(t) of the nominal reference
    (``"time"`` sampling: constant speed); ``wind_ned_m_s`` — the wind the nominal reference is
    inverted for; ``source`` — how the geometry was made (shape and parameters or waypoints).
    """

    path: BernsteinPath
    aircraft: Aircraft
    airspeed_m_s: float
    wind_ned_m_s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    feasibility: FeasibilityReport | None = None
    source: dict = field(default_factory=dict)
    spacing_m: float = DEFAULT_SPACING_M
    jit: bool = True
    _inversion: FlatInversion | None = field(default=None, repr=False)
    _dense: tuple | None = field(default=None, repr=False)
    _sigma_fn: object = field(default=None, repr=False)

    def __post_init__(self):
        self.airspeed_m_s = float(self.airspeed_m_s)
        if not (math.isfinite(self.airspeed_m_s) and self.airspeed_m_s > 0):
            raise ConfigError(f"airspeed must be positive, got {self.airspeed_m_s!r} m/s")
        self.wind_ned_m_s = np.asarray(self.wind_ned_m_s, dtype=float).reshape(3)
        self.time_law = TimeLaw(self.airspeed_m_s, period_m=None)

    @property
    def aircraft_name(self) -> str:
        return self.aircraft.name

    @property
    def length_m(self) -> float:
        return self.path.length_m

    @property
    def duration_s(self) -> float:
        """Flight time of one pass along the path (s) at the planned speed."""
        return self.length_m / self.airspeed_m_s

    @property
    def closed(self) -> bool:
        return self.path.closed

    @property
    def inversion(self) -> FlatInversion:
        if self._inversion is None:
            self._inversion = FlatInversion(self.aircraft, trim_airspeed_m_s=self.airspeed_m_s, jit=self.jit)
        return self._inversion

    def grid(self, ds_m: float | None = None) -> np.ndarray:
        """Uniform arc-length grid (m) of spacing ≤ ds_m; closed paths leave out s = L."""
        ds = self.spacing_m if ds_m is None else float(ds_m)
        if not ds > 0:
            raise ConfigError("sample spacing must be positive")
        L = self.length_m
        n = max(3, int(math.ceil(L / ds)))
        return np.linspace(0.0, L, n, endpoint=False) if self.closed else np.linspace(0.0, L, n + 1)

    @property
    def sigma_fn(self):
        """The path's fast σ(s) (:meth:`BernsteinPath.sigma_interpolant`, built once): what the
        per-step horizon evaluations use instead of the exact arc-length inversion."""
        if self._sigma_fn is None:
            self._sigma_fn = self.path.sigma_interpolant()
        return self._sigma_fn

    def dense(self, ds_m: float | None = None) -> tuple[np.ndarray, ReferenceSample]:
        """(s, ReferenceSample) of the nominal reference on the uniform grid (cached)."""
        s = self.grid(ds_m)
        if self._dense is not None and self._dense[0].shape == s.shape and np.allclose(self._dense[0], s):
            return self._dense
        ref, _ = invert_dense(self.inversion, self.path, s, airspeed_m_s=self.airspeed_m_s,
                              wind=self.wind_ned_m_s, sampling="time", periodic=self.closed)
        self._dense = (s, ref)
        return self._dense

    def sample(self, ds_m: float | None = None, *, dt_s: float | None = None) -> dict[str, np.ndarray]:
        """Dense nominal reference table: every field of ``topics.REFERENCE_FIELDS`` plus ``t_s``
        (s), spaced ``ds_m`` in arc length (default :attr:`spacing_m`) or ``dt_s`` in time; also
        ``x`` (n, 18), ``u`` (n, 4), ``omega_dot_rad_s2`` (n, 3), ``a_m_s2`` (n, 3)."""
        if dt_s is not None:
            ds_m = float(dt_s) * self.airspeed_m_s
        s, ref = self.dense(ds_m)
        out = {"t_s": self.time_law.t_of_s(s)}
        out.update(_reference_fields(s, ref))
        out.update(x=ref.x, u=ref.u.copy(), omega_dot_rad_s2=ref.omega_dot.copy(), a_m_s2=ref.a.copy())
        return out

    def reference_at(self, s, wind=None, *, sampling: str = "wind-triangle",
                     guess: ReferenceSample | None = None) -> dict:
        """See :func:`reference_at`; ``wind`` defaults to the plan's nominal wind."""
        return reference_at(self, s, self.wind_ned_m_s if wind is None else wind, sampling=sampling, guess=guess)

    def summary(self) -> dict:
        """Length, duration, maxima and feasibility (JSON-safe)."""
        f = self.feasibility
        mx = f.maxima if f is not None else {}
        return {
            "aircraft": self.aircraft.name, "source": self.source, "length_m": self.length_m,
            "duration_s": self.duration_s, "airspeed_m_s": self.airspeed_m_s, "closed": self.closed,
            "wind_ned_m_s": self.wind_ned_m_s.tolist(),
            "wind_max_m_s": f.wind_max_m_s if f else 0.0,
            "max_bank_deg": mx.get("bank_max_deg"), "max_load_factor": mx.get("load_factor_max"),
            "max_alpha_deg": mx.get("alpha_max_deg"), "max_throttle": mx.get("throttle_max"),
            "feasible": bool(f.feasible) if f else None,
            "violations": [v.describe() for v in f.violations] if f else [],
            "replans": f.replans if f else 0,
        }


def reference_at(plan: Plan, s, wind=(0.0, 0.0, 0.0), *, sampling: str = "wind-triangle",
                 guess: ReferenceSample | None = None) -> dict:
    """Reference at arc lengths ``s`` (m, any order, e.g. an NMPC horizon) for a constant wind
    (NED m/s): REFERENCE_FIELDS columns plus ``x`` (n,18), ``u`` (n,4), ``omega_dot_rad_s2``,
    ``ground_speed_m_s`` and ``sample`` (a ReferenceSample to pass back as ``guess`` next step,
    which makes the call a single warm Newton pass). Sampling: see the module docstring."""
    s = np.atleast_1d(np.asarray(s, dtype=float))
    w = np.asarray(wind, dtype=float).reshape(3)
    V = plan.airspeed_m_s
    inv = plan.inversion
    sig = plan.sigma_fn
    if sampling == "wind-aware":
        ref = _invert_nodes(inv, plan.path, s, V, np.zeros(3), "time", guess, sig)
        _, jet, gs, _, _ = path_jets(plan.path, s, airspeed_m_s=V, wind=w, sampling="wind-aware", sigma_fn=sig)
        v = jet[:, 0:3]
        ref = dataclasses.replace(ref, v=v, airspeed=np.linalg.norm(v - w, axis=1))
    else:
        ref = _invert_nodes(inv, plan.path, s, V, w, sampling, guess, sig)
        gs = np.linalg.norm(ref.v, axis=1)
    out: dict = _reference_fields(s, ref)
    out.update(x=ref.x, u=ref.u.copy(), omega_dot_rad_s2=ref.omega_dot.copy(),
               ground_speed_m_s=np.asarray(gs, dtype=float), converged=ref.converged, sample=ref)
    return out


def _invert_nodes(inv: FlatInversion, path: BernsteinPath, s: np.ndarray, V: float, wind, sampling: str,
                  guess: ReferenceSample | None, sigma_fn=None) -> ReferenceSample:
    """Isolated nodes (an NMPC horizon): the flat jets at t ∓ h of the ±h rate stencil come from
    a Taylor shift of each node's jet (v, a, jerk, snap; crackle neglected, an O(h⁵) error with
    h = 0.1 s), which saves a second path evaluation per control step."""
    p, jet, s1, s2, s3 = path_jets(path, s, airspeed_m_s=V, wind=wind, sampling=sampling, sigma_fn=sigma_fn)
    n = s.size
    sides = [shift_jet(jet, -RATE_STEP_S), shift_jet(jet, RATE_STEP_S)]
    args = (p, jet[:, 0:3], jet[:, 3:6], jet[:, 6:9], jet[:, 9:12], wind)
    if guess is not None and len(guess) == n:
        out = inv.invert(*args, guess, side_jets=(sides[0], sides[1]))
        if np.all(out.converged):
            return out
        # the warm single step did not converge (e.g. after a jump of s): solve cold
    return inv.invert_converged(*args, side_jets=(sides[0], sides[1]), raise_on_failure=False)


# =================================================================================================
# make_plan
# =================================================================================================
def _wind_cases(plan: Plan, s: np.ndarray, nominal: ReferenceSample, wind_max: float, directions: int):
    curv = plan.path.curvature(s)
    cases = [WindCase(plan.wind_ned_m_s, nominal, np.linalg.norm(nominal.v, axis=1), curv)]
    if wind_max > 0:
        if wind_max >= plan.airspeed_m_s:
            raise InfeasibleError(f"--wind-max {wind_max:g} m/s is not below the airspeed {plan.airspeed_m_s:g} m/s")
        for k in range(directions):
            ang = 2 * math.pi * k / directions
            w = wind_max * np.array([math.cos(ang), math.sin(ang), 0.0])
            ref, gs = invert_dense(plan.inversion, plan.path, s, airspeed_m_s=plan.airspeed_m_s, wind=w,
                                   sampling="wind-triangle", periodic=plan.closed, guess=nominal)
            cases.append(WindCase(w, ref, gs, curv))
    return cases


def _assess(plan: Plan, wind_max: float, directions: int, replans: int) -> FeasibilityReport:
    s, nominal = plan.dense()
    cases = _wind_cases(plan, s, nominal, wind_max, directions)
    return check_feasibility(plan.aircraft, s, nominal.p, cases, jumps=plan.path.jumps, wind_max_m_s=wind_max,
                             replans=replans, spacing_m=plan.spacing_m)


def _curvature_ratio(path: BernsteinPath, aircraft: Aircraft, ground_speed: float) -> float:
    """max κ V_g² / (g tan φ_max) along the path (geometry only; > 1 needs more than the bank limit)."""
    s = np.linspace(0.0, path.length_m, max(50, int(path.length_m / 2.0)))
    g = aircraft.environment.gravity_m_s2
    return float(np.max(path.curvature(s)) * ground_speed**2
                 / (g * math.tan(math.radians(min(aircraft.envelope.bank_max_deg, 89.0)))))


def _replan(plan: Plan, report: FeasibilityReport, wp, closed, aircraft, V, wind_max, directions, max_replans,
            plan_kw) -> tuple[Plan, FeasibilityReport]:
    """Re-plan a waypoint path where it violates a limit, keeping every waypoint exact.

    Candidates: the parametric lengths of the failing segments and their neighbours stretched
    by 1.5, 2 or 3, and the minimum-jerk instead of minimum-snap cost; the candidate with the
    smallest peak curvature ratio (a cheap geometric screen) is fully re-assessed and kept if
    it is less infeasible. Stops when feasible, when nothing improves, or after max_replans."""
    best_plan, best_report = plan, report
    T = np.array(plan.path.durations, dtype=float)
    k_min = 4
    vg = V + wind_max
    replans = 0
    for it in range(1, max_replans + 1):
        joints = best_plan.path.joint_s
        bad = np.zeros(T.size, bool)
        for v in best_report.violations:
            for s_v in (v.s_start_m, v.s_m, v.s_end_m):
                bad[int(np.clip(np.searchsorted(joints, s_v, side="right") - 1, 0, T.size - 1))] = True
        grow = bad | np.roll(bad, 1) | np.roll(bad, -1) if closed else bad | np.r_[bad[1:], False] | np.r_[False, bad[:-1]]
        cands = [(np.where(grow, T * f, T), k_min) for f in (1.5, 2.0, 3.0)]
        cands += [(np.where(bad, T * f, T), k_min) for f in (1.5, 2.0)]
        if k_min > 3:
            cands.append((T, 3))
        scored = []
        for Tc, kc in cands:
            try:
                geom = plan_geometry(wp, closed=closed, segment_lengths=Tc, min_derivative=kc)
            except (SolverError, ConfigError):
                continue
            scored.append((_curvature_ratio(geom, aircraft, vg), Tc, kc, geom))
        if not scored:
            break
        ratio, Tc, kc, geom = min(scored, key=lambda c: c[0])
        if ratio >= _curvature_ratio(best_plan.path, aircraft, vg) - 1e-9:
            break
        cand = Plan(geom, aircraft, V, **plan_kw)
        rep = _assess(cand, wind_max, directions, it)
        replans = it
        if total_excess(rep) >= total_excess(best_report) and best_report.feasible is False and rep.feasible is False:
            T, k_min = Tc, kc  # keep exploring from the smoother geometry
            continue
        best_plan, best_report, T, k_min = cand, rep, Tc, kc
        if best_report.feasible:
            break
    best_plan.source = {**best_plan.source, "min_derivative": k_min}
    return best_plan, dataclasses.replace(best_report, replans=replans)


def make_plan(aircraft: Aircraft, *, shape: str | None = None, waypoints=None, path: BernsteinPath | None = None,
              airspeed_m_s: float | None = None, closed: bool = False, shape_options: dict | None = None,
              altitude_m: float = 100.0, wind_max_m_s: float = 0.0, wind_ned_m_s=(0.0, 0.0, 0.0),
              jumps=(), replan: bool = True, max_replans: int = 4, spacing_m: float = DEFAULT_SPACING_M,
              wind_directions: int = 12, jit: bool = True) -> Plan:
    """Plan a reference for ``aircraft`` from exactly one of ``shape`` (see :func:`shape_path`,
    parameters in ``shape_options``), ``waypoints`` ((n, 3) NED m, passed exactly; ``closed``
    makes a loop) or a ready ``path``.

    ``airspeed_m_s`` defaults to the aircraft's cruise airspeed. Feasibility is checked for the
    nominal wind and, with ``wind_max_m_s`` > 0, for that wind speed from ``wind_directions``
    horizontal directions (wind-triangle sampling: airspeed held, ground speed changed). A
    waypoint plan that violates a limit is re-planned (the parametric lengths of the segments
    where it fails are stretched, which widens the turns there; the waypoints are still passed)
    up to ``max_replans`` times, keeping the least infeasible geometry. ``jumps`` = [(s_m,
    (dn, de, dd)), ...] injects position discontinuities (m) after planning. The returned plan
    carries its :class:`~fwctl.plan.feasibility.FeasibilityReport`; nothing is raised for an
    infeasible plan (callers decide, e.g. ``fwctl plan --strict``). ``jit`` compiles the
    inversion to C (see :class:`~fwctl.plan.flatness.FlatInversion`).
    """
    given = [x is not None for x in (shape, waypoints, path)]
    if sum(given) != 1:
        raise ConfigError("give exactly one of a shape, waypoints or a path")
    V = airspeed_m_s if airspeed_m_s is not None else aircraft.envelope.cruise_airspeed_m_s
    if not (V and math.isfinite(V) and V > 0):
        raise ConfigError(f"airspeed must be positive, got {V!r} m/s")
    if not (math.isfinite(wind_max_m_s) and wind_max_m_s >= 0):
        raise ConfigError(f"wind max must be >= 0 m/s, got {wind_max_m_s!r}")
    opts = dict(shape_options or {})
    wp = None
    if shape is not None:
        geom = shape_path(shape, airspeed_m_s=V, altitude_m=altitude_m, **opts)
        source = {"kind": "shape", "shape": shape, "altitude_m": float(altitude_m),
                  **{k: (v if isinstance(v, bool) else float(v) if isinstance(v, (int, float)) else str(v))
                     for k, v in opts.items()}}
    elif waypoints is not None:
        wp = np.asarray(waypoints, dtype=float)
        geom = plan_geometry(wp, closed=closed)
        source = {"kind": "waypoints", "n_waypoints": int(wp.shape[0]), "closed": bool(closed)}
    else:
        geom = path
        source = {"kind": "path"}
    plan = Plan(geom, aircraft, V, wind_ned_m_s=wind_ned_m_s, source=source, spacing_m=spacing_m, jit=jit)
    report = _assess(plan, wind_max_m_s, wind_directions, 0)
    if wp is not None and replan and not report.feasible:
        plan, report = _replan(plan, report, wp, closed, aircraft, V, wind_max_m_s, wind_directions, max_replans,
                               dict(wind_ned_m_s=wind_ned_m_s, source=source, spacing_m=spacing_m, jit=jit))
    if jumps:
        jl = [(float(sj), np.asarray(off, dtype=float).reshape(3)) for sj, off in jumps]
        plan = Plan(plan.path.with_jumps(jl), aircraft, V, wind_ned_m_s=wind_ned_m_s,
                    source={**source, "jumps": len(jl)}, spacing_m=spacing_m, jit=jit)
        report = _assess(plan, wind_max_m_s, wind_directions, report.replans)
    plan.feasibility = report
    return plan


# =================================================================================================
# MCAP
# =================================================================================================
def _geometry_message(plan: Plan) -> dict:
    w = plan.wind_ned_m_s
    return {
        "format": _PLAN_FORMAT, "version": _PLAN_FORMAT_VERSION, "aircraft": plan.aircraft.name,
        "airspeed_m_s": plan.airspeed_m_s,
        "time_law": {"kind": "constant_speed", "speed_m_s": plan.airspeed_m_s, "s0_m": 0.0},
        "sampling": "time", "wind_n_m_s": float(w[0]), "wind_e_m_s": float(w[1]), "wind_d_m_s": float(w[2]),
        "spacing_m": plan.spacing_m, "length_m": plan.length_m, "duration_s": plan.duration_s,
        "source": {k: v for k, v in plan.source.items()},
        "path": plan.path.to_dict(),
    }


def write_plan(plan: Plan, path, *, command_line: str | None = None) -> Path:
    """Write ``plan`` as an MCAP artifact (see DESIGN §13): ``/plan/geometry`` (one message,
    enough to re-evaluate the plan exactly), ``/plan/reference`` (dense REFERENCE_FIELDS rows
    every :attr:`Plan.spacing_m` of arc length), ``/reference/path`` (foxglove.PosesInFrame),
    ``/tf`` (static world→ned), ``/plan/feasibility`` (one message), run metadata and the
    aircraft TOML attachment. Returns the path written."""
    table = plan.sample()
    meta = {"aircraft": plan.aircraft.name}
    if command_line is not None:
        meta["command_line"] = command_line
    with ArtifactWriter(str(path), kind="plan", metadata=meta) as wr:
        wr.write_message(topics.TF, "foxglove.FrameTransform", foxglove.frame_transform_world_ned(0.0), 0.0)
        wr.write_message(topics.PLAN_GEOMETRY, PLAN_GEOMETRY_SCHEMA, _geometry_message(plan), 0.0)
        rep = plan.feasibility.to_dict() if plan.feasibility is not None else {"feasible": True, "violations": []}
        wr.write_message(topics.PLAN_FEASIBILITY, PLAN_FEASIBILITY_SCHEMA, _feasibility_message(rep), 0.0)
        step = max(1, int(math.ceil(table["t_s"].size / _PATH_POSES_MAX)))
        pos = np.column_stack([table["north_m"], table["east_m"], table["down_m"]])[::step]
        quat = np.column_stack([table["qw"], table["qx"], table["qy"], table["qz"]])[::step]
        wr.write_message(topics.REFERENCE_PATH, "foxglove.PosesInFrame", foxglove.poses_in_frame(0.0, pos, quat), 0.0)
        values = np.column_stack([table[f] for f in topics.REFERENCE_FIELDS])
        write_rows(wr, topics.PLAN_REFERENCE, topics.REFERENCE_SCHEMA, topics.REFERENCE_FIELDS, table["t_s"], values)
        if plan.aircraft.path is not None and Path(plan.aircraft.path).is_file():
            wr.attach(topics.ATTACHMENT_AIRCRAFT, Path(plan.aircraft.path).read_bytes(), "application/toml")
    return Path(path)


def _feasibility_message(rep: dict) -> dict:
    out = dict(rep)
    out["describe"] = [v.describe() for v in FeasibilityReport.from_dict(rep).violations]
    return out


def read_plan(path) -> Plan:
    """Read a plan artifact written by :func:`write_plan` back into an evaluable :class:`Plan`.

    The aircraft comes from the attached ``aircraft.toml`` (so the plan re-evaluates with the
    exact file it was made with). Raises ArtifactError if the file is not a plan.
    """
    art = read_artifact(path)
    if art.kind != "plan" or not art.has(topics.PLAN_GEOMETRY):
        raise ArtifactError(f"not an fwctl plan (kind {art.kind!r}; needs topic {topics.PLAN_GEOMETRY})",
                            path=path)
    (_, geo), = art.messages(topics.PLAN_GEOMETRY)[:1]
    if geo.get("format") != _PLAN_FORMAT or geo.get("version") != _PLAN_FORMAT_VERSION:
        raise ArtifactError(f"{topics.PLAN_GEOMETRY} is not a {_PLAN_FORMAT} v{_PLAN_FORMAT_VERSION} message",
                            path=path)
    try:
        bp = BernsteinPath.from_dict(geo["path"])
    except ArtifactError as exc:
        raise ArtifactError(exc.message, path=path) from None
    text = art.attachments.get(topics.ATTACHMENT_AIRCRAFT)
    if text is None:
        from fwctl.aircraft import load_aircraft
        aircraft = load_aircraft(geo["aircraft"])
    else:
        try:
            aircraft = aircraft_from_dict(tomllib.loads(text.decode("utf-8")), path=f"{path}:{topics.ATTACHMENT_AIRCRAFT}",
                                          default_name=geo["aircraft"])
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ArtifactError(f"attached aircraft.toml is not valid TOML ({exc})", path=path) from None
    feas = None
    if art.has(topics.PLAN_FEASIBILITY):
        (_, fd), = art.messages(topics.PLAN_FEASIBILITY)[:1]
        try:
            feas = FeasibilityReport.from_dict(fd)
        except (KeyError, TypeError, ValueError) as exc:
            raise ArtifactError(f"malformed {topics.PLAN_FEASIBILITY} message ({exc})", path=path) from None
    try:
        wind = (float(geo["wind_n_m_s"]), float(geo["wind_e_m_s"]), float(geo["wind_d_m_s"]))
        return Plan(bp, aircraft, float(geo["airspeed_m_s"]), wind_ned_m_s=wind, feasibility=feas,
                    source=dict(geo.get("source", {})), spacing_m=float(geo.get("spacing_m", DEFAULT_SPACING_M)))
    except (KeyError, TypeError, ValueError) as exc:
        raise ArtifactError(f"malformed {topics.PLAN_GEOMETRY} message ({exc})", path=path) from None


def with_aircraft(plan: Plan, aircraft: Aircraft) -> Plan:
    """The same geometry, airspeed and nominal wind, re-inverted for another aircraft (e.g. an
    identified model); the feasibility report is recomputed for it."""
    new = Plan(plan.path, aircraft, plan.airspeed_m_s, wind_ned_m_s=plan.wind_ned_m_s,
               source={**plan.source, "aircraft_override": aircraft.name}, spacing_m=plan.spacing_m, jit=plan.jit)
    wind_max = plan.feasibility.wind_max_m_s if plan.feasibility is not None else 0.0
    new.feasibility = _assess(new, wind_max, 12, 0)
    return new


__all__ = ["Plan", "make_plan", "with_aircraft", "write_plan", "read_plan", "reference_at", "reference_columns",
           "shape_path", "path_jets", "invert_dense", "SHAPES", "SAMPLINGS"]
