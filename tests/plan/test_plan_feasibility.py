"""Feasibility of plans: limits reported with location and margin, worst-case wind, waypoint
passage, re-planning that keeps the waypoints, injected jumps."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fwctl.aircraft import load_aircraft
from fwctl.plan.feasibility import FeasibilityReport
from fwctl.plan.planner import make_plan


@pytest.fixture(scope="module")
def aerosonde():
    return load_aircraft("aerosonde")


def _by(report, quantity):
    return [v for v in report.violations if v.quantity == quantity]


def test_radius_below_bank_limit_is_reported_with_location_and_margin(aerosonde):
    V, r = 25.0, 45.0
    g = aerosonde.environment.gravity_m_s2
    r_min = V**2 / (g * math.tan(math.radians(aerosonde.envelope.bank_max_deg)))
    assert r < r_min
    plan = make_plan(aerosonde, shape="circle", airspeed_m_s=V, shape_options={"radius_m": r})
    rep = plan.feasibility
    assert not rep.feasible
    (bank,) = _by(rep, "bank")
    mu = math.degrees(math.atan(V**2 / (g * r)))
    assert bank.worst_value == pytest.approx(mu, abs=1e-3)
    assert bank.excess == pytest.approx(mu - aerosonde.envelope.bank_max_deg, abs=1e-3)
    assert bank.unit == "deg" and bank.limit == aerosonde.envelope.bank_max_deg
    # the whole circle violates it, and the reported point lies on the circle
    assert bank.s_start_m == pytest.approx(0.0) and bank.s_end_m > 0.95 * plan.length_m
    n, e, d = bank.position_ned_m
    assert math.hypot(n, e) == pytest.approx(r, rel=1e-6) and d == pytest.approx(-100.0)
    (curv,) = _by(rep, "curvature_ratio")
    assert curv.worst_value == pytest.approx(r_min / r, rel=1e-6)
    assert "bank" in bank.describe() and "by" in bank.describe()


def test_climb_too_steep_is_reported(aerosonde):
    V, climb = 25.0, 8.0
    plan = make_plan(aerosonde, shape="spiral", airspeed_m_s=V,
                     shape_options={"radius_m": 150.0, "turns": 1.0, "climb_rate_m_s": climb})
    (c,) = _by(plan.feasibility, "climb_rate")
    assert c.worst_value == pytest.approx(climb, rel=1e-6)
    assert c.excess == pytest.approx(climb - aerosonde.envelope.climb_rate_max_m_s, rel=1e-6)
    assert c.position_ned_m[2] < -100.0  # on the climbing helix above the start


def test_tailwind_raises_the_bank_and_worst_direction_is_found(aerosonde):
    V, r, w = 25.0, 150.0, 10.0
    g = aerosonde.environment.gravity_m_s2
    calm = make_plan(aerosonde, shape="circle", airspeed_m_s=V, shape_options={"radius_m": r})
    windy = make_plan(aerosonde, shape="circle", airspeed_m_s=V, shape_options={"radius_m": r}, wind_max_m_s=w,
                      wind_directions=12)
    assert calm.feasibility.maxima["bank_max_deg"] == pytest.approx(math.degrees(math.atan(V**2 / (g * r))), abs=1e-3)
    # worst case: tailwind, ground speed V + w (docs/planner.md: ~23 deg calm, ~40 deg with 10 m/s)
    tail = math.degrees(math.atan((V + w) ** 2 / (g * r)))
    assert windy.feasibility.maxima["bank_max_deg"] == pytest.approx(tail, abs=1.0)
    assert windy.feasibility.feasible and windy.feasibility.wind_directions == 12
    # a tighter circle is fine in calm air but not in that wind, and the report says which wind
    tight = make_plan(aerosonde, shape="circle", airspeed_m_s=V, shape_options={"radius_m": 100.0}, wind_max_m_s=w)
    assert make_plan(aerosonde, shape="circle", airspeed_m_s=V, shape_options={"radius_m": 100.0}).feasibility.feasible
    bank = max(_by(tight.feasibility, "bank"), key=lambda v: v.excess)
    assert np.linalg.norm(bank.wind_ned_m_s) == pytest.approx(w)
    # flown with that wind, the worst bank sits where the wind is a tailwind
    t = tight.path.tangent(bank.s_m)
    assert float(t @ np.asarray(bank.wind_ned_m_s)) > 0.8 * w
    assert bank.worst_value > aerosonde.envelope.bank_max_deg


def test_waypoint_plan_passes_through_waypoints(aerosonde):
    wp = np.array([[0.0, 0.0, -100.0], [400.0, 50.0, -100.0], [700.0, 400.0, -110.0], [500.0, 800.0, -120.0],
                   [100.0, 900.0, -120.0]])
    plan = make_plan(aerosonde, waypoints=wp)
    pos = plan.path.position(plan.path.joint_s)
    np.testing.assert_allclose(pos, wp, atol=1e-6)
    assert plan.feasibility.feasible, plan.feasibility.summary()
    # the dense reference table passes them too (its grid contains s = 0 and s = L)
    tab = plan.sample()
    for w in wp:
        d = np.min(np.linalg.norm(np.c_[tab["north_m"], tab["east_m"], tab["down_m"]] - w, axis=1))
        assert d < plan.spacing_m


def test_replanning_widens_turns_but_keeps_every_waypoint(aerosonde):
    # 90-degree corners 450 m apart: the minimum-snap path turns too tightly at 25 m/s
    wp = np.array([[0, 0, -100], [450, 0, -100], [450, 450, -100], [900, 450, -100], [900, 0, -100]], float)
    raw = make_plan(aerosonde, waypoints=wp, replan=False)
    assert not raw.feasibility.feasible and _by(raw.feasibility, "bank")
    fixed = make_plan(aerosonde, waypoints=wp)
    assert fixed.feasibility.replans >= 1
    assert fixed.feasibility.maxima["bank_max_deg"] < raw.feasibility.maxima["bank_max_deg"] - 1.0
    assert fixed.feasibility.feasible, fixed.feasibility.summary()
    np.testing.assert_allclose(fixed.path.position(fixed.path.joint_s), wp, atol=1e-6)


def test_impossible_corner_stays_reported_not_flown(aerosonde):
    wp = np.array([[0, 0, -100], [200, 0, -100], [200, 200, -100], [400, 200, -100], [400, 0, -100]], float)
    plan = make_plan(aerosonde, waypoints=wp, max_replans=2)
    rep = plan.feasibility
    assert not rep.feasible
    (first,) = _by(rep, "bank")[:1]
    # the violation sits at the first corner (200, 0)
    assert np.hypot(first.position_ned_m[0] - 200.0, first.position_ned_m[1]) < 60.0
    np.testing.assert_allclose(plan.path.position(plan.path.joint_s), wp, atol=1e-6)


def test_injected_jumps_are_reported_and_move_positions(aerosonde):
    off = np.array([0.0, 25.0, -5.0])
    base = make_plan(aerosonde, shape="circle", airspeed_m_s=25.0, shape_options={"radius_m": 150.0})
    plan = make_plan(aerosonde, shape="circle", airspeed_m_s=25.0, shape_options={"radius_m": 150.0},
                     jumps=[(300.0, off)])
    (j,) = _by(plan.feasibility, "position_jump")
    assert j.s_m == pytest.approx(300.0) and j.excess == pytest.approx(np.linalg.norm(off))
    a, b = base.sample(), plan.sample()
    after = a["s_m"] > 300.0
    dn = np.c_[b["north_m"] - a["north_m"], b["east_m"] - a["east_m"], b["down_m"] - a["down_m"]]
    np.testing.assert_allclose(dn[after], np.broadcast_to(off, dn[after].shape), atol=1e-9)
    np.testing.assert_allclose(dn[~after], 0.0, atol=1e-9)
    # attitude and inputs are unchanged: the jump is in position only
    np.testing.assert_allclose(b["delta_e_rad"], a["delta_e_rad"], atol=1e-12)


def test_report_round_trip(aerosonde):
    plan = make_plan(aerosonde, shape="circle", airspeed_m_s=25.0, shape_options={"radius_m": 50.0})
    rep = plan.feasibility
    back = FeasibilityReport.from_dict(rep.to_dict())
    assert back == rep


def test_a_180_degree_reversal_is_infeasible_where_it_turns():
    """(0,0,-100) -> (500,0,-100) -> (0,0,-100): the QP's path runs out and back along one line with
    a cusp (dp/dσ = 0) at the middle waypoint, where the analytic curvature is 0 on both sides;
    it was reported feasible with max bank 0.00 deg. The turn of radius zero is a violation there."""
    from fwctl.aircraft import load_aircraft
    from fwctl.plan.planner import make_plan

    plan = make_plan(load_aircraft("aerosonde"), waypoints=[(0, 0, -100), (500, 0, -100), (0, 0, -100)])
    rep = plan.feasibility
    assert not rep.feasible
    (v,) = [v for v in rep.violations if v.quantity == "curvature_ratio"]
    assert v.s_m == pytest.approx(500.0, abs=2.0) and v.position_ned_m[0] == pytest.approx(500.0, abs=2.0)
    assert v.worst_value > 10


def test_cusp_curvature_leaves_smooth_paths_alone():
    from fwctl.plan.feasibility import curvature_with_cusps
    from fwctl.plan.shapes import circle

    for closed_path, s in ((circle(150.0), np.linspace(0, 2 * np.pi * 150, 472, endpoint=False)),):
        k = closed_path.curvature(s)
        assert np.array_equal(curvature_with_cusps(s, closed_path.position(s), k, closed=True), k)
    # an open polyline that reverses between two samples: pi over the chord length
    s = np.arange(6.0)
    p = np.column_stack([[0, 1, 2, 1.5, 0.5, -0.5], np.zeros(6), np.zeros(6)])
    k = curvature_with_cusps(s, p, np.zeros(6))
    assert k[2] == pytest.approx(np.pi / 0.75) and k[0] == k[1] == k[3] == k[5] == 0.0
