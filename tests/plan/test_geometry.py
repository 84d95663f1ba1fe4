"""Minimum-snap Bernstein paths: QP constraints, arc length, differential geometry, shapes."""

import json

import numpy as np
import pytest

from fwctl.errors import ArtifactError, ConfigError, InfeasibleError
from fwctl.plan import shapes
from fwctl.plan.bernstein import BernsteinBasis
from fwctl.plan.corridor import Corridor
from fwctl.plan.path import BernsteinPath
from fwctl.plan.qp import plan_geometry
from fwctl.plan.time_law import TimeLaw


def random_waypoints(n, seed=1):
    rng = np.random.default_rng(seed)
    steps = rng.normal(0.0, 80.0, (n, 3)) * [1.0, 1.0, 0.1]
    steps[:, 0] += 60.0  # keep consecutive points apart
    return np.cumsum(steps, axis=0) + [0.0, 0.0, -100.0]


def joint_jumps(path: BernsteinPath, max_order: int = 4) -> np.ndarray:
    """max |jump| of dʳp/dσʳ (r = 0..max_order) over the joints (incl. the closing one)."""
    basis = BernsteinBasis(path.degree)
    ctrl, T = path.control_points, path.durations
    n = path.n_segments
    pairs = [(i, (i + 1) % n) for i in range(n if path.closed else n - 1)]
    out = np.zeros(max_order + 1)
    for r in range(max_order + 1):
        for i, j in pairs:
            end = basis.derivative_control_points(ctrl[i], r)[-1] / T[i] ** r
            start = basis.derivative_control_points(ctrl[j], r)[0] / T[j] ** r
            out[r] = max(out[r], np.max(np.abs(end - start)))
    return out


@pytest.fixture(scope="module")
def open20():
    wp = random_waypoints(20)
    return wp, plan_geometry(wp)


@pytest.fixture(scope="module")
def closed12():
    wp = random_waypoints(12, seed=4)
    return wp, plan_geometry(wp, closed=True)


def test_passes_through_waypoints(open20, closed12):
    for wp, path in (open20, closed12):
        np.testing.assert_allclose(path.control_points[:, 0], wp[: path.n_segments], atol=1e-9, rtol=0)
        np.testing.assert_allclose(path.position(path.joint_s[: len(wp)]), wp, atol=1e-9, rtol=0)
        assert path.joint_s[0] == 0.0 and path.joint_s[-1] == pytest.approx(path.length_m, abs=1e-12)


def test_c3_continuity_at_joints(open20, closed12):
    for _, path in (open20, closed12):
        jumps = joint_jumps(path, 3)
        assert np.all(jumps < 1e-9), jumps


def test_unit_speed_and_chain_rule(open20):
    _, path = open20
    s = np.linspace(0.0, path.length_m, 4001)
    d = path.eval_s(s, 4)
    assert np.max(np.abs(np.linalg.norm(d[1], axis=1) - 1.0)) < 1e-12
    # d²p/ds² is normal to the tangent for a unit-speed curve
    assert np.max(np.abs(np.einsum("pd,pd->p", d[1], d[2]))) < 1e-10
    # every s-derivative matches a central difference of the one below it
    si = np.linspace(5.0, path.length_m - 5.0, 301)
    h = 1e-3
    up, dn, mid = path.eval_s(si + h, 4), path.eval_s(si - h, 4), path.eval_s(si, 4)
    for k in range(4):
        fd = (up[k] - dn[k]) / (2 * h)
        scale = np.abs(mid[k + 1]).max()
        assert np.max(np.abs(fd - mid[k + 1])) < 1e-5 * scale, k


