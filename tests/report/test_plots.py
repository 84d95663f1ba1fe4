"""Figures are written, non-empty, and labelled with units."""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from fwctl.errors import ConfigError
from fwctl.report.plots import (
    MARGIN,
    PLOT_FILES,
    plot_airspeed,
    plot_airspeed_comparison,
    plot_alpha,
    plot_attitude,
    plot_body_rates,
    plot_inputs,
    plot_path_3d,
    plot_solver_times,
    position_error,
    write_plots,
)
from fwctl.score.flight import Flight


def spiral_flight(with_solver: bool = True, airspeed_bias: float = 0.0) -> Flight:
    t = np.arange(0.0, 30.0, 0.05)
    n = t.size
    radius, v = 120.0, 22.0
    phi = v / radius * t
    ref = np.column_stack([radius * np.cos(phi), radius * np.sin(phi), -100.0 - 1.5 * t])
    wobble = 2.0 * np.sin(0.7 * t)
    pos = ref + np.column_stack([wobble * np.cos(phi), wobble * np.sin(phi), 0.5 * np.cos(0.3 * t)])
    yaw = phi + math.pi / 2
    q = np.column_stack([np.cos(yaw / 2), np.zeros(n), np.zeros(n), np.sin(yaw / 2)])
    kw = {}
    if with_solver:
        rng = np.random.default_rng(1)
        kw = dict(solver_t_s=t, solve_time_s=0.004 + 0.001 * rng.random(n),
                  sqp_iterations=np.full(n, 3.0), fallback=np.zeros(n))
    omega = np.column_stack([0.02 * np.sin(t), 0.01 * np.cos(t), np.full(n, v / radius)])
    kw.update(omega_rad_s=omega, omega_sp_rad_s=omega + 0.01, ref_omega_rad_s=np.tile([0.0, 0.0, v / radius], (n, 1)))
    th = np.linspace(0, phi[-1], 2000)
    return Flight(
        t_s=t, position_ned=pos, velocity_ned=np.gradient(pos, t, axis=0), q_wxyz=q,
        airspeed_m_s=22.0 + airspeed_bias + 0.5 * np.sin(t), alpha_rad=np.radians(5 + 3 * np.sin(0.2 * t)),
        beta_rad=np.zeros(n),
        inputs=np.column_stack([0.6 + 0.4 * np.sin(t), 0.1 * np.sin(t), 0.05 * np.cos(t), np.zeros(n)]),
        input_lower=np.array([0.0, -0.5, -0.5, -0.5]), input_upper=np.array([1.0, 0.5, 0.5, 0.5]),
        ref_position_ned=ref, ref_q_wxyz=q, ref_airspeed_m_s=np.full(n, 22.0),
        wind_ned=np.tile([0.0, 6.0, 0.0], (n, 1)),
        path_points=np.column_stack([radius * np.cos(th), radius * np.sin(th), -100.0 - 1.5 * th * radius / v]),
        alpha_stall_rad=math.radians(14.0), name="spiral", labels={"sampling": "wind-aware"}, **kw,
    )


def labels_of(fig):
    out = []
    for ax in fig.axes:
        out += [ax.get_xlabel(), ax.get_ylabel()]
        if hasattr(ax, "get_zlabel"):
            out.append(ax.get_zlabel())
    return [s for s in out if s]


def has_units(label: str) -> bool:
    return "[" in label and label.rstrip().endswith("]")


@pytest.mark.parametrize("make", [plot_path_3d, plot_airspeed, plot_alpha, plot_attitude, plot_body_rates, plot_inputs,
                                  plot_solver_times])
def test_every_axis_label_names_a_unit(make):
    fig = make(spiral_flight())
    labels = labels_of(fig)
    assert labels, make.__name__
    assert all(has_units(s) for s in labels), labels


