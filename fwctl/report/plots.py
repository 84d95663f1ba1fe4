"""Figures of a scored flight (matplotlib, Agg canvas; nothing is ever shown on screen).

Every function takes an optional ``ax`` to draw into (then returns ``ax.figure``); without one
it makes its own :class:`matplotlib.figure.Figure` on an Agg canvas. pyplot is not used, so no
global figure state is created and nothing needs closing. Axes are labelled with their unit in
brackets, one way everywhere (``time [s]``, ``airspeed [m/s]``, ``roll [deg]``); angles are shown
in degrees, rates in deg/s. A value axis is fitted to what the panel is about (its data, a small
margin), not to zero or to another quantity, so that a tracking error of a fraction of the
signal stays visible.

3D paths are drawn in a right-handed east / north / altitude frame (altitude = −down), so that
the top-down view reads like a map (north up, east right).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from fwctl.errors import ConfigError
from fwctl.model.layout import INPUT
from fwctl.model.rotation import R_to_euler, quat_to_R
from fwctl.score.flight import Flight
from fwctl.score.metrics import PolylinePath

PLOT_FILES = ("path_3d.png", "airspeed.png", "alpha.png", "attitude.png", "body_rates.png", "inputs.png",
              "solver_time.png")

MARGIN = 0.08
"""Margin of a fitted axis on each side, as a fraction of its data's span."""

_INPUT_LABELS = {
    "delta_t": ("throttle δt [-]", 1.0),
    "delta_e": ("elevator δe [deg]", np.degrees(1.0)),
    "delta_a": ("aileron δa [deg]", np.degrees(1.0)),
    "delta_r": ("rudder δr [deg]", np.degrees(1.0)),
}


def _figure(figsize: tuple[float, float]) -> Figure:
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _axes(ax: Axes | None, figsize: tuple[float, float], **kw: Any) -> tuple[Figure, Axes]:
    if ax is not None:
        return ax.figure, ax
    fig = _figure(figsize)
    return fig, fig.add_subplot(**kw)


def fit_axis(ax: Axes, *series, axis: str = "y", min_span: float = 1e-3) -> tuple[float, float]:
    """Set the ``axis`` ("y" or "x") limits of ``ax`` to the finite values of ``series`` with a
    :data:`MARGIN` on each side (a span of at least ``min_span``, in the data's unit, for a
    constant signal); returns the limits. Unchanged when no value is finite."""
    vals = np.concatenate([np.asarray(s, float).ravel() for s in series if s is not None] or [np.empty(0)])
    vals = vals[np.isfinite(vals)]
    if vals.size == 0:
        return (ax.get_ylim() if axis == "y" else ax.get_xlim())
    lo, hi = float(vals.min()), float(vals.max())
    span = max(hi - lo, min_span)
    mid = 0.5 * (lo + hi)
    lim = (mid - 0.5 * span - MARGIN * span, mid + 0.5 * span + MARGIN * span)
    (ax.set_ylim if axis == "y" else ax.set_xlim)(*lim)
    return lim


def _euler_deg(q_wxyz: np.ndarray) -> np.ndarray:
    """(n, 3) roll, pitch, yaw in deg of quaternions (n, 4); yaw unwrapped (continuous)."""
    e = np.degrees(R_to_euler(quat_to_R(q_wxyz)))
    ok = np.isfinite(e[:, 2])
    e[ok, 2] = np.degrees(np.unwrap(np.radians(e[ok, 2])))
    return e


def _align_turns(yaw_deg: np.ndarray, like_deg: np.ndarray) -> np.ndarray:
    """``yaw_deg`` shifted by whole turns so that it starts within 180 deg of ``like_deg``."""
    both = np.isfinite(yaw_deg) & np.isfinite(like_deg)
    if not both.any():
        return yaw_deg
    k = int(np.argmax(both))
    return yaw_deg - 360.0 * np.round((yaw_deg[k] - like_deg[k]) / 360.0)


