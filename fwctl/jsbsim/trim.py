"""Trimming a JSBSim aircraft: steady straight, climbing and turning flight on JSBSim's own physics.

:func:`trim_jsbsim` is fwctl's trim of the FDM itself (docs/jsbsim.md, "Trim"). Each evaluation
places the aircraft in the candidate condition with the integrators suspended (``ic/*`` and
``run_ic()``, :func:`fwctl.jsbsim.flight.set_flight`), iterates the engines to their steady state at
that throttle and airspeed (``FGPropulsion::GetSteadyState``, as JSBSim's FGTrim does) and reads
the body accelerations JSBSim computed. Unknowns, in wind axes as in :mod:`fwctl.model.trim`:
α, β, wind-axis bank μ and the four FCS commands (throttle, elevator, aileron, rudder).
Equations: u̇ = v̇ = ẇ = 0 and ṗ = q̇ = ṙ = 0 in body axes at the turn's body rates, and
coordination — zero non-gravitational lateral force in wind axes (``"lateral_force"``, fwctl's
default) or β = 0 (``"zero_sideslip"``). An aircraft without a rudder keeps it at 0 and drops the
coordination equation. Newton's method with a forward-difference Jacobian and a backtracking
line search; commands are kept within JSBSim's [−1, 1] (throttle [0, 1]), and a solution that
needs more is :class:`~fwctl.errors.InfeasibleError`; no convergence is
:class:`~fwctl.errors.SolverError`.

:func:`jsbsim_simple_trim` runs JSBSim's own ``simulation/do_simple_trim`` (full trim) for
comparison. Both leave the FDM in the trimmed condition.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fwctl.aircraft import JSBSIM_COMMANDS, JSBSimActuatorMap
from fwctl.errors import InfeasibleError, SolverError
from fwctl.jsbsim.fdm import FT_M, LBF_N, quiet
from fwctl.jsbsim.flight import (DEFAULT_LATITUDE_DEG, DEFAULT_LONGITUDE_DEG, FlightReading, air_state, read_flight,
                                 set_flight)
from fwctl.model.layout import make_state
from fwctl.model.rotation import R_to_euler, body_to_wind_expr, euler_to_R

DEFAULT_ALTITUDE_M = 300.0
"""Altitude above sea level (m) at which trims and conversions are made unless told otherwise."""

_LO = np.array([-math.radians(20), -math.radians(20), -math.radians(80), 0.0, -1.0, -1.0, -1.0])
_HI = np.array([math.radians(30), math.radians(20), math.radians(80), 1.0, 1.0, 1.0, 1.0])
_NAMES = ("alpha", "beta", "bank", "throttle", "elevator command", "aileron command", "rudder command")
_STEP = np.array([1e-4, 1e-4, 1e-4, 1e-3, 1e-3, 1e-3, 1e-3])
# residual scaling: accelerations m/s², angular accelerations rad/s² x 10, lateral force per weight x 10
_SCALE = np.array([1.0, 1.0, 1.0, 10.0, 10.0, 10.0, 10.0])


@dataclass(frozen=True)
class JSBSimTrim:
    """A steady trim of a JSBSim FDM (angles rad, SI).

    ``commands``: the FCS commands (:data:`fwctl.aircraft.JSBSIM_COMMANDS` order: throttle,
    elevator, aileron, rudder); ``u``: the deflections JSBSim applied, in fwctl's internal
    convention (δt, δe, δa, δr, rad; through the actuator map); ``x``: fwctl's 18-state of the
    trim with p = 0 (NED velocity, body→NED rotation, body rates), for
    ``JSBSimBridge.initialize(x, u)``; ``accel_residual_m_s2`` (u̇, v̇, ẇ) and
    ``angular_residual_rad_s2`` (ṗ, q̇, ṙ) what JSBSim computes there."""

    airspeed_m_s: float
    flight_path_rad: float
    turn_rate_rad_s: float
    altitude_m: float
    heading_rad: float
    alpha: float
    beta: float
    bank_mu: float
    roll: float
    pitch: float
    commands: np.ndarray
    u: np.ndarray
    x: np.ndarray
    accel_residual_m_s2: np.ndarray
    angular_residual_rad_s2: np.ndarray
    rpm: float
    iterations: int
    method: str = "fwctl"

    @property
    def throttle(self) -> float:
        return float(self.u[0])

    def as_dict(self) -> dict:
        return {
            "method": self.method, "airspeed_m_s": self.airspeed_m_s,
            "flight_path_deg": math.degrees(self.flight_path_rad), "turn_rate_deg_s": math.degrees(self.turn_rate_rad_s),
            "altitude_m": self.altitude_m, "alpha_deg": math.degrees(self.alpha), "beta_deg": math.degrees(self.beta),
            "bank_mu_deg": math.degrees(self.bank_mu), "roll_deg": math.degrees(self.roll),
            "pitch_deg": math.degrees(self.pitch), "delta_t": float(self.u[0]),
            "delta_e_deg": math.degrees(self.u[1]), "delta_a_deg": math.degrees(self.u[2]),
            "delta_r_deg": math.degrees(self.u[3]), "commands": dict(zip(JSBSIM_COMMANDS, self.commands.tolist())),
            "accel_residual_m_s2": self.accel_residual_m_s2.tolist(),
            "angular_residual_rad_s2": self.angular_residual_rad_s2.tolist(), "engine_rpm": self.rpm,
            "iterations": self.iterations,
        }


def _fdm_and_map(fdm_or_bridge, actuator_map):
    fdm = getattr(fdm_or_bridge, "fdm", fdm_or_bridge)
    if actuator_map is None:
        actuator_map = getattr(fdm_or_bridge, "actuator_map", None)
    if actuator_map is None or not actuator_map.defined:
        from fwctl.jsbsim.fcs import measure_actuator_map
        actuator_map, _ = measure_actuator_map(fdm)
    return fdm, actuator_map


def _ensure_running(fdm) -> None:
    if fdm.get_propulsion().get_num_engines() and not fdm["propulsion/engine/set-running"]:
        with quiet():
            fdm["propulsion/set-running"] = -1


def trim_jsbsim(fdm_or_bridge, airspeed_m_s: float, *, flight_path_rad: float = 0.0, turn_rate_rad_s: float = 0.0,
                altitude_m: float = DEFAULT_ALTITUDE_M, heading_rad: float = 0.0,
                latitude_deg: float = DEFAULT_LATITUDE_DEG, longitude_deg: float = DEFAULT_LONGITUDE_DEG,
                coordination: str = "lateral_force", actuator_map: JSBSimActuatorMap | None = None,
                tol: float = 1e-6, max_iter: int = 40) -> JSBSimTrim:
    """Trim the JSBSim aircraft of ``fdm_or_bridge`` (a ``jsbsim.FGFDMExec`` or an object with an
    ``.fdm``) in still air at airspeed V (m/s), air-relative flight-path angle γ (rad, + climb)
    and turn rate ψ̇ (rad/s, + right), at ``altitude_m`` above sea level, heading ``heading_rad``.

    ``actuator_map`` converts the applied surface positions to internal deflections (default:
    the bridge's, or measured from the FCS). Raises :class:`InfeasibleError` when the aircraft
    cannot be trimmed there (a command saturates, α leaves [−20°, 30°]) and :class:`SolverError`
    when Newton does not converge; both are one line naming the airspeed."""
    if coordination not in ("lateral_force", "zero_sideslip"):
        raise ValueError(f"coordination must be 'lateral_force' or 'zero_sideslip', got {coordination!r}")
    if not airspeed_m_s > 0:
        raise InfeasibleError(f"JSBSim trim: airspeed must be positive, got {airspeed_m_s} m/s")
    if abs(flight_path_rad) >= math.pi / 2:
        raise InfeasibleError(f"JSBSim trim: flight-path angle {math.degrees(flight_path_rad):.1f} deg is not flyable")
    fdm, amap = _fdm_and_map(fdm_or_bridge, actuator_map)
    _ensure_running(fdm)
    has_rudder = amap.rudder_at_cmd_plus1_deg != 0.0 or amap.rudder_at_cmd_minus1_deg != 0.0
    free = [0, 1, 2, 3, 4, 5] + ([6] if has_rudder else [])
    what = (f"JSBSim {fdm.get_model_name()} cannot be trimmed at {airspeed_m_s:g} m/s, "
            f"flight path {math.degrees(flight_path_rad):g} deg, turn rate {math.degrees(turn_rate_rad_s):g} deg/s")
    g = 9.81
    weight_N = float(fdm["inertia/weight-lbs"]) * LBF_N
    z = np.array([math.radians(4.0), 0.0, math.atan2(airspeed_m_s * turn_rate_rad_s, g), 0.6, 0.0, 0.0, 0.0])

    def evaluate(zz: np.ndarray) -> tuple[np.ndarray, FlightReading]:
        R, v, w = air_state(airspeed_m_s, zz[0], zz[1], bank_mu=zz[2], flight_path_rad=flight_path_rad,
                            heading_rad=heading_rad, turn_rate_rad_s=turn_rate_rad_s)
        set_flight(fdm, R_bn=R, v_ned_m_s=v, omega_body_rad_s=w, commands=zz[3:], altitude_m=altitude_m,
                   latitude_deg=latitude_deg, longitude_deg=longitude_deg)
        rd = read_flight(fdm, amap.position_properties)
        if coordination == "lateral_force":  # wind-axis y of the non-gravitational force, per weight
            lateral = (np.array(body_to_wind_expr(zz[0], zz[1]), dtype=float) @ rd.force_total_N)[1] / weight_N
        else:
            lateral = zz[1]
        res = np.concatenate([rd.accel_body_m_s2, rd.omega_dot_rad_s2, [lateral]]) * _SCALE
        return res, rd

    eqs = free if has_rudder else [0, 1, 2, 3, 4, 5]
    res, rd = evaluate(z)
    norm = np.linalg.norm(res[eqs])
    it = 0
    for it in range(1, max_iter + 1):
        if norm < tol:
            break
        J = np.zeros((len(eqs), len(free)))
        for col, k in enumerate(free):
            zp = z.copy()
            h = _STEP[k] if z[k] + _STEP[k] <= _HI[k] else -_STEP[k]
            zp[k] += h
            J[:, col] = (evaluate(zp)[0][eqs] - res[eqs]) / h
        try:
            dz = np.linalg.lstsq(J, -res[eqs], rcond=None)[0]
        except np.linalg.LinAlgError as exc:  # pragma: no cover - lstsq rarely fails
            raise SolverError(f"{what}: singular trim Jacobian ({exc})") from None
        step = np.zeros_like(z)
        step[free] = dz
        lim = np.array([math.radians(3), math.radians(3), math.radians(10), 0.2, 0.3, 0.3, 0.3])
        step *= min(1.0, float(np.min(lim / np.maximum(np.abs(step), 1e-300))))
        lam = 1.0
        while True:
            zn = np.clip(z + lam * step, _LO, _HI)
            rn, rdn = evaluate(zn)
            nn = np.linalg.norm(rn[eqs])
            if nn < norm or lam < 1e-3:
                break
            lam *= 0.5
        stalled = np.allclose(zn, z, rtol=0, atol=1e-12)
        z, res, rd, norm = zn, rn, rdn, nn
        if stalled and norm >= tol:
            break
    if norm >= tol:
        at = [f"{_NAMES[k]} at its limit" for k in free if z[k] <= _LO[k] + 1e-9 or z[k] >= _HI[k] - 1e-9]
        if at:
            raise InfeasibleError(f"{what}: {', '.join(at)} (residual {norm:.2g})")
        raise SolverError(f"{what}: Newton did not converge in {max_iter} iterations (residual {norm:.2g})")
    R, v, w = air_state(airspeed_m_s, z[0], z[1], bank_mu=z[2], flight_path_rad=flight_path_rad,
                        heading_rad=heading_rad, turn_rate_rad_s=turn_rate_rad_s)
    return _result(fdm, amap, rd, (R, v, w), airspeed_m_s, flight_path_rad, turn_rate_rad_s, altitude_m, heading_rad,
                   alpha=z[0], beta=z[1], bank_mu=z[2], iterations=it, method="fwctl")


def _result(fdm, amap: JSBSimActuatorMap, rd: FlightReading, state, airspeed, gamma, turn_rate, altitude, heading, *,
            alpha, beta, bank_mu, iterations, method) -> JSBSimTrim:
    commands = np.array([fdm[f"{JSBSIM_COMMANDS[0]}[0]"] if fdm.get_propulsion().get_num_engines() else 0.0]
                        + [fdm[c] for c in JSBSIM_COMMANDS[1:]])
    u = amap.from_positions([rd.throttle], rd.positions_rad.reshape(1, 3))[0]
    R, v, w = state
    roll, pitch, _ = R_to_euler(R)
    x = make_state(np.zeros(3), v, R, w)
    return JSBSimTrim(airspeed_m_s=airspeed, flight_path_rad=gamma, turn_rate_rad_s=turn_rate, altitude_m=altitude,
                      heading_rad=heading, alpha=float(alpha), beta=float(beta), bank_mu=float(bank_mu),
                      roll=float(roll), pitch=float(pitch), commands=commands, u=u, x=x,
                      accel_residual_m_s2=rd.accel_body_m_s2, angular_residual_rad_s2=rd.omega_dot_rad_s2,
                      rpm=rd.rpm, iterations=iterations, method=method)


def jsbsim_simple_trim(fdm_or_bridge, airspeed_m_s: float, *, flight_path_rad: float = 0.0,
                       altitude_m: float = DEFAULT_ALTITUDE_M, latitude_deg: float = DEFAULT_LATITUDE_DEG,
                       longitude_deg: float = DEFAULT_LONGITUDE_DEG,
                       actuator_map: JSBSimActuatorMap | None = None) -> JSBSimTrim:
    """JSBSim's own full trim (``simulation/do_simple_trim = 1``, FGTrim) of straight flight at
    airspeed V and flight path γ, reported like :func:`trim_jsbsim` (JSBSim trims the elevator
    through ``fcs/pitch-trim-cmd-norm``; the applied positions are what ``u`` holds). Raises
    :class:`SolverError` when FGTrim fails."""
    fdm, amap = _fdm_and_map(fdm_or_bridge, actuator_map)
    _ensure_running(fdm)
    fdm["forces/hold-down"] = 0.0
    R, v, w = air_state(airspeed_m_s, 0.0, 0.0, flight_path_rad=flight_path_rad)
    set_flight(fdm, R_bn=R, v_ned_m_s=v, omega_body_rad_s=w, commands=[0.6, 0.0, 0.0, 0.0], altitude_m=altitude_m,
               latitude_deg=latitude_deg, longitude_deg=longitude_deg)
    fdm["ic/vt-fps"] = airspeed_m_s / FT_M
    fdm["ic/gamma-rad"] = flight_path_rad
    import jsbsim

    with quiet() as said:
        try:
            fdm.run_ic()
            fdm["simulation/do_simple_trim"] = 1
        except (jsbsim.TrimFailureError, RuntimeError) as exc:
            raise SolverError(f"JSBSim's own trim (do_simple_trim) failed at {airspeed_m_s:g} m/s: "
                              f"{str(exc).strip() or said.last_lines()}") from None
    rd = read_flight(fdm, amap.position_properties)
    gamma = fdm["flight-path/gamma-rad"]
    R = euler_to_R(fdm["attitude/phi-rad"], fdm["attitude/theta-rad"], fdm["attitude/psi-rad"])
    v = np.array([fdm["velocities/v-north-fps"], fdm["velocities/v-east-fps"], fdm["velocities/v-down-fps"]]) * FT_M
    w = np.array([fdm["velocities/p-rad_sec"], fdm["velocities/q-rad_sec"], fdm["velocities/r-rad_sec"]])
    # wind-axis bank: the roll of the wind frame about the velocity (R_wn = R_bn C_wb^T)
    R_wn = R @ np.array(body_to_wind_expr(rd.alpha, rd.beta), dtype=float).T
    bank = math.atan2(R_wn[2, 1], R_wn[2, 2])
    # FGTrim moves the elevator through fcs/pitch-trim-cmd-norm: fold every trim input into its
    # command (from the next step on), so that the FDM is left on the plain commands a bridge drives
    for cmd, trim_cmd in zip(JSBSIM_COMMANDS[1:], ("fcs/pitch-trim-cmd-norm", "fcs/roll-trim-cmd-norm",
                                                  "fcs/yaw-trim-cmd-norm")):
        fdm[cmd] = max(-1.0, min(1.0, fdm[cmd] + fdm[trim_cmd]))
        fdm[trim_cmd] = 0.0
    return _result(fdm, amap, rd, (R, v, w), rd.airspeed_m_s, gamma, 0.0, altitude_m, 0.0, alpha=rd.alpha,
                   beta=rd.beta, bank_mu=bank, iterations=0, method="jsbsim")