def test_path_3d_axes_are_east_north_altitude_and_coloured_by_error():
    f = spiral_flight()
    fig = plot_path_3d(f)
    ax3 = next(a for a in fig.axes if hasattr(a, "get_zlabel"))
    assert (ax3.get_xlabel(), ax3.get_ylabel(), ax3.get_zlabel()) == ("east [m]", "north [m]", "altitude [m]")
    # altitude axis spans -down: the spiral climbs from 100 m to ~145 m
    zlo, zhi = ax3.get_zlim()
    assert zlo < 100.0 < 145.0 < zhi
    assert any("top-down" in a.get_title() for a in fig.axes)
    assert any("position error [m]" in (a.get_xlabel(), a.get_ylabel()) for a in fig.axes)  # colour bar
    err, what = position_error(f)
    assert what == "position error [m]"
    assert np.nanmax(err) == pytest.approx(np.max(np.linalg.norm(f.position_ned - f.ref_position_ned, axis=1)))


def test_alpha_plot_shows_stall_line_and_margin():
    fig = plot_alpha(spiral_flight(), stall_margin_deg=2.0)
    ax = fig.axes[0]
    hlines = [ln for ln in ax.get_lines() if np.ptp(ln.get_ydata()) == 0 and len(ln.get_ydata()) == 2]
    assert any(np.allclose(ln.get_ydata(), 14.0) for ln in hlines)
    assert any("margin 2 deg" in t.get_text() for t in ax.get_legend().get_texts())


def test_inputs_plot_has_limits_and_accepts_axes():
    fig = Figure()
    FigureCanvasAgg(fig)
    axes = fig.subplots(4, 1)
    assert plot_inputs(spiral_flight(), ax=axes) is fig
    elevator_lines = [ln.get_ydata() for ln in axes[1].get_lines()]
    assert any(np.allclose(y, math.degrees(0.5)) for y in elevator_lines if len(y) == 2)
    with pytest.raises(ConfigError, match="4 axes"):
        plot_inputs(spiral_flight(), ax=axes[:2])


def test_airspeed_plot_into_given_axes():
    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    assert plot_airspeed(spiral_flight(), ax=ax) is fig
    names = [t.get_text() for t in ax.get_legend().get_texts()]
    assert names == ["airspeed $V_a$", "reference $V_{a,ref}$"]  # one axes: no error or wind panel
    fig3 = plot_airspeed(spiral_flight())
    assert [a.get_ylabel() for a in fig3.axes] == ["airspeed [m/s]", "error [m/s]", "wind [m/s]"]
    with pytest.raises(ConfigError, match="needs 3 axes"):
        plot_airspeed(spiral_flight(), ax=[ax, ax])


def test_write_plots_all_and_skips_absent(tmp_path, assert_png):
    paths = write_plots(spiral_flight(), tmp_path / "full")
    assert [p.name for p in paths] == list(PLOT_FILES)
    for p in paths:
        assert_png(p, min_bytes=5000)
    f = spiral_flight(with_solver=False)
    f.inputs[:] = np.nan
    f.omega_rad_s = None
    names = [p.name for p in write_plots(f, tmp_path / "part")]
    assert names == ["path_3d.png", "airspeed.png", "alpha.png", "attitude.png"]
    with pytest.raises(ConfigError, match="no solver statistics"):
        plot_solver_times(f)


def test_airspeed_comparison(tmp_path, assert_png):
    with_s, without = spiral_flight(), spiral_flight(airspeed_bias=3.0)
    fig = plot_airspeed_comparison([with_s, without], ["with sampling", "w/o sampling"])
    titled = [a for a in fig.axes if a.get_title()]
    assert [a.get_title() for a in titled] == ["with sampling", "w/o sampling"]
    assert all(has_units(s) for s in labels_of(fig))
    out = tmp_path / "cmp.png"
    fig.savefig(out)
    assert_png(out)
    fig2 = Figure()
    FigureCanvasAgg(fig2)
    ax = fig2.add_subplot()
    plot_airspeed_comparison([with_s, without], ["a", "b"], ax=ax)
    assert len(ax.get_lines()) == 3  # two airspeeds, one reference
    with pytest.raises(ConfigError, match="one label per flight"):
        plot_airspeed_comparison([with_s], ["a", "b"])


def _data_lines(ax):
    """The (x, y) data of an axes' lines, without the ones spanning the axes (axhline: x in 0..1)."""
    out = []
    for ln in ax.get_lines():
        x, y = np.asarray(ln.get_xdata(), float), np.asarray(ln.get_ydata(), float)
        if len(x) == 2 and np.allclose(x, [0.0, 1.0]):
            continue
        out.append(y[np.isfinite(y)])
    return out


