"""Vehicle-fitted PX4 parameters from the aircraft model (docs/px4_baseline.md, "Gains").

What a PX4 user sets up per airframe — airspeeds, trims, the rate-loop gains, the climb and
sink performance TECS assumes — is derived here from the one dynamics model, so that the
baseline is tuned as well as a careful user would tune it, on every aircraft:

* **Rate loops.** At the level trim at FW_AIRSPD_TRIM the linearised model
  (:func:`fwctl.model.trim.linearize`) gives, per axis, the aerodynamic damping
  a = ∂ω̇/∂ω (1/s, negative; L_p, M_q, N_r) and the control power b = ∂ω̇/∂c (rad/s² per unit
  normalised command c, through the aircraft's PX4 actuator map). With the single-axis model
  ω̇ = a ω + b c and PX4's law c = FF ω_sp + P (ω_sp − ω) + I ∫e:

  - FW_xR_FF = −a/b: the command that holds a steady rate ω_sp against the damping;
  - FW_xR_P = (1/τ + a)/b: places the closed-loop pole at −1/τ (a first-order rate response
    with time constant τ, ``rate_time_constant_s``); where the airframe's own damping is faster
    than 1/τ already (|a| > 1/τ, e.g. the Aerosonde's roll), P = 0.2 |a|/b, a pole 20 % faster
    than the open loop's, so that the loop still rejects disturbances;
  - FW_xR_I = FW_xR_P/(5 τ) (roll and pitch): integral time 5 τ, which trims out the steady
    error without moving the dominant pole much (PX4's default ratio I/P = 2 1/s is the same
    for τ = 0.1 s).

  The yaw loop uses 3 τ (it coordinates the turn rather than tracking a rate command) and no
  integrator: FW_YR_I = 0 (inside PX4's range [0, 10]). Its setpoint is the coordinated-turn
  rate g tan φ cos θ / V, a kinematic rate that no attitude loop above it closes: an integrator
  drives the measured yaw rate onto it exactly, whatever sideslip that takes, so at low
  frequency the rudder cancels the airframe's weathercock stability and a sideslip decays only
  as slowly as the side force lets it. Linearised in level flight with the fitted loops, the
  integrator adds a lateral pole of 73 s time constant on the J-3 Cub at 22 m/s (32 s on the
  Aerosonde at 22 m/s, 31 s on the C172 at cruise); what winds it up (turbulence, or an unmet
  pitch demand in a bank, which the Euler-rate transformation turns into a yaw-rate demand)
  then holds the rudder deflected at 15-20 deg of sideslip: with the J-3 Cub's sideslip drag (C_D_beta2 = 3.5)
  a loss of airspeed at full throttle and, in 10 m/s wind with moderate turbulence, its
  departure. Without it the slowest lateral pole is under 4 s on every shipped aircraft and the
  Dutch roll keeps its damping; FW_YR_FF = −a/b already holds a rate command without steady
  error on the design model, and TRIM_YAW, FW_DTRIM_Y_* trim the rudder.

  τ defaults to 0.1 s: four times the 100 Hz loop's 10 ms plus the actuator lag, and a quarter
  of the attitude loops' FW_R_TC / FW_P_TC = 0.4 s, so the cascade stays separated.
* **Trims.** TRIM_ROLL/PITCH/YAW and FW_THR_TRIM are the level trim at FW_AIRSPD_TRIM;
  FW_DTRIM_*_VMIN/VMAX and FW_THR_ASPD_MIN/MAX the increments and throttles at FW_AIRSPD_MIN /
  FW_AIRSPD_MAX on the straight line through the trims halfway there (PX4 interpolates them
  linearly over the airspeed; the envelope's ends themselves may not trim); FW_PSP_OFF the trim
  pitch. The increments are clipped to PX4's range ±0.5 (:data:`~fwctl.control.px4.params.RANGES`,
  which QGroundControl's parameter editor checks): being extrapolations they can go further (the
  Aerosonde's and the J-3 Cub's FW_DTRIM_P_VMIN, 0.56 and 0.62); near FW_AIRSPD_MIN the pitch-rate
  integrator (FW_PR_IMAX 0.4) then trims out the rest, as on a PX4 airframe set up to the bound.
* **Performance.** FW_T_CLMB_MAX and FW_T_SINK_MIN follow from the throttle needed per m/s of
  climb at the trim airspeed (trims at ±1 m/s), extrapolated to FW_THR_MAX / FW_THR_MIN;
  FW_T_SINK_MAX, FW_T_CLMB_R_SP, FW_T_SINK_R_SP and FW_R_LIM respect the aircraft's envelope;
  FW_AIRSPD_STALL is √(2 m g / (ρ S C_L,max)) with C_L,max = C_L0 + C_Lα α_stall.
* **NPFG_ROLL_TC** = FW_R_TC + τ: the roll response NPFG's period bound assumes.

Any other fitted value outside PX4's range (an envelope's bank limit below FW_R_LIM's 35 deg, a
rate gain above 10, ...) is a ConfigError naming the aircraft: PX4 cannot be set up so.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from fwctl.aircraft import Aircraft
from fwctl.control.px4.params import RANGES, Px4Params
from fwctl.errors import ConfigError, FwctlError
from fwctl.model.layout import INPUT
from fwctl.model.trim import MINIMAL_STATES, TrimResult, linearize, trim

DEFAULT_RATE_TIME_CONSTANT_S = 0.1
YAW_TIME_CONSTANT_FACTOR = 3.0
"""The yaw loop is designed 3 times slower than roll and pitch: it coordinates the turn and damps
the Dutch roll; asked for 0.1 s, a weak rudder (the J-3 Cub's) needs gains that, with the
airspeed scaling below trim, destabilise the lateral modes."""
AXES = (("roll", "p", "RR"), ("pitch", "q", "PR"), ("yaw", "r", "YR"))


@dataclass(frozen=True)
class AxisDesign:
    """One rate loop's design: damping a (1/s), control power b (rad/s² per unit command), the
    time constant τ (s) and the PX4 gains that place the pole at −1/τ."""

    axis: str
    damping_1_s: float
    control_power: float
    time_constant_s: float
    P: float
    I: float
    FF: float


def controls_jacobian(aircraft: Aircraft) -> np.ndarray:
    """∂(internal inputs)/∂(normalised PX4 controls): (4 inputs, 4 controls roll, pitch, yaw,
    throttle), through the aircraft's PX4 actuator map (linear within the limits)."""
    amap = aircraft.actuator_map.px4
    return amap.from_controls(np.eye(4), aircraft.actuators).T


def rate_loop_design(aircraft: Aircraft, tr: TrimResult, *,
                     rate_time_constant_s: float = DEFAULT_RATE_TIME_CONSTANT_S) -> dict[str, AxisDesign]:
    """The per-axis rate-loop design at the straight trim ``tr`` (module docstring)."""
    if not rate_time_constant_s > 0:
        raise ConfigError(f"rate-loop time constant must be positive, got {rate_time_constant_s!r} s")
    A, B = linearize(aircraft, tr)
    Jc = controls_jacobian(aircraft)
    out = {}
    for k, (axis, rate, _) in enumerate(AXES):
        i = MINIMAL_STATES.index(rate)
        tau_axis = rate_time_constant_s * YAW_TIME_CONSTANT_FACTOR if axis == "yaw" else rate_time_constant_s
        a = float(A[i, i])
        b = float(B[i, :] @ Jc[:, k])
        if abs(b) < 1e-9:  # no actuator on this axis (a flying wing's yaw)
            out[axis] = AxisDesign(axis, a, 0.0, tau_axis, 0.0, 0.0, 0.0)
            continue
        if b < 0:
            raise ConfigError(f"{aircraft.name}: a positive PX4 {axis} command gives a negative {axis} "
                              "acceleration: check the [actuator_map.px4] signs")
        # pole at -1/τ; where the airframe's own damping is faster already, keep 20 % more than it
        P = max((1.0 / tau_axis + a) / b, 0.2 * abs(a) / b)
        tau = 1.0 / (b * P - a)
        integral = 0.0 if axis == "yaw" else P / (5.0 * tau_axis)  # no yaw integrator (module docstring)
        out[axis] = AxisDesign(axis, a, b, tau, P, integral, -a / b)
    return out


def _trim_or_none(aircraft: Aircraft, V: float, climb: float = 0.0) -> TrimResult | None:
    try:
        tr = trim(aircraft, V, climb_rate_m_s=climb)
    except FwctlError:
        return None
    return tr if tr.feasible else None


def trim_airspeed(aircraft: Aircraft) -> float:
    """The airframe's trim (cruise) airspeed: the envelope's cruise airspeed, else mid-envelope."""
    env = aircraft.envelope
    V = env.cruise_airspeed_m_s
    if not (env.airspeed_min_m_s <= V <= env.airspeed_max_m_s and V > 0):
        V = 0.5 * (env.airspeed_min_m_s + env.airspeed_max_m_s)
    return float(V)


def stall_airspeed(aircraft: Aircraft) -> float:
    """√(2 m g / (ρ S C_L,max)), C_L,max = C_L0 + C_Lα α_stall (m/s)."""
    a, env = aircraft.aero, aircraft.envelope
    cl_max = a.C_L_0 + a.C_L_alpha * math.radians(env.alpha_stall_deg)
    if cl_max <= 0:
        return 0.7 * env.airspeed_min_m_s
    return math.sqrt(2 * aircraft.mass.mass_kg * aircraft.environment.gravity_m_s2
                     / (aircraft.environment.rho_kg_m3 * aircraft.geometry.wing_area_m2 * cl_max))


def fitted_params(aircraft: Aircraft, *, base: Px4Params | None = None,
                  rate_time_constant_s: float = DEFAULT_RATE_TIME_CONSTANT_S) -> Px4Params:
    """PX4's defaults (or ``base``) with the vehicle-specific parameters derived from ``aircraft``
    (module docstring)."""
    p = base or Px4Params()
    env, act = aircraft.envelope, aircraft.actuators
    V = trim_airspeed(aircraft)
    tr = trim(aircraft, V).require_feasible()
    amap = aircraft.actuator_map.px4
    i_t = INPUT.index("delta_t")
    c_trim = amap.to_controls(tr.u, act)[0]
    v = dict(FW_AIRSPD_TRIM=V, FW_AIRSPD_MIN=env.airspeed_min_m_s, FW_AIRSPD_MAX=env.airspeed_max_m_s,
             FW_AIRSPD_STALL=min(stall_airspeed(aircraft), 0.95 * env.airspeed_min_m_s),
             FW_THR_MIN=act.throttle_min, FW_THR_MAX=act.throttle_max,
             FW_THR_TRIM=float(tr.u[i_t]), TRIM_ROLL=float(c_trim[0]), TRIM_PITCH=float(c_trim[1]),
             TRIM_YAW=float(c_trim[2]) if aircraft.has_rudder else 0.0,
             FW_PSP_OFF=math.degrees(float(tr.euler[1])),
             FW_R_LIM=min(p.FW_R_LIM, env.bank_max_deg))
    # PX4 interpolates the trims linearly from FW_AIRSPD_TRIM to FW_AIRSPD_MIN / _MAX: the values at
    # the ends are extrapolated through the trims halfway there (the envelope's ends may not trim)
    for tag, Vx, thr_key in (("VMIN", env.airspeed_min_m_s, "FW_THR_ASPD_MIN"),
                             ("VMAX", env.airspeed_max_m_s, "FW_THR_ASPD_MAX")):
        if abs(Vx - V) < 1e-6:
            continue
        tx = _trim_or_none(aircraft, 0.5 * (V + Vx))
        if tx is None:
            continue
        c = amap.to_controls(tx.u, act)[0]
        for k, axis in ((0, "R"), (1, "P"), (2, "Y")):
            inc = 2.0 * float(c[k] - c_trim[k]) if k < 2 or aircraft.has_rudder else 0.0
            r = RANGES[f"FW_DTRIM_{axis}_{tag}"]  # clipped to PX4's range (module docstring)
            v[f"FW_DTRIM_{axis}_{tag}"] = min(max(inc, r.min), r.max)
        v[thr_key] = min(max(float(tr.u[i_t]) + 2.0 * float(tx.u[i_t] - tr.u[i_t]), 1e-3), 1.0)
    up, down = _trim_or_none(aircraft, V, 1.0), _trim_or_none(aircraft, V, -1.0)
    if up is not None and down is not None:
        slope = 0.5 * float(up.u[i_t] - down.u[i_t])  # throttle per m/s of climb
        if slope > 1e-6:
            v["FW_T_CLMB_MAX"] = min(max((act.throttle_max - tr.u[i_t]) / slope, 1.0), 15.0)
            v["FW_T_SINK_MIN"] = min(max((tr.u[i_t] - act.throttle_min) / slope, 1.0), 5.0)
    v["FW_T_SINK_MAX"] = env.sink_rate_max_m_s
    v["FW_T_CLMB_R_SP"] = min(p.FW_T_CLMB_R_SP, env.climb_rate_max_m_s, v.get("FW_T_CLMB_MAX", p.FW_T_CLMB_MAX))
    v["FW_T_SINK_R_SP"] = min(p.FW_T_SINK_R_SP, env.sink_rate_max_m_s)
    design = rate_loop_design(aircraft, tr, rate_time_constant_s=rate_time_constant_s)
    for axis, _, tag in AXES:
        d = design[axis]
        v[f"FW_{tag}_P"], v[f"FW_{tag}_I"], v[f"FW_{tag}_FF"] = d.P, d.I, d.FF
    v["NPFG_ROLL_TC"] = p.FW_R_TC + rate_time_constant_s
    try:
        return dataclasses.replace(p, **{k: float(x) for k, x in v.items()})
    except ConfigError as exc:
        raise ConfigError(f"{aircraft.name}: the PX4 parameters fitted to this aircraft: {exc.message}") from None
