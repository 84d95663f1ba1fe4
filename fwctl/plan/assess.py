"""Assessing a plan: its dense reference in the nominal and the worst-case winds, checked
against the aircraft's limits (:func:`fwctl.plan.feasibility.check_feasibility`).
Frames and units: NED, m, m/s.
"""

from __future__ import annotations

import math

import numpy as np

from fwctl.plan.dense import invert_dense
from fwctl.plan.feasibility import FeasibilityReport, WindCase, check_feasibility, curvature_with_cusps
from fwctl.plan.flatness import ReferenceSample
from fwctl.plan.plan import Plan
from fwctl.plan.sampling import check_progress_wind


def _wind_cases(plan: Plan, s: np.ndarray, nominal: ReferenceSample, wind_max: float,
                directions: int) -> list[WindCase]:
    """The nominal case, and with ``wind_max`` > 0 (m/s) that wind from ``directions``
    horizontal directions, re-inverted with wind-triangle sampling on the grid s (m)."""
    curv = curvature_with_cusps(s, nominal.p, plan.path.curvature(s), closed=plan.closed)
    cases = [WindCase(plan.wind_ned_m_s, nominal, np.linalg.norm(nominal.v, axis=1), curv)]
    if wind_max > 0:
        check_progress_wind(wind_max, plan.airspeed_m_s, what="wind max")
        for k in range(directions):
            ang = 2 * math.pi * k / directions
            w = wind_max * np.array([math.cos(ang), math.sin(ang), 0.0])
            ref, gs = invert_dense(plan.inversion, plan.path, s, airspeed_m_s=plan.airspeed_m_s, wind=w,
                                   sampling="wind-triangle", periodic=plan.closed, guess=nominal)
            cases.append(WindCase(w, ref, gs, curv))
    return cases


def assess(plan: Plan, wind_max: float, directions: int, replans: int) -> FeasibilityReport:
    """The feasibility report of ``plan`` in its nominal wind and, with ``wind_max`` > 0 (m/s),
    in that wind from ``directions`` horizontal directions; ``replans`` is recorded in it."""
    s, nominal = plan.dense()
    cases = _wind_cases(plan, s, nominal, wind_max, directions)
    return check_feasibility(plan.aircraft, s, nominal.p, cases, jumps=plan.path.jumps, wind_max_m_s=wind_max,
                             replans=replans, spacing_m=plan.spacing_m)

