"""The sampling speed law has one home (fwctl.plan.sampling), used by the planner's jets and by
the NMPC's reference sampler."""

import numpy as np
import pytest

from fwctl.errors import InfeasibleError
from fwctl.plan.sampling import SAMPLINGS, sampling_speed


def _tangents(n=64):
    a = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return np.column_stack([np.cos(a), np.sin(a), 0.1 * np.sin(3 * a)]) / np.sqrt(1 + 0.01 * np.sin(3 * a)[:, None] ** 2)


def test_wind_triangle_keeps_the_airspeed_and_wind_aware_adds_the_along_track_wind():
    t = _tangents()
    w = np.array([3.0, -7.0, 0.5])
    V = 22.0
    vg = sampling_speed("wind-triangle", V, t @ w, float(w @ w))
    np.testing.assert_allclose(np.linalg.norm(vg[:, None] * t - w, axis=1), V, rtol=1e-12)
    assert np.all(vg > 0)
    np.testing.assert_allclose(sampling_speed("wind-aware", V, t @ w, float(w @ w)), V + t @ w, rtol=0, atol=0)
    np.testing.assert_array_equal(sampling_speed("time", V, t @ w, float(w @ w)), np.full(len(t), V))


def test_wind_stronger_than_the_airspeed_has_no_triangle():
    t = _tangents()
    w = np.array([0.0, 25.0, 0.0])
    with pytest.raises(InfeasibleError, match=r"crosswind 25.0 m/s reaches the airspeed 22 m/s"):
        sampling_speed("wind-triangle", 22.0, t @ w, float(w @ w))


def test_the_reference_sampler_moves_at_the_one_sampling_speed(default_plan):
    from fwctl.control.sampling import ReferenceSampler

    plan = default_plan
    s = np.linspace(0.0, 0.9 * plan.path.length_m, 50)
    t = plan.path.tangent(s)
    w = np.array([0.0, 8.0, 0.0])
    for name in SAMPLINGS:
        sampler = ReferenceSampler(plan, name, horizon_steps=10, dt_s=0.2)
        np.testing.assert_array_equal(sampler._progress_speed(s, w, t),
                                      sampling_speed(name, plan.airspeed_m_s, t @ w, float(w @ w)))


def test_a_steady_wind_is_tabulated_and_agrees_with_the_node_by_node_inversion(default_plan):
    """wind-triangle in a wind that holds still uses the table of that wind (one dense inversion)
    from the second step on; its horizon is the node-by-node inversion's to within the
    interpolation error, and a wind that changes goes back to the inversion."""
    from fwctl.control.sampling import ReferenceSampler

    plan = default_plan
    w = np.array([0.0, 8.0, 0.0])
    exact = ReferenceSampler(plan, "wind-triangle", horizon_steps=10, dt_s=0.2)
    steady = ReferenceSampler(plan, "wind-triangle", horizon_steps=10, dt_s=0.2)
    for k in range(40):
        exact._wind_prev = None  # never steady: node by node every step
        h_exact = exact.horizon(0.01 * k, np.zeros(18), w, advance_s=0.5)
        h_steady = steady.horizon(0.01 * k, np.zeros(18), w, advance_s=0.5)
        np.testing.assert_allclose(h_steady.s_nodes, h_exact.s_nodes, rtol=0, atol=1e-9)
        np.testing.assert_allclose(h_steady.horizon.x_ref, h_exact.horizon.x_ref, rtol=0, atol=2e-4)
        np.testing.assert_allclose(h_steady.horizon.u_ref, h_exact.horizon.u_ref, rtol=0, atol=2e-4)
    assert steady._wind_table is not None and steady._wind_table[1] is not None
    gusty = ReferenceSampler(plan, "wind-triangle", horizon_steps=10, dt_s=0.2)
    for k in range(5):
        gusty.horizon(0.01 * k, np.zeros(18), w + [0.01 * k, 0.0, 0.0], advance_s=0.5)
    assert gusty._wind_table is None