def _enu(p_ned: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(east, north, altitude) columns of NED points (m)."""
    p = np.asarray(p_ned, float)
    return p[:, 1], p[:, 0], -p[:, 2]


def position_error(flight: Flight) -> tuple[np.ndarray | None, str]:
    """Per-sample tracking error (m) used to colour the path, and what it is: the distance to
    the reference point, else the cross-track distance to the path, else None."""
    if flight.ref_position_ned is not None:
        return np.linalg.norm(flight.position_ned - flight.ref_position_ned, axis=1), "position error [m]"
    if flight.path_points is not None:
        return PolylinePath(flight.path_points, flight.path_s).project(flight.position_ned).distance, \
            "cross-track error [m]"
    return None, ""


def plot_path_3d(flight: Flight, ax: Axes | None = None, *, inset: bool = True, top_ax: Axes | None = None) -> Figure:
    """Flown path in 3D coloured by position error, with the reference path dashed, and a
    top-down (east/north) view as the seed's trajectory figures. The top-down view is its own
    axes beside the 3D axes (never over them): in the figure made here when ``inset`` is true,
    or ``top_ax`` when ``ax`` is given. ``ax`` must be a 3D axes."""
    if ax is None:
        fig = _figure((12.0, 6.0) if inset else (8.0, 6.5))
        if inset:
            grid = fig.add_gridspec(1, 2, width_ratios=(1.7, 1.0))
            ax = fig.add_subplot(grid[0, 0], projection="3d")
            top_ax = fig.add_subplot(grid[0, 1])
        else:
            ax = fig.add_subplot(projection="3d")
    else:
        fig = ax.figure
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    e, n, h = _enu(flight.position_ned)
    err, err_label = position_error(flight)
    ref = flight.path_points if flight.path_points is not None else flight.ref_position_ned
    if ref is not None:
        re, rn, rh = _enu(ref)
        ax.plot(re, rn, rh, "--", color="0.35", lw=1.2, label="reference")
    pts = np.column_stack([e, n, h])
    segs = np.stack([pts[:-1], pts[1:]], axis=1)
    coloured = err is not None and np.isfinite(err).any()
    if coloured:
        seg_err = np.nanmean(np.column_stack([err[:-1], err[1:]]), axis=1)
        lc = Line3DCollection(segs, cmap="viridis", lw=2.0, label="flown")
        lc.set_array(np.nan_to_num(seg_err, nan=np.nanmin(err)))
        lc.set_clim(np.nanmin(err), max(np.nanmax(err), np.nanmin(err) + 1e-9))
        ax.add_collection(lc)
        fig.colorbar(lc, ax=[ax] if top_ax is None else [ax, top_ax], shrink=0.6, pad=0.02, label=err_label,
                     location="bottom" if top_ax is not None else "right")
    else:
        ax.plot(e, n, h, color="tab:blue", lw=2.0, label="flown")
    allp = pts if ref is None else np.vstack([pts, np.column_stack(_enu(ref))])
    finite = allp[np.all(np.isfinite(allp), axis=1)]
    lo, hi = finite.min(axis=0), finite.max(axis=0)
    pad = MARGIN * max(float(np.max(hi - lo)), 1.0)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_zlim(lo[2] - pad, hi[2] + pad)
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_zlabel("altitude [m]")
    ax.set_title(f"{flight.name}: flown path")
    ax.legend(loc="upper right")
    if top_ax is not None:
        top = top_ax
        if ref is not None:
            top.plot(re, rn, "--", color="0.35", lw=0.8)
        if coloured:
            lc2 = LineCollection(segs[:, :, :2], cmap="viridis", lw=1.2)
            lc2.set_array(np.nan_to_num(seg_err, nan=np.nanmin(err)))
            lc2.set_clim(lc.get_clim())
            top.add_collection(lc2)
        else:
            top.plot(e, n, color="tab:blue", lw=1.2)
        # a square view (equal scales) of the data with the margin: the longer side is fitted
        mid = 0.5 * (lo[:2] + hi[:2])
        half = 0.5 * max(float(np.max(hi[:2] - lo[:2])), 1.0) * (1.0 + 2.0 * MARGIN)
        top.set_xlim(mid[0] - half, mid[0] + half)
        top.set_ylim(mid[1] - half, mid[1] + half)
        top.set_aspect("equal", adjustable="box")
        top.set_xlabel("east [m]")
        top.set_ylabel("north [m]")
        top.grid(alpha=0.3)
        top.set_title("top-down")
    return fig


AIRSPEED_MIN_SPAN_M_S = 1.0
"""The smallest span of an airspeed axis (m/s): a constant reference still shows a 0.1 m/s error."""


def plot_airspeed(flight: Flight, ax: Axes | Sequence[Axes] | None = None) -> Figure:
    """Airspeed V_a and its reference over time, on an axis fitted to them (not to zero), with
    the tracking error V_a − V_a,ref below it and the wind speed |w| in a panel of its own (all
    m/s). ``ax``: one axes (airspeed and reference only) or a sequence of one axes per panel
    (airspeed, then error when there is a reference, then wind when there is a wind)."""
    has_ref = flight.ref_airspeed_m_s is not None and np.isfinite(flight.ref_airspeed_m_s).any()
    has_wind = flight.wind_ned is not None and np.isfinite(flight.wind_ned).any()
    if isinstance(ax, Axes):
        fig, axes = ax.figure, [ax]
    else:
        panels = 1 + has_ref + has_wind
        if ax is None:
            fig = _figure((8.0, 2.2 + 1.6 * panels))
            axes = list(np.atleast_1d(fig.subplots(panels, 1, sharex=True,
                                                   gridspec_kw={"height_ratios": [2.0] + [1.0] * (panels - 1)})))
        else:
            axes = list(ax)
            if len(axes) != panels:
                raise ConfigError(f"plot_airspeed needs {panels} axes for this flight, got {len(axes)}")
            fig = axes[0].figure
    t = flight.t_s
    top = axes[0]
    top.plot(t, flight.airspeed_m_s, color="tab:blue", label="airspeed $V_a$")
    if has_ref:
        top.plot(t, flight.ref_airspeed_m_s, "--", color="k", label="reference $V_{a,ref}$")
    fit_axis(top, flight.airspeed_m_s, flight.ref_airspeed_m_s if has_ref else None, min_span=AIRSPEED_MIN_SPAN_M_S)
    top.set_ylabel("airspeed [m/s]")
    top.set_title(f"{flight.name}: airspeed")
    top.grid(alpha=0.3)
    top.legend(loc="best")
    rest = iter(axes[1:])
    if has_ref and len(axes) > 1:
        a = next(rest)
        error = flight.airspeed_m_s - flight.ref_airspeed_m_s
        a.plot(t, error, color="tab:red", label="$V_a - V_{a,ref}$")
        a.axhline(0.0, color="k", lw=0.8)
        fit_axis(a, error, [0.0], min_span=0.1)
        a.set_ylabel("error [m/s]")
        a.grid(alpha=0.3)
        a.legend(loc="best")
    if has_wind and len(axes) > 1:
        a = next(rest)
        wind = np.linalg.norm(flight.wind_ned, axis=1)
        a.plot(t, wind, color="tab:green", lw=1.0, label="wind speed |w|")
        fit_axis(a, wind, min_span=0.5)
        a.set_ylabel("wind [m/s]")
        a.grid(alpha=0.3)
        a.legend(loc="best")
    axes[-1].set_xlabel("time [s]")
    return fig


def _three_panels(ax: Sequence[Axes] | None, what: str, height: float = 7.0) -> tuple[Figure, list[Axes]]:
    if ax is None:
        fig = _figure((8.0, height))
        return fig, list(fig.subplots(3, 1, sharex=True))
    axes = list(ax)
    if len(axes) != 3:
        raise ConfigError(f"{what} needs 3 axes, got {len(axes)}")
    return axes[0].figure, axes


def plot_attitude(flight: Flight, ax: Sequence[Axes] | None = None) -> Figure:
    """Roll, pitch and yaw (deg; ZYX Euler angles of the attitude, yaw continuous) over time,
    each with its reference dashed; one panel each, fitted to the angle and its reference.
    ``ax`` is a sequence of three axes when given."""
    fig, axes = _three_panels(ax, "plot_attitude")
    flown = _euler_deg(flight.q_wxyz)
    ref = None if flight.ref_q_wxyz is None else _euler_deg(flight.ref_q_wxyz)
    if ref is not None:
        ref[:, 2] = _align_turns(ref[:, 2], flown[:, 2])
    for k, (a, name) in enumerate(zip(axes, ("roll", "pitch", "yaw"))):
        a.plot(flight.t_s, flown[:, k], color="tab:blue", label=name)
        if ref is not None:
            a.plot(flight.t_s, ref[:, k], "--", color="k", label="reference")
        fit_axis(a, flown[:, k], None if ref is None else ref[:, k], min_span=1.0)
        a.set_ylabel(f"{name} [deg]")
        a.grid(alpha=0.3)
        a.legend(loc="best")
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(f"{flight.name}: attitude" + (" (reference dashed)" if ref is not None else ""))
    return fig


def plot_body_rates(flight: Flight, ax: Sequence[Axes] | None = None) -> Figure:
    """Body rates p, q, r (deg/s, FRD) over time with the controller's setpoint and the
    reference's rates; one panel each, fitted to what it shows. ``ax`` is a sequence of three
    axes when given. ConfigError when the flight records no body rates."""
    if flight.omega_rad_s is None or not np.isfinite(flight.omega_rad_s).any():
        raise ConfigError(f"flight {flight.name!r} has no body rates to plot")
    fig, axes = _three_panels(ax, "plot_body_rates")
    deg = np.degrees
    for k, (a, name) in enumerate(zip(axes, ("p", "q", "r"))):
        shown = [deg(flight.omega_rad_s[:, k])]
        a.plot(flight.t_s, shown[0], color="tab:blue", label=f"${name}$")
        if flight.omega_sp_rad_s is not None:
            shown.append(deg(flight.omega_sp_rad_s[:, k]))
            a.plot(flight.t_s, shown[-1], color="tab:orange", lw=1.0, drawstyle="steps-post",
                   label=f"setpoint ${name}_{{sp}}$")
        if flight.ref_omega_rad_s is not None:
            shown.append(deg(flight.ref_omega_rad_s[:, k]))
            a.plot(flight.t_s, shown[-1], "--", color="k", lw=1.0, label="reference")
        fit_axis(a, *shown, min_span=1.0)
        a.set_ylabel(f"{name} [deg/s]")
        a.grid(alpha=0.3)
        a.legend(loc="best")
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(f"{flight.name}: body rates (FRD)")
    return fig


def plot_alpha(flight: Flight, ax: Axes | None = None, *, stall_margin_deg: float = 3.0) -> Figure:
    """Angle of attack (deg) over time with the stall angle and the near-stall margin band."""
    fig, ax = _axes(ax, (8.0, 3.5))
    ax.plot(flight.t_s, np.degrees(flight.alpha_rad), color="tab:blue", label="α")
    if flight.alpha_stall_rad is not None and np.isfinite(flight.alpha_stall_rad):
        stall = float(np.degrees(flight.alpha_stall_rad))
        ax.axhline(stall, color="tab:red", lw=1.5, label=f"stall α = {stall:.1f} deg")
        ax.axhspan(stall - stall_margin_deg, stall, color="tab:red", alpha=0.15,
                   label=f"stall margin {stall_margin_deg:g} deg")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("angle of attack α [deg]")
    ax.set_title(f"{flight.name}: angle of attack")
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    return fig


def plot_inputs(flight: Flight, ax: Sequence[Axes] | None = None) -> Figure:
    """The four inputs over time (throttle [-], surfaces in deg) with their limits dashed.
    ``ax`` is a sequence of four axes when given."""
    if ax is None:
        fig = _figure((8.0, 7.0))
        axes = fig.subplots(4, 1, sharex=True)
    else:
        axes = list(ax)
        if len(axes) != 4:
            raise ConfigError(f"plot_inputs needs 4 axes, got {len(axes)}")
        fig = axes[0].figure
    for i, (a, name) in enumerate(zip(axes, INPUT.element_names)):
        label, scale = _INPUT_LABELS[name]
        a.plot(flight.t_s, flight.inputs[:, i] * scale, color="tab:blue", drawstyle="steps-post")
        for lim in (flight.input_lower[i], flight.input_upper[i]):
            if np.isfinite(lim):
                a.axhline(lim * scale, color="tab:red", ls="--", lw=1.0)
        a.set_ylabel(label)
        a.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(f"{flight.name}: inputs (limits dashed)")
    return fig


def plot_solver_times(flight: Flight, ax: Axes | None = None, *, bins: int = 50) -> Figure:
    """Histogram of NMPC solve wall times (ms) with the median and the 99th percentile."""
    if flight.solve_time_s is None or not np.isfinite(flight.solve_time_s).any():
        raise ConfigError(f"flight {flight.name!r} has no solver statistics to plot")
    fig, ax = _axes(ax, (6.0, 3.5))
    ms = 1e3 * flight.solve_time_s[np.isfinite(flight.solve_time_s)]
    ax.hist(ms, bins=bins, color="tab:blue", alpha=0.8)
    med, p99 = float(np.median(ms)), float(np.percentile(ms, 99))
    ax.axvline(med, color="k", lw=1.2, label=f"median {med:.2f} ms")
    ax.axvline(p99, color="tab:red", lw=1.2, ls="--", label=f"p99 {p99:.2f} ms")
    ax.set_xlabel("solve time [ms]")
    ax.set_ylabel("solves [count]")
    ax.set_title(f"{flight.name}: NMPC solve times ({ms.size} solves)")
    ax.legend(loc="best")
    return fig


def plot_airspeed_comparison(flights: Sequence[Flight], labels: Sequence[str], ax: Axes | None = None) -> Figure:
    """Airspeed tracking of several flights (e.g. with vs without wind-aware sampling), as the
    seed's comparison figure: one panel per flight sharing the axes, or all overlaid in ``ax``."""
    flights = list(flights)
    labels = list(labels)
    if not flights or len(flights) != len(labels):
        raise ConfigError(f"plot_airspeed_comparison needs one label per flight "
                          f"({len(flights)} flights, {len(labels)} labels)")
    if ax is None:
        fig = _figure((8.0, 2.8 * len(flights)))
        axes = np.atleast_1d(fig.subplots(len(flights), 1, sharex=True, sharey=True))
    else:
        fig, axes = ax.figure, [ax] * len(flights)
    colors = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown")
    for k, (f, lab, a) in enumerate(zip(flights, labels, axes)):
        a.plot(f.t_s, f.airspeed_m_s, color=colors[k % len(colors)], label=f"{lab}: $V_a$")
        if f.ref_airspeed_m_s is not None and (ax is None or k == 0):
            a.plot(f.t_s, f.ref_airspeed_m_s, "--", color="k", label="reference $V_{a,ref}$")
        a.set_ylabel("airspeed [m/s]")
        a.grid(alpha=0.3)
        a.legend(loc="best")
        if ax is None:
            a.set_title(lab)
    fit_axis(axes[0], *[f.airspeed_m_s for f in flights], *[f.ref_airspeed_m_s for f in flights],
             min_span=AIRSPEED_MIN_SPAN_M_S)  # the panels share it
    axes[-1].set_xlabel("time [s]")
    return fig


def write_plots(flight: Flight, outdir: str | Path, *, dpi: int = 110,
                stall_margin_deg: float = 3.0) -> list[Path]:
    """Write the PNG figures of one flight into ``outdir`` (created if needed) and return their
    paths, in :data:`PLOT_FILES` order. Figures whose data are absent (no solver statistics,
    no inputs, no α, no body rates) are skipped."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    makers = {  # file name -> (its data are present, figure)
        "path_3d.png": (np.isfinite(flight.position_ned).all(axis=1).sum() >= 2, lambda: plot_path_3d(flight)),
        "airspeed.png": (np.isfinite(flight.airspeed_m_s).any(), lambda: plot_airspeed(flight)),
        "alpha.png": (np.isfinite(flight.alpha_rad).any(),
                      lambda: plot_alpha(flight, stall_margin_deg=stall_margin_deg)),
        "attitude.png": (np.isfinite(flight.q_wxyz).all(axis=1).any(), lambda: plot_attitude(flight)),
        "body_rates.png": (flight.omega_rad_s is not None and np.isfinite(flight.omega_rad_s).any(),
                           lambda: plot_body_rates(flight)),
        "inputs.png": (np.isfinite(flight.inputs).any(), lambda: plot_inputs(flight)),
        "solver_time.png": (flight.solve_time_s is not None and np.isfinite(flight.solve_time_s).any(),
                            lambda: plot_solver_times(flight)),
    }
    written = []
    for filename in PLOT_FILES:
        available, make = makers[filename]
        if not available:
            continue
        path = out / filename
        make().savefig(path, dpi=dpi)
        written.append(path)
    return written


def write_score_plots(flights: Sequence[Flight], outdir: str | Path, *, dpi: int = 110,
                      stall_margin_deg: float = 3.0) -> list[Path]:
    """The figures of ``fwctl score --plot``: for one flight its :func:`write_plots` in
    ``outdir``; for several, one sub-folder per flight (named after it) and
    ``airspeed_comparison.png``. Returns the paths written."""
    out = Path(outdir)
    if len(flights) == 1:
        return write_plots(flights[0], out, dpi=dpi, stall_margin_deg=stall_margin_deg)
    written: list[Path] = []
    for flight in flights:
        folder = out / (re.sub(r"[^\w.+-]", "_", flight.name).lstrip(".") or "flight")
        written += write_plots(flight, folder, dpi=dpi, stall_margin_deg=stall_margin_deg)
    comparison = out / "airspeed_comparison.png"
    plot_airspeed_comparison(flights, [f.name for f in flights]).savefig(comparison, dpi=dpi)
    written.append(comparison)
    return written
