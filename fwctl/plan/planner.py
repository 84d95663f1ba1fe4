"""High-level planning: shape or waypoints → geometry → inversion → feasibility → :class:`Plan`.

Frames and units: NED metres, seconds, radians (degrees only in human-facing text). Wind is
the velocity of the air mass in NED ("towards", as PX4 reports it). The steps live in their own
modules: shapes (:mod:`fwctl.plan.shapes`), the waypoint QP (:mod:`fwctl.plan.qp`), the plan
and its reference (:mod:`fwctl.plan.plan`, :mod:`fwctl.plan.reference`), assessment and
re-planning (:mod:`fwctl.plan.assess`, :mod:`fwctl.plan.replan`); see docs/planner.md.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from fwctl.aircraft import Aircraft
from fwctl.errors import ConfigError
from fwctl.plan.assess import assess
from fwctl.plan.budget import sample_count
from fwctl.plan.path import BernsteinPath
from fwctl.plan.plan import DEFAULT_SPACING_M, Plan
from fwctl.plan.qp import plan_geometry
from fwctl.plan.replan import replan_waypoints
from fwctl.plan.sampling import check_progress_wind
from fwctl.plan.shapes import shape_path


def _check_shape_numbers(shape: str, altitude_m: float, opts: dict) -> None:
    """ConfigError naming the parameter when the altitude or a number of the shape is not finite
    (the shape's own points are then not the user's waypoints, so they must not be blamed)."""
    named = {"altitude_m": altitude_m, **{k: v for k, v in opts.items()
                                          if isinstance(v, (int, float)) and not isinstance(v, bool)}}
    for key, value in named.items():
        if not math.isfinite(float(value)):
            raise ConfigError(f"{shape}: {key} must be a finite number, got {value!r}")


def make_plan(aircraft: Aircraft, *, shape: str | None = None, waypoints: ArrayLike | None = None,
              path: BernsteinPath | None = None, airspeed_m_s: float | None = None, closed: bool = False,
              shape_options: dict[str, float | int | bool] | None = None, altitude_m: float = 100.0,
              wind_max_m_s: float = 0.0, wind_ned_m_s: ArrayLike = (0.0, 0.0, 0.0),
              jumps: Sequence[tuple[float, ArrayLike]] = (), replan: bool = True, max_replans: int = 4,
              spacing_m: float = DEFAULT_SPACING_M, wind_directions: int = 12, jit: bool = True) -> Plan:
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
    wind = np.asarray(wind_ned_m_s, dtype=float).reshape(3)
    if not np.all(np.isfinite(wind)):
        raise ConfigError(f"wind must be finite, got {tuple(wind)} m/s")
    check_progress_wind(float(np.linalg.norm(wind)), V)
    check_progress_wind(wind_max_m_s, V, what="wind max")
    opts = dict(shape_options or {})
    wp = None
    if shape is not None:
        _check_shape_numbers(shape, altitude_m, opts)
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
    sample_count(geom.length_m, spacing_m, "the plan's reference")  # before any per-sample work
    plan = Plan(geom, aircraft, V, wind_ned_m_s=wind_ned_m_s, source=source, spacing_m=spacing_m, jit=jit)
    report = assess(plan, wind_max_m_s, wind_directions, 0)
    if wp is not None and replan and not report.feasible:
        plan, report = replan_waypoints(plan, report, wp, closed, aircraft, V, wind_max_m_s, wind_directions,
                                        max_replans, dict(wind_ned_m_s=wind_ned_m_s, source=source,
                                                          spacing_m=spacing_m, jit=jit))
    if jumps:
        jl = [(float(sj), np.asarray(off, dtype=float).reshape(3)) for sj, off in jumps]
        plan = Plan(plan.path.with_jumps(jl), aircraft, V, wind_ned_m_s=wind_ned_m_s,
                    source={**source, "jumps": len(jl)}, spacing_m=spacing_m, jit=jit)
        report = assess(plan, wind_max_m_s, wind_directions, report.replans)
    plan.feasibility = report
    return plan


def with_aircraft(plan: Plan, aircraft: Aircraft) -> Plan:
    """The same geometry, airspeed and nominal wind, re-inverted for another aircraft (e.g. an
    identified model); the feasibility report is recomputed for it."""
    new = Plan(plan.path, aircraft, plan.airspeed_m_s, wind_ned_m_s=plan.wind_ned_m_s,
               source={**plan.source, "aircraft_override": aircraft.name}, spacing_m=plan.spacing_m, jit=plan.jit)
    wind_max = plan.feasibility.wind_max_m_s if plan.feasibility is not None else 0.0
    new.feasibility = assess(new, wind_max, 12, 0)
    return new
