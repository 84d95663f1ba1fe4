"""Placing a JSBSim FDM in a flight condition without integrating, and reading what it computes.

:func:`set_flight` writes JSBSim's initial conditions (``ic/*``) and calls ``run_ic()``, which
evaluates every model (FCS, propulsion, aerodynamics, accelerations) once with the integrators
suspended; with ``steady_engine`` the engines are then iterated to their steady state at that
throttle and airspeed (``FGPropulsion::GetSteadyState``, what JSBSim's own trim does) and the
condition is evaluated again with the settled engines. :func:`read_flight` returns what was
computed, in SI units and fwctl's frames (body FRD, NED).

``hold_down`` sets JSBSim's ``forces/hold-down``, which zeroes the body accelerations that
JSBSim's α̇ and β̇ are computed from (FGAuxiliary differentiates the air-relative velocity with
the accelerations of the previous evaluation): the aerodynamic outputs are then those of a
quasi-static state, α̇ = β̇ = 0, as fwctl's build-up has no α̇ or β̇ terms. Trim runs without it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fwctl.aircraft import JSBSIM_COMMANDS
from fwctl.errors import SolverError
from fwctl.jsbsim.fdm import FT_M, LBF_N, LBFFT_NM, SLUGFT3_KGM3, quiet
from fwctl.model.rotation import R_to_euler, body_to_wind_expr, rx, ry, rz

DEFAULT_LATITUDE_DEG = 45.0
DEFAULT_LONGITUDE_DEG = 0.0


def engine_count(fdm) -> int:
    return int(fdm.get_propulsion().get_num_engines())


def set_commands(fdm, commands) -> None:
    """Write JSBSim commands (throttle, elevator, aileron, rudder; :data:`JSBSIM_COMMANDS`) to
    the FCS; the throttle goes to every engine, the trim inputs are held at zero."""
    c = np.asarray(commands, dtype=float).reshape(4)
    for i in range(max(engine_count(fdm), 1)):
        fdm[f"{JSBSIM_COMMANDS[0]}[{i}]"] = float(c[0])
        fdm[f"fcs/mixture-cmd-norm[{i}]"] = 1.0
    for name, value in zip(JSBSIM_COMMANDS[1:], c[1:]):
        fdm[name] = float(value)
    for trim_cmd in ("fcs/pitch-trim-cmd-norm", "fcs/roll-trim-cmd-norm", "fcs/yaw-trim-cmd-norm"):
        fdm[trim_cmd] = 0.0


def wind_axes_attitude(alpha: float, beta: float, bank_mu: float, flight_path_rad: float,
                       heading_rad: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(R_bn, R_wn): body-to-NED and wind-to-NED rotations of a flight with air-relative velocity
    along the wind axis at flight-path angle γ, heading χ and wind-axis bank μ (rad)."""
    R_wn = rz(heading_rad) @ ry(flight_path_rad) @ rx(bank_mu)
    C_wb = np.array(body_to_wind_expr(alpha, beta), dtype=float)
    return R_wn @ C_wb, R_wn


def set_flight(fdm, *, R_bn: np.ndarray, v_ned_m_s, omega_body_rad_s, commands, altitude_m: float,
               latitude_deg: float = DEFAULT_LATITUDE_DEG, longitude_deg: float = DEFAULT_LONGITUDE_DEG,
               steady_engine: bool = True, hold_down: bool = False) -> None:
    """Put ``fdm`` in the state (attitude ``R_bn`` body→NED, NED velocity m/s, body rates rad/s,
    altitude m above sea level, zero wind) with the FCS ``commands`` and evaluate it (no
    integration). Raises :class:`SolverError` when JSBSim refuses the condition."""
    roll, pitch, yaw = R_to_euler(np.asarray(R_bn, dtype=float))
    v = np.asarray(v_ned_m_s, dtype=float) / FT_M
    w = np.asarray(omega_body_rad_s, dtype=float)
    fdm["forces/hold-down"] = 1.0 if hold_down else 0.0
    set_commands(fdm, commands)
    fdm["ic/lat-geod-deg"] = latitude_deg
    fdm["ic/long-gc-deg"] = longitude_deg
    fdm["ic/h-sl-ft"] = altitude_m / FT_M
    fdm["ic/phi-rad"], fdm["ic/theta-rad"], fdm["ic/psi-true-rad"] = float(roll), float(pitch), float(yaw)
    fdm["ic/vn-fps"], fdm["ic/ve-fps"], fdm["ic/vd-fps"] = (float(a) for a in v)
    fdm["ic/p-rad_sec"], fdm["ic/q-rad_sec"], fdm["ic/r-rad_sec"] = (float(a) for a in w)
    with quiet() as said:
        ok = fdm.run_ic()
        if ok and steady_engine and engine_count(fdm):
            fdm.get_propulsion().get_steady_state()
            ok = fdm.run_ic()
    if not ok:
        raise SolverError(f"JSBSim could not evaluate the flight condition: {said.last_lines() or 'run_ic failed'}")