def test_arc_length_inverse_and_total(open20):
    _, path = open20
    sig = np.linspace(0.0, path.sigma_length, 777)
    s = path.s_of_sigma(sig)
    np.testing.assert_allclose(path.sigma_of_s(s), sig, atol=1e-9)
    # total length against dense polylines: the inscribed-polyline error is O(h²) from below
    errs = []
    for h in (0.1, 0.05):
        _, pts = path.sample(h)
        errs.append(path.length_m - np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
    assert 0.0 < errs[1] < 1e-3
    assert errs[0] / errs[1] == pytest.approx(4.0, rel=1e-3)


def test_scalar_and_array_shapes(open20):
    _, path = open20
    p, t = path.eval_s(10.0, 1)
    assert p.shape == (3,) and t.shape == (3,)
    out = path.eval_s(np.zeros((4, 5)), 4)
    assert all(o.shape == (4, 5, 3) for o in out)
    assert path.curvature(np.array([1.0, 2.0])).shape == (2,)


def test_open_path_continues_straight_beyond_ends(open20):
    _, path = open20
    L = path.length_m
    p_end, t_end = path.eval_s(L, 1)
    p, t, a = path.eval_s(L + 10.0, 2)
    np.testing.assert_allclose(p, p_end + 10.0 * t_end, atol=1e-9)
    np.testing.assert_allclose(t, t_end, atol=1e-12)
    np.testing.assert_array_equal(a, 0.0)


def test_closed_path_wraps_and_is_periodic(closed12):
    _, path = closed12
    s = np.linspace(0.0, path.length_m, 50)
    for a, b in zip(path.eval_s(s, 4), path.eval_s(s + 2 * path.length_m, 4)):
        np.testing.assert_allclose(a, b, atol=1e-8)
    eps = 1e-6
    for a, b in zip(path.eval_s(-eps, 4), path.eval_s(eps, 4)):
        assert np.max(np.abs(a - b)) < 1e-4 * max(1.0, np.abs(a).max())


def test_circle_curvature_is_one_over_radius():
    r = 150.0
    path = shapes.circle(r, down_m=-80.0, center_ne_m=(10.0, -20.0))
    s = np.linspace(0.0, path.length_m, 3001)
    kappa = path.curvature(s)
    assert np.max(np.abs(kappa * r - 1.0)) < 3e-8
    p = path.position(s)
    assert np.max(np.abs(np.hypot(p[:, 0] - 10.0, p[:, 1] + 20.0) - r)) < 1e-6
    np.testing.assert_allclose(p[:, 2], -80.0, atol=1e-12)
    assert path.length_m == pytest.approx(2 * np.pi * r, rel=1e-9)
    assert np.max(np.abs(path.torsion(s))) < 1e-10
    # clockwise seen from above: starts north of the centre heading east
    np.testing.assert_allclose(path.tangent(0.0), [0.0, 1.0, 0.0], atol=1e-9)
    ccw = shapes.circle(r, clockwise=False)
    np.testing.assert_allclose(ccw.tangent(0.0), [0.0, -1.0, 0.0], atol=1e-9)


def test_helix_curvature_and_torsion():
    r, h = 100.0, 50.0
    path = shapes.spiral(r, 3.0, climb_per_turn_m=h, down_m=-100.0)
    c = h / (2 * np.pi)
    s = np.linspace(0.0, path.length_m, 3001)
    np.testing.assert_allclose(path.curvature(s), r / (r * r + c * c), rtol=1e-6)
    # clockwise seen from above while climbing (down decreasing): negative torsion in NED
    np.testing.assert_allclose(path.torsion(s), -c / (r * r + c * c), rtol=1e-5)
    assert path.position(path.length_m)[2] == pytest.approx(-100.0 - 3 * h, abs=1e-9)
    # climb rate form: h = 2πr (c/V)/sqrt(1-(c/V)²); the path's climb gradient equals c/V
    p2 = shapes.spiral(r, 1.0, climb_rate_m_s=2.0, airspeed_m_s=20.0)
    np.testing.assert_allclose(-p2.tangent(np.linspace(0, p2.length_m, 50))[:, 2], 0.1, rtol=1e-6)


@pytest.mark.parametrize("make,r_min", [
    (lambda: shapes.ellipse(300.0, 150.0), 75.0),
    (lambda: shapes.figure8(150.0), 150.0),
    (lambda: shapes.racetrack(400.0, 150.0), 150.0),
])
def test_closed_shapes_are_periodic_and_smooth(make, r_min):
    path = make()
    assert path.closed
    jumps = joint_jumps(path, 4)
    assert np.all(jumps[:4] < 1e-9), jumps
    s = np.linspace(0.0, path.length_m, 4001)
    k = path.curvature(s)
    # QP-smoothed corners: curvature stays within ~12 % of the design radius
    assert np.max(k) * r_min < 1.12
    assert np.max(np.abs(np.linalg.norm(path.tangent(s), axis=-1) - 1)) < 1e-12


def test_racetrack_and_lawnmower_geometry():
    track = shapes.racetrack(400.0, 150.0, heading_rad=np.pi / 2)
    p = track.position(np.linspace(0, track.length_m, 2001))
    # heading east: the straights run east-west, the extent east is ±(200 + 150)
    assert np.max(np.abs(p[:, 1])) == pytest.approx(350.0, abs=2.0)
    assert np.max(np.abs(p[:, 0])) == pytest.approx(150.0, abs=2.0)
    mow = shapes.lawnmower(500.0, 200.0, 4, 80.0)
    assert not mow.closed
    q = mow.position(np.linspace(0, mow.length_m, 4001))
    np.testing.assert_allclose(mow.position(0.0), [0.0, 0.0, -100.0], atol=1e-9)
    np.testing.assert_allclose(mow.position(mow.length_m), [0.0, 600.0, -100.0], atol=1e-9)
    assert q[:, 1].min() > -1.0 and q[:, 0].max() < 500.0 + 80.0 + 5.0
    np.testing.assert_allclose(mow.tangent(0.0), [1.0, 0.0, 0.0], atol=1e-9)
    with pytest.raises(ConfigError):
        shapes.lawnmower(500.0, 100.0, 3, 80.0)


def test_projection_finds_nearest_point(open20):
    _, path = open20
    s_true = np.array([100.0, 400.0, 900.0])
    p, t, a = path.eval_s(s_true, 2)
    kappa = np.linalg.norm(a, axis=1)
    n = a / kappa[:, None]
    off = np.cross(t, n)  # binormal offset: stays perpendicular whatever the curvature
    x = p + 7.0 * off - 3.0 * n
    got = path.project(x, s_true + 15.0)
    np.testing.assert_allclose(got, s_true, atol=1e-6)
    assert path.project(x[0], 95.0) == pytest.approx(100.0, abs=1e-6)


def test_projection_on_circle_and_clamping():
    circ = shapes.circle(100.0)
    x = np.array([0.0, 130.0, -100.0])  # east of the centre: a quarter turn from the start
    s = circ.project(x, 140.0)
    assert s == pytest.approx(0.25 * circ.length_m, abs=1e-6)
    line = plan_geometry([[0, 0, 0], [100, 0, 0], [200, 0, 0]])
    assert line.project(np.array([-50.0, 3.0, 0.0]), 10.0) == 0.0


def test_serialisation_roundtrip_is_exact(closed12):
    _, path = closed12
    jumped = path.with_jumps([(50.0, [0.0, 20.0, 0.0])])
    for p in (path, jumped):
        text = json.dumps(p.to_dict(), allow_nan=False)
        q = BernsteinPath.from_dict(json.loads(text))
        s = np.linspace(-10.0, p.length_m + 10.0, 301)
        for a, b in zip(p.eval_s(s, 4), q.eval_s(s, 4)):
            np.testing.assert_array_equal(a, b)
        assert q.closed == p.closed and q.length_m == p.length_m
    with pytest.raises(ArtifactError):
        BernsteinPath.from_dict({"format": "something-else"})
    bad = path.to_dict()
    bad["control_points_ned_m"] = bad["control_points_ned_m"][:-1]
    with pytest.raises(ArtifactError):
        BernsteinPath.from_dict(bad)


def test_with_jumps_offsets_positions_only(open20):
    _, path = open20
    off1, off2 = np.array([0.0, 25.0, 0.0]), np.array([5.0, 0.0, -3.0])
    jumped = path.with_jumps([(600.0, off2), (300.0, off1)])
    s = np.array([100.0, 299.9, 300.0, 450.0, 599.0, 600.0, 800.0])
    base, jmp = path.eval_s(s, 4), jumped.eval_s(s, 4)
    expected = np.array([0 * off1, 0 * off1, off1, off1, off1, off1 + off2, off1 + off2])
    np.testing.assert_allclose(jmp[0] - base[0], expected, atol=1e-9)
    for k in range(1, 5):
        np.testing.assert_array_equal(jmp[k], base[k])
    assert jumped.length_m == path.length_m
    assert [j[0] for j in jumped.jumps] == [300.0, 600.0]
    with pytest.raises(ConfigError, match="outside the path"):  # one line for `fwctl plan --jump`
        path.with_jumps([(path.length_m + 1.0, off1)])


def test_corridor_constraints_hold():
    wp = np.array([[0, 0, -100], [200, 0, -100], [220, 150, -100], [420, 150, -100], [440, 0, -100]], float)
    free = plan_geometry(wp)
    width = 8.0
    path = plan_geometry(wp, corridor=Corridor(half_width_m=width, down_min_m=-101.0, down_max_m=-99.5))

    def lateral(pth):
        s = np.linspace(0, pth.length_m, 4000)
        p = pth.position(s)
        worst = 0.0
        # distance of each sample to the nearest chord segment
        for a, b in zip(wp[:-1], wp[1:]):
            u = (b - a) / np.linalg.norm(b - a)
            t = np.clip((p - a) @ u, 0, np.linalg.norm(b - a))
            d = np.linalg.norm(p - (a + t[:, None] * u), axis=1)
            worst = d if isinstance(worst, float) else np.minimum(worst, d)
        return np.max(worst), p

    free_dev, _ = lateral(free)
    dev, p = lateral(path)
    assert free_dev > width * np.sqrt(2)  # the constraint is active
    assert dev <= width * np.sqrt(2) + 1e-6  # square tube of half-side w
    assert p[:, 2].min() >= -101.0 - 1e-9 and p[:, 2].max() <= -99.5 + 1e-9
    np.testing.assert_allclose(path.position(path.joint_s), wp, atol=1e-6)
    assert np.all(joint_jumps(path, 3) < 1e-8)
    with pytest.raises(InfeasibleError):
        plan_geometry(wp, corridor=Corridor(down_min_m=-99.0))


def test_boundary_tangents_and_joint_derivatives():
    wp = np.array([[0, 0, 0], [100, 50, -10], [200, 0, -20]], float)
    path = plan_geometry(wp, start_tangent=[0, 1, 0], end_tangent=[1, 0, 0])
    np.testing.assert_allclose(path.tangent(0.0), [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(path.tangent(path.length_m), [1, 0, 0], atol=1e-12)
    with pytest.raises(ConfigError):
        plan_geometry(wp, closed=True, start_tangent=[1, 0, 0])


def test_twenty_waypoint_plans_complete(open20, closed12):
    wp = random_waypoints(20, seed=7)
    for closed in (False, True):
        for k in (3, 4):
            path = plan_geometry(wp, closed=closed, min_derivative=k)
            assert path.n_segments == (20 if closed else 19)
            assert path.length_m > np.sum(np.linalg.norm(np.diff(wp, axis=0), axis=1)) * 0.99


def test_two_waypoints_give_a_straight_line():
    path = plan_geometry([[0, 0, -50], [300, 400, -50]])
    s = np.linspace(0, path.length_m, 101)
    assert path.length_m == pytest.approx(500.0, rel=1e-9)
    np.testing.assert_allclose(path.tangent(s), np.tile([0.6, 0.8, 0.0], (101, 1)), atol=1e-9)


@pytest.mark.parametrize("wp,kw", [
    ([[0, 0, 0]], {}),
    ([[0, 0, 0], [1, 0, 0]], {"closed": True}),
    ([[0, 0, 0], [0, 0, 0], [10, 0, 0]], {}),
    ([[0, 0, 0], [np.nan, 0, 0]], {}),
    ([[0, 0], [1, 0]], {}),
    ([[0, 0, 0], [1, 0, 0], [2, 1, 0]], {"degree": 5}),
    ([[0, 0, 0], [1, 0, 0], [2, 1, 0]], {"segment_lengths": [1.0, -1.0]}),
])
def test_bad_plan_input_raises_config_error(wp, kw):
    with pytest.raises(ConfigError):
        plan_geometry(wp, **kw)


def test_time_law_constant_and_profiled():
    law = TimeLaw(20.0, s0_m=5.0)
    s, v, a, j = law.evaluate(np.array([0.0, 2.0]))
    np.testing.assert_allclose(s, [5.0, 45.0])
    np.testing.assert_allclose(v, 20.0)
    np.testing.assert_array_equal(a, 0.0)
    prof = TimeLaw(knots_s_m=[0.0, 500.0, 1000.0], speeds_m_s=[20.0, 25.0, 18.0])
    t_knots = prof.t_of_s(np.array([0.0, 500.0, 1000.0]))
    s, v, a, j = prof.evaluate(t_knots)
    np.testing.assert_allclose(s, [0.0, 500.0, 1000.0], atol=1e-9)
    np.testing.assert_allclose(v, [20.0, 25.0, 18.0], atol=1e-9)
    np.testing.assert_allclose(a, 0.0, atol=1e-9)  # smootherstep: flat at the knots
    # derivatives are consistent: central differences in time
    t = np.linspace(1.0, t_knots[-1] - 1.0, 200)
    h = 1e-3
    sp, vp, ap, _ = prof.evaluate(t + h)
    sm, vm, am, _ = prof.evaluate(t - h)
    s0, v0, a0, j0 = prof.evaluate(t)
    np.testing.assert_allclose((sp - sm) / (2 * h), v0, atol=1e-6)
    np.testing.assert_allclose((vp - vm) / (2 * h), a0, atol=1e-6)
    np.testing.assert_allclose((ap - am) / (2 * h), j0, atol=1e-5)
    # mean-value check of the total time: between the extreme speeds
    assert 1000.0 / 25.0 < t_knots[-1] < 1000.0 / 18.0
    # past the last knot the last speed holds
    np.testing.assert_allclose(prof.speed(t_knots[-1] + 10.0), 18.0)


def test_time_law_closed_profile_repeats():
    law = TimeLaw(knots_s_m=[0.0, 400.0], speeds_m_s=[20.0, 25.0], period_m=1000.0)
    lap = law.lap_time_s()
    t = np.linspace(0.0, lap, 37)
    s1, v1, a1, _ = law.evaluate(t)
    s2, v2, a2, _ = law.evaluate(t + lap)
    np.testing.assert_allclose(s2 - s1, 1000.0, atol=1e-8)
    np.testing.assert_allclose(v2, v1, atol=1e-9)
    np.testing.assert_allclose(a2, a1, atol=1e-9)
    with pytest.raises(ConfigError):
        TimeLaw(-3.0)
    with pytest.raises(ConfigError):
        TimeLaw(knots_s_m=[0.0, 0.0], speeds_m_s=[10.0, 12.0])


def test_sigma_interpolant_stays_on_the_exact_arc_length(open20, closed12):
    """The fast σ(s) the NMPC sampler uses: positions within 1e-7 m of the exact inversion on
    random open/closed waypoint paths and the tight shapes, including beyond the ends."""
    for path in (open20[1], closed12[1], shapes.figure8(100.0), shapes.lawnmower(400, 100, 3, 50)):
        fast = path.sigma_interpolant()
        s = np.linspace(-5.0, path.length_m + 5.0, 7001)
        for a, b in zip(path.eval_s(s, 2, sigma_fn=fast), path.eval_s(s, 2)):
            assert np.abs(a - b).max() < 1e-7
