"""Re-planning a waypoint path that violates a limit: stretch where it fails, keep the waypoints.

Frames and units: NED, m, m/s.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from fwctl.aircraft import Aircraft
from fwctl.errors import ConfigError, SolverError
from fwctl.plan.assess import assess
from fwctl.plan.budget import MAX_PATH_SAMPLES, sample_count
from fwctl.plan.feasibility import FeasibilityReport, total_excess
from fwctl.plan.path import BernsteinPath
from fwctl.plan.plan import Plan
from fwctl.plan.qp import plan_geometry


def _curvature_ratio(path: BernsteinPath, aircraft: Aircraft, ground_speed: float) -> float:
    """max κ V_g² / (g tan φ_max) along the path (geometry only; > 1 needs more than the bank limit)."""
    s = np.linspace(0.0, path.length_m, max(50, sample_count(path.length_m, 2.0, "curvature scan", MAX_PATH_SAMPLES)))
    g = aircraft.environment.gravity_m_s2
    return float(np.max(path.curvature(s)) * ground_speed**2
                 / (g * math.tan(math.radians(min(aircraft.envelope.bank_max_deg, 89.0)))))


def replan_waypoints(plan: Plan, report: FeasibilityReport, wp: np.ndarray, closed: bool, aircraft: Aircraft,
                     V: float, wind_max: float, directions: int, max_replans: int,
                     plan_kw: dict) -> tuple[Plan, FeasibilityReport]:
    """Re-plan a waypoint path where it violates a limit, keeping every waypoint exact.

    ``wp`` (n, 3) NED m, the waypoints ``plan`` was made from; V the airspeed (m/s); ``plan_kw``
    the other :class:`Plan` arguments; wind_max and directions as for :func:`assess`.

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
        rep = assess(cand, wind_max, directions, it)
        replans = it
        if total_excess(rep) >= total_excess(best_report) and best_report.feasible is False and rep.feasible is False:
            T, k_min = Tc, kc  # keep exploring from the smoother geometry
            continue
        best_plan, best_report, T, k_min = cand, rep, Tc, kc
        if best_report.feasible:
            break
    best_plan.source = {**best_plan.source, "min_derivative": k_min}
    return best_plan, dataclasses.replace(best_report, replans=replans)