@dataclass(frozen=True)
class FlightReading:
    """What JSBSim computed for one condition, SI, body FRD about the CG. ``force_aero_N`` and
    ``moment_aero_N_m`` are the aerodynamic force and moment (JSBSim's ``forces/fb*-aero-lbs``,
    ``moments/*-aero-lbsft``, already transferred from the aerodynamic reference point to the CG);
    ``force_prop_N``/``moment_prop_N_m`` the engines'; ``force_total_N`` every non-gravitational
    force; ``accel_body_m_s2`` (u̇, v̇, ẇ) and ``omega_dot_rad_s2`` (ṗ, q̇, ṙ) the derivatives."""

    airspeed_m_s: float
    alpha: float
    beta: float
    rho_kg_m3: float
    qbar_Pa: float
    force_aero_N: np.ndarray
    moment_aero_N_m: np.ndarray
    force_prop_N: np.ndarray
    moment_prop_N_m: np.ndarray
    force_total_N: np.ndarray
    accel_body_m_s2: np.ndarray
    omega_dot_rad_s2: np.ndarray
    positions_rad: np.ndarray  # the surface positions of the map's properties (δe, δa, δr sources)
    throttle: float
    rpm: float
    alphadot_rad_s: float


def _vec(fdm, names, k: float) -> np.ndarray:
    return np.array([fdm[n] for n in names], dtype=float) * k


def read_flight(fdm, position_properties=("fcs/elevator-pos-rad", "fcs/left-aileron-pos-rad",
                                           "fcs/rudder-pos-rad")) -> FlightReading:
    rpm = fdm["propulsion/engine/engine-rpm"] if engine_count(fdm) else 0.0
    return FlightReading(
        airspeed_m_s=fdm["velocities/vt-fps"] * FT_M, alpha=fdm["aero/alpha-rad"], beta=fdm["aero/beta-rad"],
        rho_kg_m3=fdm["atmosphere/rho-slugs_ft3"] * SLUGFT3_KGM3, qbar_Pa=fdm["aero/qbar-psf"] * LBF_N / FT_M**2,
        force_aero_N=_vec(fdm, ("forces/fbx-aero-lbs", "forces/fby-aero-lbs", "forces/fbz-aero-lbs"), LBF_N),
        moment_aero_N_m=_vec(fdm, ("moments/l-aero-lbsft", "moments/m-aero-lbsft", "moments/n-aero-lbsft"), LBFFT_NM),
        force_prop_N=_vec(fdm, ("forces/fbx-prop-lbs", "forces/fby-prop-lbs", "forces/fbz-prop-lbs"), LBF_N),
        moment_prop_N_m=_vec(fdm, ("moments/l-prop-lbsft", "moments/m-prop-lbsft", "moments/n-prop-lbsft"), LBFFT_NM),
        force_total_N=_vec(fdm, ("forces/fbx-total-lbs", "forces/fby-total-lbs", "forces/fbz-total-lbs"), LBF_N),
        accel_body_m_s2=_vec(fdm, ("accelerations/udot-ft_sec2", "accelerations/vdot-ft_sec2",
                                   "accelerations/wdot-ft_sec2"), FT_M),
        omega_dot_rad_s2=_vec(fdm, ("accelerations/pdot-rad_sec2", "accelerations/qdot-rad_sec2",
                                    "accelerations/rdot-rad_sec2"), 1.0),
        positions_rad=_vec(fdm, position_properties, 1.0),
        throttle=fdm["fcs/throttle-pos-norm"], rpm=rpm, alphadot_rad_s=fdm["aero/alphadot-rad_sec"])


def air_state(airspeed_m_s: float, alpha: float, beta: float, *, bank_mu: float = 0.0, flight_path_rad: float = 0.0,
              heading_rad: float = 0.0, turn_rate_rad_s: float = 0.0, omega_extra_body=(0.0, 0.0, 0.0)):
    """(R_bn, v_ned, omega_body) of a flight in still air at airspeed V, α, β, wind-axis bank μ,
    flight path γ, heading χ and turn rate ψ̇ (+ right), plus extra body rates (rad/s)."""
    R_bn, R_wn = wind_axes_attitude(alpha, beta, bank_mu, flight_path_rad, heading_rad)
    v_ned = R_wn @ np.array([airspeed_m_s, 0.0, 0.0])
    omega = R_bn.T @ np.array([0.0, 0.0, turn_rate_rad_s]) + np.asarray(omega_extra_body, dtype=float)
    return R_bn, v_ned, omega
