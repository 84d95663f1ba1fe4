"""Scoring metrics on small synthetic flights with hand-computed values."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fwctl.errors import ArtifactError, ConfigError, LogError
from fwctl.io import topics
from fwctl.io.flight_artifact import flight_from_artifact
from fwctl.io.log_flight import flight_from_log
from fwctl.score.flight import Flight
from fwctl.score.metrics import METRIC_INFO, PolylinePath, compute_metrics, score_row

DT = 0.01
V = 20.0


def level_flight(duration_s: float = 10.0, **overrides) -> Flight:
    """Straight level flight north at V m/s, 100 m up, exactly on its reference."""
    t = np.arange(0.0, duration_s + DT / 2, DT)
    n = t.size
    pos = np.column_stack([V * t, np.zeros(n), np.full(n, -100.0)])
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    kw = dict(
        t_s=t, position_ned=pos, velocity_ned=np.tile([V, 0.0, 0.0], (n, 1)), q_wxyz=q,
        airspeed_m_s=np.full(n, V), alpha_rad=np.full(n, 0.05), beta_rad=np.zeros(n),
        inputs=np.tile([0.5, -0.02, 0.0, 0.0], (n, 1)),
        input_lower=np.array([0.0, -0.5, -0.5, -0.5]), input_upper=np.array([1.0, 0.5, 0.5, 0.5]),
        ref_position_ned=pos.copy(), ref_q_wxyz=q.copy(), ref_airspeed_m_s=np.full(n, V),
        path_points=np.array([[-100.0, 0.0, -100.0], [V * duration_s + 100.0, 0.0, -100.0]]),
        alpha_stall_rad=math.radians(15.0), name="level",
    )
    kw.update(overrides)
    return Flight(**kw)


def value(metrics, name):
    return metrics[name].value


def test_perfect_tracking_is_zero_and_units_are_named():
    m = compute_metrics(level_flight())
    for name in ("position_rmse_m", "position_error_max_m", "cross_track_max_m",
                 "airspeed_error_mean_m_s", "attitude_error_max_deg", "along_track_lag_m"):
        assert abs(value(m, name)) < 1e-9, name
    assert value(m, "duration_s") == pytest.approx(10.0)
    assert value(m, "alpha_max_deg") == pytest.approx(math.degrees(0.05))
    assert m["alpha_max_deg"].unit == "deg" and m["airspeed_error_mean_m_s"].unit == "m/s"
    assert list(m) == [k for k in METRIC_INFO if k in m]


def test_constant_position_offset_gives_rmse_and_split():
    f = level_flight()
    f.position_ned = f.position_ned + np.array([3.0, 4.0, 12.0])  # |h| = 5, |v| = 12, |3D| = 13
    m = compute_metrics(f)
    assert value(m, "position_rmse_m") == pytest.approx(13.0)
    assert value(m, "position_rmse_horizontal_m") == pytest.approx(5.0)
    assert value(m, "position_rmse_vertical_m") == pytest.approx(12.0)
    assert value(m, "position_error_max_m") == pytest.approx(13.0)
    # the path runs north: the along-path part (3 m) is not cross-track, the rest is
    assert value(m, "cross_track_rmse_m") == pytest.approx(math.hypot(4.0, 12.0))
    assert value(m, "along_track_lag_m") == pytest.approx(-3.0)  # aircraft 3 m ahead


def test_position_rmse_of_a_varying_error():
    f = level_flight(duration_s=1.0)
    err = np.where(np.arange(f.n) % 2 == 0, 1.0, 3.0)  # RMS = sqrt((1 + 9) / 2)
    f.position_ned = f.position_ned + np.column_stack([np.zeros(f.n), np.zeros(f.n), err])
    m = compute_metrics(f)
    n_even = np.count_nonzero(np.arange(f.n) % 2 == 0)
    expected = math.sqrt((n_even * 1.0 + (f.n - n_even) * 9.0) / f.n)
    assert value(m, "position_rmse_vertical_m") == pytest.approx(expected)
    assert value(m, "position_error_max_m") == pytest.approx(3.0)


def test_constant_airspeed_error():
    f = level_flight()
    f.airspeed_m_s = f.airspeed_m_s + 0.7
    m = compute_metrics(f)
    assert value(m, "airspeed_error_mean_m_s") == pytest.approx(0.7)
    assert value(m, "airspeed_error_max_m_s") == pytest.approx(0.7)


def test_airspeed_error_is_absolute():
    f = level_flight()
    f.airspeed_m_s = f.airspeed_m_s + np.where(np.arange(f.n) < f.n // 2, -1.0, 2.0)
    m = compute_metrics(f)
    half = f.n // 2
    assert value(m, "airspeed_error_mean_m_s") == pytest.approx((half * 1.0 + (f.n - half) * 2.0) / f.n)
    assert value(m, "airspeed_error_max_m_s") == pytest.approx(2.0)


def test_alpha_peak_and_time_near_stall_on_a_ramp():
    f = level_flight()
    f.alpha_rad = np.radians(f.t_s * 1.5)  # 0 .. 15 deg over 10 s
    f.alpha_rad[500] = math.radians(30.0)  # one spike at t = 5 s
    f.alpha_stall_rad = math.radians(12.0)
    m = compute_metrics(f, stall_margin_deg=3.0)
    assert value(m, "alpha_max_deg") == pytest.approx(30.0)
    # above 9 deg from t = 6 s to 10 s; the spike adds the two intervals next to t = 5 s where
    # the interpolation between the ramp (7.485/7.515 deg) and 30 deg exceeds 9 deg
    spike = 2 * DT * (30.0 - 9.0) / (30.0 - 7.5)
    assert value(m, "time_near_stall_s") == pytest.approx(4.0 + spike, abs=1e-3)
    m_noss = compute_metrics(level_flight(alpha_stall_rad=None))
    assert "time_near_stall_s" not in m_noss


def test_time_near_stall_crossing_between_samples():
    f = level_flight(duration_s=3.0)
    f.alpha_rad = np.radians(np.interp(f.t_s, [0.0, 1.0, 2.0, 3.0], [0.0, 10.0, 10.0, 0.0]))
    f.alpha_stall_rad = math.radians(10.0)
    # alpha >= 6 deg from t = 0.6 s to 2.4 s
    assert value(compute_metrics(f, stall_margin_deg=4.0), "time_near_stall_s") == pytest.approx(1.8)


def test_beta_statistics():
    f = level_flight()
    f.beta_rad = np.radians(np.where(np.arange(f.n) % 2 == 0, -2.0, 4.0))
    m = compute_metrics(f)
    n_even = np.count_nonzero(np.arange(f.n) % 2 == 0)
    assert value(m, "beta_mean_abs_deg") == pytest.approx((2.0 * n_even + 4.0 * (f.n - n_even)) / f.n)
    assert value(m, "beta_max_abs_deg") == pytest.approx(4.0)


def test_cross_track_straight_line_exact():
    path = PolylinePath(np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0]]))
    pts = np.array([[50.0, 3.0, 4.0], [-10.0, 0.0, 0.0], [120.0, 6.0, 8.0], [0.0, -1.0, 0.0]])
    proj = path.project(pts)
    np.testing.assert_allclose(proj.distance, [5.0, 10.0, math.sqrt(400 + 100), 1.0])
    np.testing.assert_allclose(proj.s, [50.0, 0.0, 100.0, 0.0])


def test_cross_track_circle_exact_on_a_dense_path():
    radius = 150.0
    th = np.linspace(0.0, 2 * np.pi, 4001)
    circle = np.column_stack([radius * np.cos(th), radius * np.sin(th), np.full(th.size, -80.0)])
    path = PolylinePath(circle)
    assert path.closed
    rng = np.random.default_rng(3)
    n = 6000
    phi = rng.uniform(0, 2 * np.pi, n)
    r = radius + rng.uniform(-20.0, 20.0, n)
    dz = rng.uniform(-5.0, 5.0, n)
    pts = np.column_stack([r * np.cos(phi), r * np.sin(phi), -80.0 + dz])
    proj = path.project(pts)
    exact = np.hypot(r - radius, dz)
    sagitta = radius * (1 - np.cos(np.pi / 4000))  # chord error of the polyline, ~4.6e-5 m
    np.testing.assert_allclose(proj.distance, exact, atol=2 * sagitta)
    np.testing.assert_allclose(proj.s, np.unwrap(phi) % (2 * np.pi) * radius, atol=1e-3 * radius)
    # the centre is equidistant from every vertex: the search must widen to the whole path
    centre = path.project(np.array([[0.0, 0.0, -80.0], [0.0, 0.0, -70.0]])).distance
    np.testing.assert_allclose(centre, [radius, math.hypot(radius, 10.0)], atol=2 * sagitta)

    # brute force agrees on a subset (nearest point over every segment)
    a, d = circle[:-1], np.diff(circle, axis=0)
    for p in pts[:20]:
        u = np.clip(np.einsum("ij,ij->i", p - a, d) / np.einsum("ij,ij->i", d, d), 0, 1)
        brute = np.min(np.linalg.norm(p - (a + u[:, None] * d), axis=1))
        assert path.project(p[None, :]).distance[0] == pytest.approx(brute, abs=1e-12)


def test_cross_track_metric_on_circle_flight():
    radius, offset = 100.0, 2.5
    base = level_flight(duration_s=19.99, ref_position_ned=None, ref_q_wxyz=None)
    phi = V / radius * base.t_s
    base.position_ned = np.column_stack([(radius + offset) * np.cos(phi),
                                         (radius + offset) * np.sin(phi), np.full(base.n, -50.0)])
    th = np.linspace(0, 2 * np.pi, 3601)
    base.path_points = np.column_stack([radius * np.cos(th), radius * np.sin(th), np.full(th.size, -50.0)])
    base.path_s = radius * th
    m = compute_metrics(base)
    assert value(m, "cross_track_rmse_m") == pytest.approx(offset, abs=1e-3)
    assert value(m, "cross_track_max_m") == pytest.approx(offset, abs=1e-3)
    assert "position_rmse_m" not in m and "along_track_lag_m" not in m


def test_along_track_lag_of_a_leading_reference():
    d = 7.5
    f = level_flight()
    f.ref_position_ned = f.position_ned + np.array([d, 0.0, 0.0])
    m = compute_metrics(f)
    assert value(m, "along_track_lag_m") == pytest.approx(d)
    assert value(m, "cross_track_max_m") == pytest.approx(0.0, abs=1e-9)
    assert value(m, "position_rmse_m") == pytest.approx(d)  # time-law error, not path error
    # with the reference's own arc length the same answer (path starts 100 m before the origin)
    f.ref_s_m = f.ref_position_ned[:, 0] + 100.0
    assert value(compute_metrics(f), "along_track_lag_m") == pytest.approx(d)


def test_along_track_lag_picks_the_right_lap_on_a_repeated_circle():
    radius, lag = 100.0, 10.0
    th = np.linspace(0, 4 * np.pi, 7201)  # two laps over the same circle
    path = np.column_stack([radius * np.cos(th), radius * np.sin(th), np.zeros(th.size)])
    s_path = radius * th
    s_air = np.linspace(50.0, 4 * np.pi * radius - 50.0, 500)
    s_ref = s_air + lag
    on = lambda s: np.column_stack([radius * np.cos(s / radius), radius * np.sin(s / radius),  # noqa: E731
                                    np.zeros(s.size)])
    proj = PolylinePath(path, s_path).project(on(s_air), s_hint=s_ref, k=16)
    np.testing.assert_allclose(s_ref - proj.s, lag, atol=1e-3)


def test_attitude_error_of_a_known_rotation():
    angle = math.radians(10.0)
    f = level_flight()
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    q = np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])
    yaw = math.radians(40.0)
    q_ref = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])

    def mul(a, b):
        w0, v0, w1, v1 = a[0], a[1:], b[0], b[1:]
        return np.concatenate([[w0 * w1 - v0 @ v1], w0 * v1 + w1 * v0 + np.cross(v0, v1)])

    f.ref_q_wxyz = np.tile(q_ref, (f.n, 1))
    f.q_wxyz = np.tile(-mul(q_ref, q), (f.n, 1))  # q_ref ⊗ δq, with the sign flipped
    m = compute_metrics(f)
    assert value(m, "attitude_error_mean_deg") == pytest.approx(10.0)
    assert value(m, "attitude_error_max_deg") == pytest.approx(10.0)


def test_saturation_time_and_throttle_integral():
    f = level_flight()
    thr = np.where(f.t_s < 5.0 - 1e-9, 0.5, 1.0)  # full throttle from t = 5 s
    elev = np.where((f.t_s >= 2.0 - 1e-9) & (f.t_s < 3.0 - 1e-9), -0.4995, 0.1)  # 1 s on the stop
    f.inputs[:, 0] = thr
    f.inputs[:, 1] = elev
    m = compute_metrics(f)
    assert value(m, "saturation_time_delta_t_s") == pytest.approx(5.0)
    assert value(m, "saturation_time_delta_e_s") == pytest.approx(1.0)
    assert value(m, "saturation_time_delta_a_s") == pytest.approx(0.0)
    assert value(m, "throttle_integral_s") == pytest.approx(0.5 * 5.0 + 1.0 * 5.0)
    # unknown limits: no saturation metric for that input
    f.input_lower = np.array([0.0, np.nan, -0.5, -0.5])
    f.input_upper = np.array([1.0, np.nan, 0.5, 0.5])
    assert "saturation_time_delta_e_s" not in compute_metrics(f)


def test_window_and_skip():
    f = level_flight()
    f.airspeed_m_s = V + np.where(f.t_s < 2.0, 5.0, 0.3)
    m_all = compute_metrics(f)
    assert value(m_all, "airspeed_error_max_m_s") == pytest.approx(5.0)
    m_skip = compute_metrics(f, skip_s=2.0)
    assert value(m_skip, "airspeed_error_max_m_s") == pytest.approx(0.3)
    assert value(m_skip, "duration_s") == pytest.approx(8.0)
    m_win = compute_metrics(f, t_from=3.0, t_to=6.0)
    assert value(m_win, "duration_s") == pytest.approx(3.0)
    assert value(m_win, "airspeed_error_mean_m_s") == pytest.approx(0.3)
    m_both = compute_metrics(f, t_from=1.0, t_to=6.0, skip_s=0.5)
    assert value(m_both, "duration_s") == pytest.approx(4.5)
    assert value(m_both, "airspeed_error_max_m_s") == pytest.approx(5.0)
    with pytest.raises(ConfigError, match="fewer than 2 samples"):
        compute_metrics(f, t_from=20.0)


def test_solver_statistics_and_their_window():
    f = level_flight()
    k = 100
    times = np.linspace(0.0, 9.9, k)
    solve = np.full(k, 0.004)
    solve[-1] = 0.050
    f = Flight(**{**f.__dict__, "solver_t_s": times, "solve_time_s": solve,
                  "sqp_iterations": np.where(np.arange(k) % 2 == 0, 2.0, 4.0),
                  "qp_iterations": np.full(k, 10.0),
                  "fallback": (np.arange(k) % 25 == 0).astype(float)})
    m = compute_metrics(f)
    assert value(m, "solver_time_median_ms") == pytest.approx(4.0)
    assert value(m, "solver_time_p99_ms") == pytest.approx(np.percentile(solve, 99) * 1e3)
    assert value(m, "solver_time_p99_ms") > 4.0
    assert value(m, "sqp_iterations_mean") == pytest.approx(3.0)
    assert value(m, "solver_fallbacks") == 4
    assert value(compute_metrics(f, t_from=1.0), "solver_fallbacks") == 3
    assert "solver_time_median_ms" not in compute_metrics(level_flight())


def test_windowed_flight_is_what_the_metrics_score():
    """Flight.window (the figures of `fwctl score --from/--to/--skip`) keeps exactly the scored
    samples and solves, and scoring the cut flight gives the same numbers."""
    f = level_flight()
    k = 100
    f = Flight(**{**f.__dict__, "solver_t_s": np.linspace(0.0, 9.9, k), "solve_time_s": np.linspace(1e-3, 5e-3, k),
                  "sqp_iterations": np.arange(k, dtype=float), "fallback": (np.arange(k) % 25 == 0).astype(float)})
    f.airspeed_m_s = V + np.sin(f.t_s)
    w = f.window(1.0, 6.0, skip_s=0.5)
    assert w.t_s[0] == pytest.approx(1.5) and w.t_s[-1] == pytest.approx(6.0)
    assert w.position_ned.shape == (w.t_s.size, 3) and w.ref_airspeed_m_s.size == w.t_s.size
    assert w.solver_t_s.min() >= 1.5 - 1e-9 and w.solver_t_s.max() <= 6.0 + 1e-9
    assert w.path_points is f.path_points
    a, b = compute_metrics(f, t_from=1.0, t_to=6.0, skip_s=0.5), compute_metrics(w)
    assert a.keys() == b.keys()
    for name in a:
        assert value(b, name) == pytest.approx(value(a, name)), name
    assert f.window() is f
    with pytest.raises(ConfigError, match="fewer than 2 samples"):
        f.window(20.0)


def test_score_row_carries_name_and_labels():
    f = level_flight(labels={"wind_m_s": 4, "sampling": "time"})
    name, labels, m = score_row(f, skip_s=1.0)
    assert (name, labels) == ("level", {"wind_m_s": "4", "sampling": "time"})
    assert m["duration_s"].value == pytest.approx(9.0)


def test_missing_reference_removes_metrics_instead_of_nan():
    f = level_flight(ref_position_ned=None, ref_q_wxyz=None, ref_airspeed_m_s=None, path_points=None)
    m = compute_metrics(f)
    for name in ("position_rmse_m", "cross_track_rmse_m", "airspeed_error_mean_m_s",
                 "attitude_error_mean_deg", "along_track_lag_m"):
        assert name not in m
    assert all(np.isfinite(x.value) for x in m.values())


def test_flight_rejects_bad_shapes():
    with pytest.raises(ConfigError, match="airspeed_m_s"):
        level_flight(airspeed_m_s=np.zeros(3))


# --- loaders --------------------------------------------------------------------------------------

def _circle(radius, phi, down=-60.0):
    return np.column_stack([radius * np.cos(phi), radius * np.sin(phi), np.full(np.size(phi), down)])


def test_mcap_round_trip_through_the_loader(tmp_path):
    mcap = pytest.importorskip("fwctl.io.mcap", reason="fwctl.io.mcap not available")
    from fwctl.io.foxglove import poses_in_frame

    radius, v, offset, lead = 100.0, 20.0, 2.0, 5.0
    t = np.arange(0.0, 10.0 + 1e-9, 0.02)
    phi = v / radius * t
    pos = _circle(radius + offset, phi)
    ref = _circle(radius, phi + lead / radius)
    vel = np.column_stack([-v * np.sin(phi), v * np.cos(phi), np.zeros(t.size)])
    yaw = phi + np.pi / 2
    q = np.column_stack([np.cos(yaw / 2), np.zeros(t.size), np.zeros(t.size), np.sin(yaw / 2)])
    alpha = np.radians(np.linspace(2.0, 8.0, t.size))
    n = t.size
    state = {f: np.zeros(n) for f in topics.STATE_FIELDS}
    state.update(dict(zip(("north_m", "east_m", "down_m"), pos.T)))
    state.update(dict(zip(("vn_m_s", "ve_m_s", "vd_m_s"), vel.T)))
    state.update(dict(zip(("qw", "qx", "qy", "qz"), q.T)))
    state.update(airspeed_m_s=np.full(n, 22.7), alpha_rad=alpha, beta_rad=np.full(n, np.radians(1.0)))
    state["alpha_rad"][7] = np.nan  # a null in the file must come back as NaN
    reference = {f: np.zeros(n) for f in topics.REFERENCE_FIELDS}
    reference.update(dict(zip(("north_m", "east_m", "down_m"), ref.T)))
    reference.update(dict(zip(("qw", "qx", "qy", "qz"), q.T)), airspeed_m_s=np.full(n, 22.0),
                     s_m=radius * phi + lead)
    k = t.size // 2
    th = np.linspace(0.0, 2 * np.pi, 2001)
    path = _circle(radius, th)
    path_q = np.tile([1.0, 0.0, 0.0, 0.0], (th.size, 1))
    meta = {"labels": json.dumps({"wind_m_s": 6, "sampling": "wind-aware", "wind_dir_deg": 90}),
            "alpha_stall_rad": repr(math.radians(10.0)),
            "input_lower": json.dumps([0.0, -0.5, -0.5, -0.5]),
            "input_upper": json.dumps([1.0, 0.5, 0.5, 0.5])}
    out = tmp_path / "flight.mcap"
    with mcap.ArtifactWriter(out, kind="sim", metadata=meta) as w:
        w.write_message(topics.REFERENCE_PATH, "foxglove.PosesInFrame", poses_in_frame(0.0, path, path_q), 0.0)
        for i in range(n):
            w.write_row(topics.STATE, topics.STATE_SCHEMA, topics.STATE_FIELDS,
                        [state[f][i] for f in topics.STATE_FIELDS], t[i])
            w.write_row(topics.REFERENCE, topics.REFERENCE_SCHEMA, topics.REFERENCE_FIELDS,
                        [reference[f][i] for f in topics.REFERENCE_FIELDS], t[i])
            w.write_row(topics.INPUT, topics.INPUT_SCHEMA, topics.INPUT_FIELDS,
                        [1.0 if t[i] >= 4.0 - 1e-9 else 0.6, 0.0, 0.0, 0.0], t[i])
            w.write_row(topics.WIND, topics.WIND_SCHEMA, topics.WIND_FIELDS,
                        [0.0, 6.0, 0.0, 0.0, 6.0, 0.0], t[i])
        for j in range(k):
            w.write_row(topics.SOLVER, topics.SOLVER_SCHEMA, topics.SOLVER_FIELDS,
                        [0.003 + 0.001 * (j % 2), 3, 12, 0, 1.0, 0.0, 0.0, float(j == 10)], t[2 * j])
    flight = flight_from_artifact(mcap.read_artifact(out))
    assert flight.name == "flight"
    assert flight.labels == {"wind_m_s": "6", "sampling": "wind-aware", "wind_dir_deg": "90"}
    assert flight.alpha_stall_rad == pytest.approx(math.radians(10.0))
    np.testing.assert_allclose(flight.input_upper, [1.0, 0.5, 0.5, 0.5])
    assert np.isnan(flight.alpha_rad[7])
    np.testing.assert_allclose(flight.wind_ned[:, 1], 6.0)
    m = compute_metrics(flight)
    assert value(m, "airspeed_error_mean_m_s") == pytest.approx(0.7)
    assert value(m, "alpha_max_deg") == pytest.approx(8.0)
    assert value(m, "time_near_stall_s") == pytest.approx(10.0 / 6.0, abs=1e-6)  # alpha >= 7 deg
    assert value(m, "cross_track_max_m") == pytest.approx(offset, abs=1e-3)
    assert value(m, "along_track_lag_m") == pytest.approx(lead, abs=0.05)
    chord = 2 * radius * math.sin(lead / (2 * radius))
    assert value(m, "position_rmse_horizontal_m") == pytest.approx(
        math.sqrt(offset ** 2 + 2 * radius * (radius + offset) * (1 - math.cos(lead / radius))), rel=1e-9)
    assert chord < value(m, "position_rmse_m") < chord + offset
    assert value(m, "saturation_time_delta_t_s") == pytest.approx(6.0)
    assert value(m, "throttle_integral_s") == pytest.approx(0.6 * 4.0 + 1.0 * 6.0)
    assert value(m, "solver_time_median_ms") == pytest.approx(3.5)
    assert value(m, "solver_fallbacks") == 1
    assert value(m, "sqp_iterations_mean") == pytest.approx(3.0)


def test_artifact_without_state_is_an_artifact_error(tmp_path):
    mcap = pytest.importorskip("fwctl.io.mcap", reason="fwctl.io.mcap not available")
    out = tmp_path / "plan.mcap"
    with mcap.ArtifactWriter(out, kind="plan", metadata={"labels": "{not json"}) as w:
        w.write_row(topics.WIND, topics.WIND_SCHEMA, topics.WIND_FIELDS, [0.0] * 6, 0.0)
    with pytest.raises(ArtifactError, match="no /fwctl/state"):
        flight_from_artifact(mcap.read_artifact(out))
    bad = tmp_path / "bad_labels.mcap"
    with mcap.ArtifactWriter(bad, kind="sim", metadata={"labels": "{not json"}) as w:
        for t in (0.0, 0.1):
            w.write_row(topics.STATE, topics.STATE_SCHEMA, topics.STATE_FIELDS,
                        [1.0 if f == "qw" else 0.0 for f in topics.STATE_FIELDS], t)
    with pytest.raises(ArtifactError, match="fwctl.run.labels is not valid JSON"):
        flight_from_artifact(mcap.read_artifact(bad))


def _series(t, cols, fields):
    from fwctl.io.log_types import Series

    return Series(np.asarray(t, float), np.column_stack(cols), tuple(fields))


def _log(t, with_attitude=True, **extra):
    from fwctl.io.log_types import CANONICAL_FIELDS, FlightLog

    v = 18.0
    n = t.size
    series = {
        "position_ned": _series(t, [v * t, np.zeros(n), np.full(n, -120.0)], CANONICAL_FIELDS["position_ned"]),
        "velocity_ned": _series(t, [np.full(n, v), np.zeros(n), np.zeros(n)], CANONICAL_FIELDS["velocity_ned"]),
        "airspeed": _series(t, [np.full(n, 21.0), np.full(n, 20.0)], CANONICAL_FIELDS["airspeed"]),
        "wind": _series(t, [np.full(n, -3.0), np.zeros(n), np.full(n, np.nan)], CANONICAL_FIELDS["wind"]),
    }
    if with_attitude:
        theta = math.radians(4.0)
        t_att = np.arange(t[0], t[-1] + 1e-9, 0.004)  # faster than position
        series["attitude"] = _series(t_att, [np.full(t_att.size, math.cos(theta / 2)), np.zeros(t_att.size),
                                             np.full(t_att.size, math.sin(theta / 2)), np.zeros(t_att.size)],
                                     CANONICAL_FIELDS["attitude"])
    series.update(extra)
    return FlightLog(path="synthetic.ulg", format="ulog", vehicle_type="vtol", series=series,
                     fixed_wing_segments=[(2.0, 12.0)], origin=(47.0, 8.0, 400.0))


def test_flight_from_log_with_plan_time_alignment():
    t = np.arange(0.0, 15.0, 0.02)
    log = _log(t)
    tp = np.arange(0.0, 20.0, 0.1)
    plan = {"t_s": tp, "s_m": 18.0 * tp, "north_m": 18.0 * tp + 36.0 - 4.0,  # plan 4 m behind
            "east_m": np.zeros(tp.size), "down_m": np.full(tp.size, -120.0),
            "airspeed_m_s": np.full(tp.size, 20.0)}
    flight = flight_from_log(log, plan)
    assert flight.t_s[0] == pytest.approx(2.0) and flight.t_s[-1] == pytest.approx(12.0, abs=0.02)
    assert flight.labels["alignment"] == "time"
    assert flight.labels["airspeed_source"] == "true_m_s"
    # air-relative velocity 21 m/s north (wind -3 towards north), pitched 4 deg up: alpha = 4 deg
    np.testing.assert_allclose(np.degrees(flight.alpha_rad), 4.0, atol=1e-9)
    np.testing.assert_allclose(flight.beta_rad, 0.0, atol=1e-12)
    m = compute_metrics(flight)
    assert value(m, "airspeed_error_mean_m_s") == pytest.approx(1.0)
    assert value(m, "position_rmse_m") == pytest.approx(4.0)
    assert value(m, "along_track_lag_m") == pytest.approx(-4.0)
    assert value(m, "cross_track_max_m") == pytest.approx(0.0, abs=1e-9)

    nearest = flight_from_log(log, plan, alignment="nearest-path-point")
    assert nearest.labels["alignment"] == "nearest-path-point"
    assert value(compute_metrics(nearest), "position_error_max_m") <= 0.9 + 1e-9  # half a plan step

    # a plan whose origin lies 10 m north of the log's EKF origin is shifted by 10 m
    north_10 = (47.0 + math.degrees(10.0 / 6_367_000.0), 8.0, 400.0)
    shifted = flight_from_log(log, plan, plan_origin=north_10)
    assert value(compute_metrics(shifted), "position_rmse_m") == pytest.approx(6.0, abs=0.05)


def test_flight_from_log_with_own_setpoints_and_errors():
    t = np.arange(0.0, 15.0, 0.02)
    sp = _series(t, [18.0 * t, np.full(t.size, 3.0), np.full(t.size, -120.0)], ("north_m", "east_m", "down_m"))
    flight = flight_from_log(_log(t, position_setpoint=sp))
    assert flight.labels["alignment"] == "log-setpoints"
    assert value(compute_metrics(flight), "position_rmse_horizontal_m") == pytest.approx(3.0)
    with pytest.raises(LogError, match="attitude"):
        flight_from_log(_log(t, with_attitude=False, position_setpoint=sp))
    with pytest.raises(LogError, match="no position, attitude or airspeed setpoints"):
        flight_from_log(_log(t))


def test_polyline_projection_direct_search_equals_the_kd_tree(monkeypatch):
    """Small queries find the nearest vertices by direct comparison (no SciPy import), large ones
    with the KD-tree: the projections agree, including the lap chosen by the arc-length hint."""
    import fwctl.score.metrics as metrics

    rng = np.random.default_rng(4)
    th = np.linspace(0.0, 3 * 2 * np.pi, 900)  # three laps of the same circle
    path = PolylinePath(np.column_stack([100 * np.cos(th), 100 * np.sin(th), -50 + 0 * th]), s=100 * th)
    q = path.points[rng.integers(0, 900, 400)] + rng.normal(0, 3.0, (400, 3))
    hint = 100 * th[rng.integers(0, 900, 400)]
    direct = path.project(q, s_hint=hint)
    assert path._tree is None
    monkeypatch.setattr(metrics, "DIRECT_SEARCH_PAIRS", 0)
    tree = path.project(q, s_hint=hint)
    assert path._tree is not None
    np.testing.assert_allclose(direct.distance, tree.distance, rtol=0, atol=1e-9)
    np.testing.assert_allclose(direct.s, tree.s, rtol=0, atol=1e-9)
