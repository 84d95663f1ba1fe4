"""Synthetic identification flights: the plant model flown through excitation manoeuvres.

Not the NMPC closed loop of ``fwctl sim``: a small, self-contained flight for validating the
identification. From a trim (:func:`fwctl.model.trim.trim`) the plant
(RK4 over the one dynamics core, with actuator lag) is integrated with

* excitation offsets (:mod:`fwctl.sim.excitation`) added to the trim inputs,
* a simple stabilising feedback (PD on roll and pitch through aileron and elevator, a yaw
  damper on the rudder, proportional airspeed hold on the throttle) so that the aircraft stays
  near trim for minutes; the roll reference alternates between gentle left and right banks so
  that the heading (and the wind relative to the body) changes,
* a mean wind plus Dryden turbulence (:class:`fwctl.sim.environment.DrydenTurbulence`),
* sensor noise and biases (:class:`fwctl.sim.sensors.SensorModel`),
* first-order actuator lag (the aircraft's ``surface_time_constant_s`` and
  ``throttle_time_constant_s``): the control loop runs at ``rate_hz`` with commands held over
  a sample, and the plant and the actuator states are integrated together by RK4 over
  ``substeps`` sub-steps (the dynamics are :func:`fwctl.model.dynamics.ode_function`, the one
  core). The recorded inputs are the actual surface positions at the samples (as a surface
  position feedback would log them), so they are continuous in time like real servo outputs.

The recorded sensor view is what a real log would hold: attitude quaternion, gyro,
accelerometer specific force (body FRD), position/velocity (NED), airspeed magnitude, the WIND
ESTIMATE (the mean wind, never the true turbulent wind), air density and the inputs the plant
received (internal deflections). :meth:`SyntheticFlight.write_mcap` writes them as the
:data:`fwctl.io.topics.SENSORS` topic, the layout ``fwctl sysid`` reads from sim MCAPs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fwctl.aircraft import Aircraft
from fwctl.io import topics
from fwctl.io.mcap import ArtifactWriter, write_rows
import functools

import casadi as ca

from fwctl.model.dynamics import NP, forces_function, ode_function
from fwctl.model.layout import INPUT, STATE, orthonormalize, rotation_from_state
from fwctl.model.rotation import R_to_euler, R_to_quat
from fwctl.model.trim import trim
from fwctl.sim.environment import DrydenTurbulence
from fwctl.sim.excitation import Excitation, Maneuver3211, Multisine, orthogonal_multisines
from fwctl.sim.sensors import SensorModel


@dataclass
class SyntheticFlight:
    """A simulated flight: truth and the noisy sensor record, sampled at ``rate_hz``.

    ``sensors`` maps every field of :data:`fwctl.io.topics.SENSORS_FIELDS` to an (n,) array;
    ``x`` (n, 18) / ``u`` (n, 4) / ``wind_true`` (n, 3, NED m/s) are the plant truth.
    """

    aircraft: Aircraft
    t_s: np.ndarray
    x: np.ndarray
    u: np.ndarray
    wind_true: np.ndarray
    wind_mean: np.ndarray
    sensors: dict[str, np.ndarray]
    rate_hz: float
    info: dict = field(default_factory=dict)

    def sensor_matrix(self) -> np.ndarray:
        return np.column_stack([self.sensors[f] for f in topics.SENSORS_FIELDS])

    def write_mcap(self, path) -> None:
        """Write the sensor record (SENSORS topic) and the truth (STATE, INPUT, WIND) as MCAP."""
        from fwctl.aircraft import aircraft_to_toml

        with ArtifactWriter(str(path), kind="sim", metadata={"aircraft": self.aircraft.name,
                                                            "generator": "sysid.synthetic"}) as w:
            write_rows(w, topics.SENSORS, topics.SENSORS_SCHEMA, topics.SENSORS_FIELDS, self.t_s,
                       self.sensor_matrix())
            write_rows(w, topics.INPUT, topics.INPUT_SCHEMA, topics.INPUT_FIELDS, self.t_s, self.u)
            est = np.column_stack([self.sensors["wind_n_m_s"], self.sensors["wind_e_m_s"],
                                   self.sensors["wind_d_m_s"]])
            write_rows(w, topics.WIND, topics.WIND_SCHEMA, topics.WIND_FIELDS, self.t_s,
                       np.column_stack([self.wind_true, est]))
            write_rows(w, topics.STATE, topics.STATE_SCHEMA, topics.STATE_FIELDS, self.t_s,
                       self.state_rows())
            w.attach(topics.ATTACHMENT_AIRCRAFT, aircraft_to_toml(self.aircraft).encode(), "application/toml")

    def state_rows(self) -> np.ndarray:
        """Rows of :data:`fwctl.io.topics.STATE_FIELDS` from the truth."""
        out = forces_function().map(len(self.t_s))(self.x.T, self.u.T, self.wind_true.T,
                                                   self.aircraft.param_vector())
        sf = np.asarray(out[2]).T
        wdot = np.asarray(out[3]).T
        va, al, be = (np.asarray(out[k]).ravel() for k in (4, 5, 6))
        R = rotation_from_state(self.x)
        q = np.array([R_to_quat(r) for r in R])
        eul = np.array([R_to_euler(r) for r in R])
        return np.column_stack([self.x[:, STATE.slice("p")], self.x[:, STATE.slice("v")], q,
                                self.x[:, STATE.slice("omega")], va, al, be, eul, sf, wdot])


@functools.lru_cache(maxsize=None)
def plant_step_function(substeps: int) -> ca.Function:
    """``(x, u_act, u_cmd, wind, params, tau(4), h) -> (x_next, u_act_next)``: RK4 of the plant
    with a first-order actuator lag τ u̇ = u_cmd − u (τ > 0 per channel), ``substeps`` steps."""
    f = ode_function()
    x, ua, uc = ca.SX.sym("x", STATE.size), ca.SX.sym("u_act", INPUT.size), ca.SX.sym("u_cmd", INPUT.size)
    w, p, tau, h = ca.SX.sym("wind", 3), ca.SX.sym("params", NP), ca.SX.sym("tau", INPUT.size), ca.SX.sym("h")
    dt = h / substeps

    def rhs(xx, uu):
        return f(xx, uu, w, p), (uc - uu) / tau

    xk, uk = x, ua
    for _ in range(substeps):
        k1x, k1u = rhs(xk, uk)
        k2x, k2u = rhs(xk + dt / 2 * k1x, uk + dt / 2 * k1u)
        k3x, k3u = rhs(xk + dt / 2 * k2x, uk + dt / 2 * k2u)
        k4x, k4u = rhs(xk + dt * k3x, uk + dt * k3u)
        xk = xk + dt / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        uk = uk + dt / 6 * (k1u + 2 * k2u + 2 * k3u + k4u)
    return ca.Function(f"sysid_plant_step_{substeps}", [x, ua, uc, w, p, tau, h], [xk, uk])


def default_excitation(aircraft: Aircraft, duration_s: float, *, amplitude_scale: float = 1.0,
                       start_s: float = 2.0, high_band_ratio: float = 0.8,
                       high_band_max_hz: float = 3.2, high_band_step: int = 3) -> Excitation:
    """Multi-axis excitation for ``duration_s`` seconds: orthogonal Schroeder multisines on
    elevator, aileron, rudder (if present) and throttle in 0.15–1.6 Hz (30 s period, repeated),
    an elevator-only multisine on every third harmonic from 1.6 to ``high_band_max_hz`` (3.2 Hz;
    peak ``high_band_ratio`` × the elevator's; the identification uses the lines up to 2.5 Hz),
    plus 3-2-1-1 manoeuvres on every surface every 10 s for broadband content.

    Peak amplitudes scale with the aircraft's control power so that α/β swing by a few degrees.
    """
    a = aircraft.aero
    # peak deflection that moves the trim alpha by ~2.5 deg (elevator) and gives ~40 deg/s roll rate
    # (at least 3 deg: with weak static stability the pitch feedback, not C_m_alpha, sets the α swing)
    de = min(max(math.radians(4.0) * abs(a.C_m_alpha) / max(abs(a.C_m_delta_e), 1e-6), math.radians(3.0)),
             math.radians(8.0))
    da = min(math.radians(3.5) * abs(a.C_l_p) / max(abs(a.C_l_delta_a), 1e-6), math.radians(10.0))
    dr = min(math.radians(5.0) * abs(a.C_n_beta) / max(abs(a.C_n_delta_r), 1e-6), math.radians(12.0)) \
        if aircraft.has_rudder and a.C_n_delta_r != 0 else 0.0
    chans = {"delta_e": de, "delta_a": da, "delta_t": 0.12}
    if dr > 0:
        chans["delta_r"] = dr
    chans = {k: v * amplitude_scale for k, v in chans.items()}
    period = 30.0
    reps = max(1, int((duration_s - start_s) // period))
    f_max = 1.6
    sig = orthogonal_multisines(chans, start_s=start_s, period_s=period, repeats=reps,
                                f_min_hz=0.15, f_max_hz=f_max)
    # elevator alone on every third harmonic above the shared band (up to 3.2 Hz): there the α
    # response rolls off while q̂ and δe do not, which separates C_L_delta_e, C_m_q and C_m_delta_e
    # from the α terms; still orthogonal to the other channels (no shared harmonic)
    ks = tuple(range(math.floor(f_max * period) + 2, math.floor(high_band_max_hz * period) + 1, high_band_step))
    hi = Multisine("delta_e", tuple(k / period for k in ks), tuple([1.0] * len(ks)), start_s, period * reps)
    grid = np.linspace(0.0, period, 6000, endpoint=False)
    peak = max(abs(hi.value(start_s + s)) for s in grid)
    amp = high_band_ratio * chans["delta_e"] / peak
    sig = sig + Multisine("delta_e", hi.frequencies_hz, tuple([amp] * len(ks)), start_s, period * reps)
    t = start_s + 1.0
    k = 0
    surfaces = [c for c in ("delta_e", "delta_a", "delta_r") if c in chans]
    while t + 3.0 < duration_s:
        c = surfaces[k % len(surfaces)]
        sig = sig + Maneuver3211(c, 0.6 * chans[c], t, 0.25 if c == "delta_e" else 0.4)
        t += 10.0
        k += 1
    return sig


def campaign_airspeeds(aircraft: Aircraft, n: int = 3) -> tuple[float, ...]:
    """``n`` trim airspeeds for an identification campaign (m/s, rounded to 0.5), evenly spaced
    from halfway between the minimum and cruise to 60 % of the way from cruise to the maximum
    (cruise among them when ``n`` is odd)."""
    env = aircraft.envelope
    vc = env.cruise_airspeed_m_s or 0.5 * (env.airspeed_min_m_s + env.airspeed_max_m_s)
    lo = vc - 0.5 * (vc - env.airspeed_min_m_s)
    hi = vc + 0.6 * (env.airspeed_max_m_s - vc)
    if n <= 1:
        return (vc,)
    half = (n - 1) / 2
    speeds = [vc + (lo - vc) * (half - i) / half if i < half else vc + (hi - vc) * (i - half) / half
              for i in range(n)]
    return tuple(round(2 * v) / 2 for v in speeds)


def fly_campaign(aircraft: Aircraft, *, duration_s: float = 300.0, airspeeds=None, n_airspeeds: int = 3,
                 amplitude_scale: float = 2.5, seed: int = 0, **fly_options) -> list[SyntheticFlight]:
    """An identification campaign: the same excitation (:func:`default_excitation`) flown at
    several trim airspeeds (default :func:`campaign_airspeeds`), one flight of ``duration_s``
    each, seeds ``seed``, ``seed + 1000``, ... — what a real campaign does to gather 15–25 min of
    manoeuvres over the envelope instead of one very long flight at a single trim. Identified
    together (``identify([...])``) every period of every flight is one window of the periodic
    estimator. The deflections are scaled by min(1, (V_cruise / V)²) so that the load-factor
    excursions above cruise stay those of the cruise flight."""
    speeds = tuple(airspeeds) if airspeeds is not None else campaign_airspeeds(aircraft, n_airspeeds)
    vc = aircraft.envelope.cruise_airspeed_m_s or speeds[len(speeds) // 2]
    out = []
    for i, v in enumerate(speeds):
        scale = amplitude_scale * min(1.0, (vc / v) ** 2)
        out.append(fly(aircraft, duration_s=duration_s, airspeed_m_s=v, seed=seed + 1000 * i,
                       excitation=default_excitation(aircraft, duration_s, amplitude_scale=scale), **fly_options))
    return out


def fly(aircraft: Aircraft, *, duration_s: float = 180.0, airspeed_m_s: float | None = None,
        excitation: Excitation | None = None, wind_ned=(3.0, -2.0, 0.0), turbulence: str | None = "light",
        sensors: SensorModel | None = None, rate_hz: float = 100.0, substeps: int = 4,
        seed: int = 0, bank_deg: float = 15.0, bank_period_s: float = 60.0,
        rho_kg_m3: float | None = None) -> SyntheticFlight:
    """Fly ``aircraft`` for ``duration_s`` seconds (module docstring); reproducible by ``seed``."""
    va_ref = airspeed_m_s or aircraft.envelope.cruise_airspeed_m_s or 0.5 * (
        aircraft.envelope.airspeed_min_m_s + aircraft.envelope.airspeed_max_m_s)
    tr = trim(aircraft, va_ref).require_feasible()
    step = plant_step_function(substeps)
    params = aircraft.param_vector()
    act = aircraft.actuators
    tau = np.array([max(act.throttle_time_constant_s, 1e-3)] + [max(act.surface_time_constant_s, 1e-3)] * 3)
    wind_mean = np.asarray(wind_ned, dtype=float)
    dryden = DrydenTurbulence(turbulence, seed=seed, airspeed_m_s=va_ref) if turbulence else None
    sens = sensors if sensors is not None else SensorModel(seed=seed + 1, sample_rate_hz=rate_hz)
    exc = excitation if excitation is not None else default_excitation(aircraft, duration_s)
    rho = aircraft.environment.rho_kg_m3 if rho_kg_m3 is None else rho_kg_m3
    dt = 1.0 / rate_hz
    n = int(round(duration_s * rate_hz))
    lo, hi = aircraft.input_lower, aircraft.input_upper

    # initial state: trim attitude and air-relative velocity, flown in the mean wind
    x = tr.x.copy()
    x[STATE.slice("v")] = x[STATE.slice("v")] + wind_mean
    theta_ref = float(tr.euler[1])
    i_t, i_e, i_a, i_r = (INPUT.index(c) for c in ("delta_t", "delta_e", "delta_a", "delta_r"))
    # feedback gains in rad of surface per rad (per rad/s) of attitude (rate) error
    k_th, k_q = 0.8, 0.15
    k_ph, k_p = 0.5, 0.08
    k_r = 0.25 if aircraft.has_rudder else 0.0
    k_v = 0.05

    xs = np.empty((n, STATE.size))
    us = np.empty((n, INPUT.size))
    ws = np.empty((n, 3))
    va = va_ref
    u_act = tr.u.copy()
    u_exc = tr.u + exc.sample(np.arange(n) * dt)  # trim plus excitation at every control step
    for k in range(n):
        t = k * dt
        R = rotation_from_state(x)
        gust = dryden.wind_ned(t, x[STATE.slice("p")], va, R) if dryden is not None else np.zeros(3)
        w = wind_mean + gust
        roll, pitch, _ = R_to_euler(R)
        om = x[STATE.slice("omega")]
        va_vec = R.T @ (x[STATE.slice("v")] - w)
        va = float(np.linalg.norm(va_vec))
        phi_ref = math.radians(bank_deg) * math.tanh(3.0 * math.sin(2 * math.pi * t / bank_period_s))
        u = u_exc[k].copy()
        u[i_e] += k_th * (pitch - theta_ref) + k_q * om[1]
        u[i_a] += -k_ph * (roll - phi_ref) - k_p * om[0]
        u[i_r] += k_r * om[2] * (1.0 if aircraft.aero.C_n_delta_r < 0 else -1.0)
        u[i_t] += k_v * (va_ref - va)
        u = np.clip(u, lo, hi)
        xs[k], us[k], ws[k] = x, u_act, w
        xn, un = step(x, u_act, u, w, params, tau, dt)
        x = orthonormalize(np.asarray(xn).ravel())
        u_act = np.asarray(un).ravel()
        if dryden is not None:
            dryden.step(dt, va)
        if not np.all(np.isfinite(x)):
            raise FloatingPointError(f"synthetic flight diverged at t = {t:.2f} s")

    t_s = np.arange(n) * dt
    out = forces_function().map(n)(xs.T, us.T, ws.T, aircraft.param_vector())
    sf = np.asarray(out[2]).T
    airspeed = np.asarray(out[4]).ravel()
    R_all = rotation_from_state(xs)
    rows = {f: np.empty(n) for f in topics.SENSORS_FIELDS}
    for k in range(n):
        m = sens.measure({
            "q_wxyz": R_to_quat(R_all[k]), "omega_body": xs[k, STATE.slice("omega")],
            "specific_force_body": sf[k], "p_ned": xs[k, STATE.slice("p")], "v_ned": xs[k, STATE.slice("v")],
            "airspeed": airspeed[k], "wind_est_ned": wind_mean, "rho": rho, "inputs": us[k]})
        for f, v in m.items():
            rows[f][k] = v
    return SyntheticFlight(aircraft=aircraft, t_s=t_s, x=xs, u=us, wind_true=ws, wind_mean=wind_mean,
                           sensors=rows, rate_hz=rate_hz,
                           info={"trim_airspeed_m_s": va_ref, "turbulence": turbulence or "none",
                                 "seed": seed, "duration_s": duration_s})
