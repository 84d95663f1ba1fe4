"""Output-error refinement of the moment coefficients over short measured segments.

The rotational dynamics J ω̇ = −ω × J ω + m_A(α, β, V_a, ω, δ; θ) + [−Q_prop, 0, 0] are simulated
(RK4 at the data rate, single shooting from the measured rates) over short windows, driven by the
measured air data (α, β, V_a, ρ) and deflections; the moment coefficients θ (the identified ones of
C_l, C_m, C_n) are refined by nonlinear least squares on the simulated minus measured body rates
(scipy ``least_squares``). Short windows keep the open-loop replay from drifting, and the rates
are the outputs a controller cares about. The replay RMS error (rad/s) before and after is
reported; a refinement that does not reduce it is discarded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from fwctl.aircraft import Aircraft
from sysid.data import IdentificationData
from sysid.regression import thrust_and_torque

MOMENT_GROUPS = ("C_l", "C_m", "C_n")
_REG = {"C_l": ("0", "beta", "p", "r", "delta_a", "delta_r"), "C_m": ("0", "alpha", "q", "delta_e"),
        "C_n": ("0", "beta", "p", "r", "delta_a", "delta_r")}


@dataclass
class OutputErrorResult:
    """Refined coefficients (name -> value) and replay RMS rate errors (rad/s) before/after."""

    coefficients: dict[str, float]
    rms_before: float
    rms_after: float
    windows: int
    accepted: bool
    message: str


def _windows(data: IdentificationData, window_s: float, max_windows: int) -> list[np.ndarray]:
    n_win = max(2, int(round(window_s * data.rate_hz)))
    out = []
    for s in np.unique(data.segment):
        idx = np.where(data.segment == s)[0]
        for start in range(0, len(idx) - n_win, n_win):
            out.append(idx[start:start + n_win])
    if len(out) > max_windows:
        pick = np.linspace(0, len(out) - 1, max_windows).round().astype(int)
        out = [out[i] for i in pick]
    return out


def simulate_rates(data: IdentificationData, aircraft: Aircraft, coeffs: dict[str, float],
                   windows: list[np.ndarray]) -> np.ndarray:
    """Simulated body rates (n_win, n_step, 3) over the windows, from the measured initial rates."""
    g = aircraft.geometry
    J = aircraft.mass.inertia
    Jinv = np.linalg.inv(J)
    idx = np.stack(windows)  # (W, N)
    dt = 1.0 / data.rate_hz
    va = np.maximum(data.airspeed[idx], 1.0)
    qs = 0.5 * data.rho[idx] * va**2 * g.wing_area_m2
    _, Q = thrust_and_torque(aircraft, np.clip(data.inputs[idx.ravel(), 0], 0, 1), va.ravel(), data.rho[idx.ravel()])
    Q = Q.reshape(idx.shape)
    al, be = data.alpha[idx], data.beta[idx]
    de, da, dr = data.inputs[idx, 1], data.inputs[idx, 2], data.inputs[idx, 3]
    c = coeffs

    def moment(k, w):
        ph = g.span_m * w[:, 0] / (2 * va[:, k])
        qh = g.chord_m * w[:, 1] / (2 * va[:, k])
        rh = g.span_m * w[:, 2] / (2 * va[:, k])
        Cl = c["C_l_0"] + c["C_l_beta"] * be[:, k] + c["C_l_p"] * ph + c["C_l_r"] * rh + c["C_l_delta_a"] * da[:, k] \
            + c["C_l_delta_r"] * dr[:, k]
        Cm = c["C_m_0"] + c["C_m_alpha"] * al[:, k] + c["C_m_q"] * qh + c["C_m_delta_e"] * de[:, k]
        Cn = c["C_n_0"] + c["C_n_beta"] * be[:, k] + c["C_n_p"] * ph + c["C_n_r"] * rh + c["C_n_delta_a"] * da[:, k] \
            + c["C_n_delta_r"] * dr[:, k]
        m = np.column_stack([qs[:, k] * g.span_m * Cl - Q[:, k], qs[:, k] * g.chord_m * Cm, qs[:, k] * g.span_m * Cn])
        return (m - np.cross(w, w @ J.T)) @ Jinv.T

    W, N = idx.shape
    out = np.empty((W, N, 3))
    w = data.rates[idx[:, 0]].copy()
    out[:, 0] = w
    for k in range(N - 1):
        # inputs held over the step (the samples are 1/rate apart)
        k1 = moment(k, w)
        k2 = moment(k, w + dt / 2 * k1)
        k3 = moment(k, w + dt / 2 * k2)
        k4 = moment(k + 1, w + dt * k3)
        w = w + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out[:, k + 1] = w
    return out


def refine(data: IdentificationData, aircraft: Aircraft, free: list[str], *, window_s: float = 2.0,
           max_windows: int = 150) -> OutputErrorResult:
    """Refine the coefficients named in ``free`` (moment groups only) starting from ``aircraft``."""
    names = [f"{g}_{r}" for g in MOMENT_GROUPS for r in _REG[g]]
    base = {n: float(getattr(aircraft.aero, n)) for n in names}
    free = [n for n in free if n in base]
    windows = _windows(data, window_s, max_windows)
    if not windows or not free:
        return OutputErrorResult(base, math.nan, math.nan, len(windows), False,
                                 "no windows or no free moment coefficients: output error skipped")
    idx = np.stack(windows)
    meas = data.rates[idx]
    scale = np.maximum(np.std(meas.reshape(-1, 3), axis=0), 1e-3)

    def resid(theta):
        c = dict(base)
        c.update(zip(free, theta))
        sim = simulate_rates(data, aircraft, c, windows)
        r = (sim - meas) / scale
        return np.nan_to_num(r, nan=1e3, posinf=1e3, neginf=-1e3).ravel()

    x0 = np.array([base[n] for n in free])

    def rms(theta):
        c = dict(base)
        c.update(zip(free, theta))
        sim = simulate_rates(data, aircraft, c, windows)
        return float(np.sqrt(np.mean((sim - meas) ** 2)))

    before = rms(x0)
    sol = least_squares(resid, x0, x_scale=np.maximum(np.abs(x0), 1e-3), max_nfev=60)
    after = rms(sol.x)
    accepted = bool(np.isfinite(after) and after < before)
    coeffs = dict(base)
    if accepted:
        coeffs.update(zip(free, sol.x.tolist()))
    msg = (f"output error over {len(windows)} windows of {window_s:g} s: replay RMS rate error "
           f"{before:.4g} -> {after:.4g} rad/s" + ("" if accepted else " (not better: refinement discarded)"))
    return OutputErrorResult(coeffs, before, after if accepted else before, len(windows), accepted, msg)