def assert_fitted(ax, min_span: float):
    """The y axis contains every plotted value and is tight around them: no more than the margin
    on each side (or the panel's minimum span for a nearly constant signal)."""
    ys = np.concatenate(_data_lines(ax))
    lo, hi = ax.get_ylim()
    assert lo <= ys.min() and ys.max() <= hi, (ax.get_ylabel(), (lo, hi), (ys.min(), ys.max()))
    span = max(float(np.ptp(ys)), min_span)
    assert hi - lo <= span * (1 + 2 * MARGIN) + 1e-9, (ax.get_ylabel(), hi - lo, span)


def test_airspeed_axis_is_fitted_so_a_tracking_error_is_visible():
    f = spiral_flight()
    f.airspeed_m_s = np.full(f.n, 22.8)  # a constant 0.8 m/s tracking error in 6 m/s of wind
    fig = plot_airspeed(f)
    top, err, wind = fig.axes[:3]
    lo, hi = top.get_ylim()
    assert lo <= 22.0 and 22.8 <= hi and hi - lo <= 1.0 * (1 + 2 * MARGIN) + 1e-9  # 1 m/s at least, not 0..25
    assert_fitted(top, 1.0)
    assert_fitted(wind, 0.5)
    elo, ehi = err.get_ylim()
    assert elo <= 0.0 and 0.8 <= ehi and ehi - elo <= 0.8 * (1 + 2 * MARGIN) + 1e-9


@pytest.mark.parametrize("make,min_span", [(plot_attitude, 1.0), (plot_body_rates, 1.0)])
def test_attitude_and_rate_axes_contain_and_fit_their_data(make, min_span):
    fig = make(spiral_flight())
    assert len(fig.axes) == 3
    for ax in fig.axes:
        assert len(_data_lines(ax)) >= 2  # the flown signal and its reference or setpoint
        assert_fitted(ax, min_span)


def test_attitude_follows_the_reference_through_whole_turns():
    f = spiral_flight()  # the spiral turns 0.88 turns: yaw is continuous, not wrapped at ±180 deg
    fig = plot_attitude(f)
    yaw, ref = (ln.get_ydata() for ln in fig.axes[2].get_lines()[:2])
    assert np.max(np.abs(np.diff(yaw))) < 5.0
    np.testing.assert_allclose(yaw, ref, atol=1e-6)
    roll = fig.axes[0].get_lines()[0].get_ydata()
    np.testing.assert_allclose(roll, 0.0, atol=1e-9)


def test_body_rates_show_setpoint_and_reference_and_need_rates():
    fig = plot_body_rates(spiral_flight())
    r = fig.axes[2].get_lines()
    assert [ln.get_label() for ln in r] == ["$r$", "setpoint $r_{sp}$", "reference"]
    np.testing.assert_allclose(r[0].get_ydata(), math.degrees(22.0 / 120.0))
    f = spiral_flight()
    f.omega_rad_s = None
    with pytest.raises(ConfigError, match="no body rates"):
        plot_body_rates(f)


def test_top_down_view_is_beside_the_3d_axes_not_over_them():
    fig = plot_path_3d(spiral_flight())
    fig.draw_without_rendering()
    ax3 = next(a for a in fig.axes if hasattr(a, "get_zlabel"))
    top = next(a for a in fig.axes if a.get_title() == "top-down")
    b3, bt = ax3.get_position(), top.get_position()
    assert b3.x1 <= bt.x0 or bt.x1 <= b3.x0 or b3.y1 <= bt.y0 or bt.y1 <= b3.y0, (b3, bt)
    pos = spiral_flight().position_ned
    (x0, x1), (y0, y1) = top.get_xlim(), top.get_ylim()
    assert x0 <= pos[:, 1].min() and pos[:, 1].max() <= x1 and y0 <= pos[:, 0].min() and pos[:, 0].max() <= y1
    assert (x1 - x0) <= np.ptp(pos[:, 1]) * (1 + 3 * MARGIN)  # square and tight: the longer side fits
