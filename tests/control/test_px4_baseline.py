"""The PX4-style baseline's pieces against their definitions: NPFG's lateral acceleration on a
straight line and on a circle (closed forms of the law), its excess-wind handling, TECS's energy
rate distribution, the rate loops' designed step response, and the parameter sources."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from fwctl.aircraft import load_aircraft
from fwctl.control.px4.airspeed import AirspeedSetpoint
from fwctl.control.px4.attitude import AttitudeController, RateController
from fwctl.control.px4.gains import AXES, controls_jacobian, fitted_params, rate_loop_design, trim_airspeed
from fwctl.control.px4.npfg import G, Npfg
from fwctl.control.px4.params import (RANGES, Px4Params, load_px4_params, parse_qgc_params, range_error,
                                      read_qgc_params)
from fwctl.control.px4.tecs import Tecs
from fwctl.errors import ConfigError
from fwctl.model.trim import MINIMAL_STATES, linearize, trim

V = 20.0


def _npfg(**kw):
    return Npfg(Px4Params(FW_AIRSPD_MAX=25.0, FW_AIRSPD_MIN=12.0, FW_AIRSPD_TRIM=V, **kw))


# --- NPFG --------------------------------------------------------------------------------------

@pytest.mark.parametrize("e", [5.0, 30.0, 90.0, -40.0])
def test_npfg_straight_line_offset_turns_back_with_the_law_s_bearing(e):
    """North-bound line, aircraft e m to the right (east) heading north in still air: the bearing
    leans back by the look-ahead angle θ = π/2 (|e|/e_b − 1)², e_b = V ζ P, and the command is
    a = −sign(e) (4πζ/P) V cos θ (turn towards the line)."""
    g = _npfg()
    out = g.evaluate((0.0, e), (V, 0.0), (0.0, 0.0), (0.0, 0.0), (1.0, 0.0), 0.0, airspeed_nom=V, airspeed_max=25.0)
    P, zeta = 10.0, 0.7
    e_b = V * zeta * P
    theta = 0.5 * math.pi * (min(abs(e) / e_b, 1.0) - 1.0) ** 2
    assert out.period == pytest.approx(P)
    assert out.track_error == pytest.approx(e)
    assert out.track_error_bound == pytest.approx(e_b)
    assert out.lateral_accel == pytest.approx(-math.copysign(1.0, e) * 4 * math.pi * zeta / P * V * math.cos(theta),
                                              rel=1e-9)
    assert np.allclose(out.bearing, [math.sin(theta), -math.copysign(1.0, e) * math.cos(theta)])


def test_npfg_on_a_straight_line_flying_its_crab_commands_nothing():
    """On track with the wind-triangle heading (crab into a crosswind) there is nothing to correct."""
    w = 6.0  # from the west, towards east: crosswind on a north-bound line
    air = np.array([math.sqrt(V**2 - w**2), -w])
    out = _npfg().evaluate((100.0, 0.0), air + [0.0, w], (0.0, w), (100.0, 0.0), (1.0, 0.0), 0.0,
                           airspeed_nom=V, airspeed_max=25.0)
    assert out.lateral_accel == pytest.approx(0.0, abs=1e-9)
    assert out.airspeed_ref == pytest.approx(V)


@pytest.mark.parametrize("R", [80.0, 150.0])
def test_npfg_circle_on_track_commands_the_centripetal_acceleration(R):
    """Clockwise circle of radius R, on track at its northernmost point, heading east: still air
    a = V²/R; a tailwind w along the tangent: a = (V + w)²/R (ground path's centripetal
    acceleration); a crosswind w across it (crab, ground speed √(V² − w²)): a = V √(V² − w²)/R,
    the air-relative turn rate matching the course rate."""
    g = _npfg()
    kappa = 1.0 / R
    pos, t = (R, 0.0), (0.0, 1.0)  # centre at the origin; moving east at the north point = clockwise
    out = g.evaluate(pos, (0.0, V), (0.0, 0.0), pos, t, kappa, airspeed_nom=V, airspeed_max=25.0)
    assert out.lateral_accel == pytest.approx(V**2 / R, rel=1e-9)
    assert out.track_proximity == pytest.approx(1.0)
    w = 5.0
    out = g.evaluate(pos, (0.0, V + w), (0.0, w), pos, t, kappa, airspeed_nom=V, airspeed_max=25.0)
    assert out.lateral_accel == pytest.approx((V + w) ** 2 / R, rel=1e-9)
    vg = math.sqrt(V**2 - w**2)
    out = g.evaluate(pos, (0.0, vg), (-w, 0.0), pos, t, kappa, airspeed_nom=V, airspeed_max=25.0)
    assert out.lateral_accel == pytest.approx(V * vg / R, rel=1e-9)


def test_npfg_roll_setpoint_is_atan_of_the_acceleration_limited_and_slewed():
    g = _npfg(FW_R_LIM=35.0, FW_PN_R_SLEW_MAX=90.0)
    pos, t = (60.0, 0.0), (0.0, 1.0)
    out = g.step(10.0, pos, (0.0, V), (0.0, 0.0), pos, t, 1 / 60.0, airspeed_nom=V, airspeed_max=25.0)
    assert out.roll_setpoint == pytest.approx(min(math.atan(V**2 / 60.0 / G), math.radians(35.0)))
    g2 = _npfg(FW_PN_R_SLEW_MAX=90.0)
    out = g2.step(0.01, pos, (0.0, V), (0.0, 0.0), pos, t, 1 / 60.0, airspeed_nom=V, airspeed_max=25.0)
    assert out.roll_setpoint == pytest.approx(math.radians(0.9))


def test_npfg_bearing_feasibility_and_excess_wind():
    """Feasibility is 1 while the crosswind on the bearing stays 1.5 m/s below the airspeed and 0
    at it; a headwind stronger than the nominal airspeed raises the airspeed reference (up to
    FW_AIRSPD_MAX) instead of commanding the impossible."""
    f = Npfg.bearing_feasibility
    assert f(V - 2.0, 0.0, V, V - 2.0) == 1.0
    assert f(V, 0.0, V, V) == 0.0
    assert 0.0 < f(V - 0.75, 0.0, V, V - 0.75) < 1.0
    assert f(1.0, -1.0, V, V + 1.0) == 0.0  # against a wind stronger than the airspeed
    g = _npfg()
    # 22 m/s headwind on a north-bound line, nominal airspeed 20, max 25: ground speed −2 m/s
    out = g.evaluate((0.0, 0.0), (-2.0, 0.0), (-22.0, 0.0), (0.0, 0.0), (1.0, 0.0), 0.0,
                     airspeed_nom=V, airspeed_max=25.0)
    assert out.airspeed_ref > V  # raised: keep FW_GND_SPD_MIN forward ground speed if it can
    assert out.airspeed_ref <= 25.0 + 1e-9
    assert out.airspeed_ref == pytest.approx(min(25.0, 22.0 + 5.0))  # FW_GND_SPD_MIN = 5 m/s
    assert math.isfinite(out.lateral_accel)
    # 30 m/s: beyond even the maximum airspeed — the infeasibility law, at the maximum airspeed
    out = g.evaluate((0.0, 0.0), (-10.0, 0.0), (-30.0, 0.0), (0.0, 0.0), (1.0, 0.0), 0.0,
                     airspeed_nom=V, airspeed_max=25.0)
    assert out.feasibility == 0.0
    assert out.airspeed_ref == pytest.approx(25.0)
    with_reg_off = Npfg(Px4Params(NPFG_WIND_REG=0, FW_AIRSPD_MAX=25.0, FW_AIRSPD_TRIM=V, FW_AIRSPD_MIN=12.0))
    out = with_reg_off.evaluate((0.0, 0.0), (-2.0, 0.0), (-22.0, 0.0), (0.0, 0.0), (1.0, 0.0), 0.0,
                                airspeed_nom=V, airspeed_max=25.0)
    assert out.airspeed_ref == pytest.approx(V)


def test_npfg_period_is_bounded_by_the_roll_time_constant():
    g = Npfg(Px4Params(NPFG_PERIOD=1.0, NPFG_ROLL_TC=0.5))
    out = g.evaluate((0.0, 0.0), (V, 0.0), (0.0, 0.0), (0.0, 0.0), (1.0, 0.0), 0.0, airspeed_nom=V, airspeed_max=25.0)
    assert out.period == pytest.approx(math.pi * 0.5 / 0.7 * 1.5)


# --- airspeed setpoint -------------------------------------------------------------------------

def test_airspeed_setpoint_minimum_follows_the_load_factor_at_once_and_returns_slewed():
    """PX4's adapt_airspeed_setpoint: the mission's airspeed limited to FW_AIRSPD_MIN √(1/cos φ_sp)
    .. FW_AIRSPD_MAX; a rising minimum is taken at once, the way back slewed at 1 m/s²."""
    p = Px4Params(FW_AIRSPD_MIN=20.0, FW_AIRSPD_TRIM=30.0, FW_AIRSPD_MAX=40.0, FW_AIRSPD_STALL=15.0)
    a = AirspeedSetpoint(p)
    assert a.step(0.01, 22.0, 0.0) == 22.0  # level: the mission's airspeed
    bank = math.radians(45.0)
    assert a.step(0.01, 22.0, bank) == pytest.approx(20.0 * 2.0**0.25)  # 23.78 m/s, at once
    assert a.step(0.01, 22.0, 0.0) == pytest.approx(20.0 * 2.0**0.25 - 0.01)  # back at 1 m/s²
    for _ in range(300):
        v = a.step(0.01, 22.0, 0.0)
    assert v == pytest.approx(22.0)
    assert a.step(0.01, 50.0, 0.0) == pytest.approx(22.01)  # up, too, slewed inside the limits
    b = AirspeedSetpoint(p)
    assert b.step(0.01, 50.0, 0.0) == 40.0 and b.step(0.01, -1.0, 0.0) == pytest.approx(39.99)  # ≤ MAX; trim


# --- TECS --------------------------------------------------------------------------------------

def _tecs(**kw):
    base = dict(FW_AIRSPD_TRIM=V, FW_AIRSPD_MIN=14.0, FW_AIRSPD_MAX=28.0, FW_THR_TRIM=0.5, FW_T_CLMB_MAX=5.0,
                FW_T_SINK_MIN=2.0)
    base.update(kw)
    return Tecs(Px4Params(**base))


def test_tecs_climb_demand_goes_to_throttle():
    """10 m below the setpoint at the setpoint airspeed: demanded climb 10/FW_T_ALT_TC = 2 m/s, a
    total energy rate g·2 m/s; the throttle is trim + that over g·FW_T_CLMB_MAX × (max − trim),
    plus the damping on the same error (estimate 0 at the first step)."""
    t = _tecs()
    out = t.step(0.01, altitude=90.0, altitude_rate=0.0, airspeed=V, altitude_sp=100.0, altitude_rate_ff=0.0,
                 airspeed_sp=V, roll_setpoint=0.0)
    p = t.p
    ste_sp = G * 10.0 / p.FW_T_ALT_TC
    integ = ste_sp * p.FW_T_I_GAIN_THR * 0.01 / (G * (p.FW_T_CLMB_MAX + p.FW_T_SINK_MIN))
    expected = (0.5 + ste_sp * 0.5 / (G * 5.0) + ste_sp * p.FW_T_THR_DAMP / (G * 7.0) + integ)
    assert out.ste_rate_setpoint == pytest.approx(ste_sp)
    assert out.throttle_setpoint == pytest.approx(expected, rel=1e-9)
    assert out.throttle_setpoint > 0.5 + 0.15


def test_tecs_speed_for_height_trade_goes_to_pitch_not_throttle():
    """Too high and too slow by amounts of equal energy rate: the total energy rate demand is zero,
    so the throttle stays at trim; the energy balance demand pitches down by
    (damping + feed-forward) × SEB rate / (V g) plus the pitch integrator's first step."""
    t = _tecs()
    dh = 5.0
    hdot_sp = -dh / t.p.FW_T_ALT_TC
    dv = -G * hdot_sp * t.p.FW_T_TAS_TC / V  # V·V̇_sp = −g ḣ_sp
    out = t.step(0.01, altitude=100.0 + dh, altitude_rate=0.0, airspeed=V, altitude_sp=100.0, altitude_rate_ff=0.0,
                 airspeed_sp=V + dv, roll_setpoint=0.0)
    p = t.p
    assert out.ste_rate_setpoint == pytest.approx(0.0, abs=1e-12)
    assert out.throttle_setpoint == pytest.approx(0.5, abs=1e-12)
    seb = 2 * G * hdot_sp
    assert out.seb_rate_setpoint == pytest.approx(seb)
    integ = seb * p.FW_T_I_GAIN_PIT / (V * G) * 0.01
    assert out.pitch_setpoint == pytest.approx((p.FW_T_PTCH_DAMP + p.FW_T_SEB_R_FF) * seb / (V * G) + integ,
                                               rel=1e-9)
    assert out.pitch_setpoint < 0


def test_tecs_speed_weight_two_controls_speed_with_pitch_only():
    t = _tecs(FW_T_SPDWEIGHT=2.0)
    out = t.step(0.01, altitude=80.0, altitude_rate=0.0, airspeed=V, altitude_sp=100.0, altitude_rate_ff=0.0,
                 airspeed_sp=V, roll_setpoint=0.0)
    assert out.seb_rate_setpoint == pytest.approx(0.0)  # the height error no longer reaches the pitch


def test_tecs_underspeed_takes_full_throttle():
    t = _tecs()
    out = t.step(0.01, altitude=100.0, altitude_rate=0.0, airspeed=8.0, altitude_sp=100.0, altitude_rate_ff=0.0,
                 airspeed_sp=V, roll_setpoint=0.0)
    assert out.underspeed_ratio == 1.0 and out.throttle_setpoint == pytest.approx(1.0)


# --- attitude and rate loops -------------------------------------------------------------------

def test_attitude_loop_is_p_on_the_angle_error_and_coordinates_the_turn():
    a = AttitudeController(Px4Params())
    w = a.step(math.radians(10.0), 0.0, 0.0, 0.0, V)
    assert w[0] == pytest.approx(math.radians(10.0) / 0.4)
    a = AttitudeController(Px4Params())
    roll = math.radians(30.0)
    w = a.step(roll, 0.0, roll, 0.0, V)
    assert w[2] == pytest.approx(math.cos(roll) * math.tan(roll) * G / V)  # coordinated-turn yaw rate


@pytest.mark.parametrize("name", ["aerosonde", "advanced_plane", "x8"])
def test_rate_loop_step_response_has_the_designed_time_constant(name):
    """Each loop on the single-axis model its gains are designed on (ω̇ = a ω + b c, a and b from
    the linearised aircraft at trim), run through the RateController at 1 ms: a 0.2 rad/s step
    reaches 63 % at the designed τ (within 10 %: the integrator, integral time 5 τ, speeds it up
    by ~7 %) and 99 % by 5 τ. On the full linearised dynamics the
    roll loop (nearly single-axis) still reaches 63 % within ±25 % of τ."""
    ac = load_aircraft(name)
    params = dataclasses_replace_trims(fitted_params(ac))
    Vt = trim_airspeed(ac)
    tr = trim(ac, Vt)
    design = rate_loop_design(ac, tr)
    dt = 0.001
    for k, (axis, _, _) in enumerate(AXES):
        d = design[axis]
        if d.control_power == 0.0:
            continue
        rc = RateController(params, has_yaw=ac.has_rudder)
        w, sp, hist = np.zeros(3), np.zeros(3), []
        sp[k] = 0.2
        for _ in range(int(6 * d.time_constant_s / dt) + 1):
            c = rc.step(dt, sp, w, Vt)
            w[k] += dt * (d.damping_1_s * w[k] + d.control_power * c[k])
            hist.append(w[k] / 0.2)
        h = np.array(hist)
        t63 = (int(np.argmax(h >= 1 - math.exp(-1))) + 1) * dt
        assert abs(t63 - d.time_constant_s) <= 0.10 * d.time_constant_s + dt, (axis, t63, d.time_constant_s)
        assert h[int(5 * d.time_constant_s / dt)] > 0.99
    A, B = linearize(ac, tr)
    Jc = controls_jacobian(ac)[:, :3]
    idx = [MINIMAL_STATES.index(r) for _, r, _ in AXES]
    rc = RateController(params, has_yaw=ac.has_rudder)
    z, t63 = np.zeros(8), None
    for n in range(int(1.0 / dt)):
        c = rc.step(dt, (0.2, 0.0, 0.0), z[idx], Vt)
        z = z + dt * (A @ z + B[:, 1:4] @ (Jc[1:4, :] @ c))
        if z[idx[0]] >= 0.632 * 0.2:
            t63 = (n + 1) * dt
            break
    tau = design["roll"].time_constant_s
    assert t63 is not None and abs(t63 - tau) <= 0.25 * tau + 2 * dt, (t63, tau)


def _lateral_poles(ac, p: Px4Params, Va: float) -> np.ndarray:
    """Closed-loop poles of the lateral states (v, p, r, φ) of the aircraft linearised in level
    flight at Va, under the roll attitude loop, the roll and yaw rate loops (FF, P, I and the
    airspeed scaling) and their integrators (those with a gain); wings level, so the yaw-rate
    setpoint is 0 (the coordinated-turn roll is limited to |φ_sp| = 0)."""
    lat = [MINIMAL_STATES.index(n) for n in ("v", "p", "r", "roll")]
    A, B = linearize(ac, trim(ac, Va))
    Bc = (B @ controls_jacobian(ac))[lat][:, [0, 2]]  # PX4 roll and yaw commands
    s = p.FW_AIRSPD_TRIM / min(max(Va, p.FW_AIRSPD_STALL), p.FW_AIRSPD_MAX)
    M = np.zeros((6, 6))
    M[:4, :4] = A[np.ix_(lat, lat)]
    p_sp = np.array([0.0, 0.0, 0.0, -1.0 / p.FW_R_TC])  # (φ_sp − φ)/FW_R_TC
    for k, (sp, i, P, I, FF) in enumerate(((p_sp, 1, p.FW_RR_P, p.FW_RR_I, p.FW_RR_FF),
                                           (np.zeros(4), 2, p.FW_YR_P, p.FW_YR_I, p.FW_YR_FF))):
        e = sp.copy()
        e[i] -= 1.0
        M[:4, :4] += np.outer(Bc[:, k], FF * s * sp + s * s * P * e)
        M[:4, 4 + k] = Bc[:, k] * s * s
        M[4 + k, :4] = I * e
    keep = [0, 1, 2, 3] + [4 + k for k, I in enumerate((p.FW_RR_I, p.FW_YR_I)) if I > 0.0]
    return np.linalg.eigvals(M[np.ix_(keep, keep)])


@pytest.mark.parametrize("name", ["aerosonde", "aerosonde_simple", "advanced_plane", "c172p", "j3cub"])
def test_fitted_yaw_loop_leaves_no_slow_sideslip_mode(name):
    """The fitted yaw loop has no integrator (FW_YR_I = 0): with one, the measured yaw rate is
    driven onto its kinematic setpoint whatever the sideslip, and the closed loop has a lateral
    pole tens of seconds slow (measured: 73 s on the J-3 Cub at 22 m/s with I = P/(5·3τ)).
    Without it every lateral pole is faster than 5 s at FW_AIRSPD_MIN, 22 m/s and
    FW_AIRSPD_TRIM, and stable."""
    ac = load_aircraft(name)
    p = fitted_params(ac)
    assert p.FW_YR_I == 0.0 and p.FW_YR_P > 0.0
    for Va in (p.FW_AIRSPD_MIN, 22.0, p.FW_AIRSPD_TRIM):
        if not p.FW_AIRSPD_MIN <= Va <= p.FW_AIRSPD_MAX:
            continue
        lam = _lateral_poles(ac, p, Va)
        assert np.all(lam.real < -0.2), (Va, lam)
    if name == "j3cub":  # the integrator the design had before: a 73 s pole at 22 m/s
        slow = _lateral_poles(ac, dataclasses.replace(p, FW_YR_I=p.FW_YR_P / 1.5), 22.0)
        assert -1.0 / max(slow.real) == pytest.approx(73.0, rel=0.05)


def dataclasses_replace_trims(p: Px4Params) -> Px4Params:
    """The fitted parameters with zero trims: the linear model is about the trim already."""
    import dataclasses

    return dataclasses.replace(p, TRIM_ROLL=0.0, TRIM_PITCH=0.0, TRIM_YAW=0.0, **{
        f"FW_DTRIM_{a}_{e}": 0.0 for a in "RPY" for e in ("VMIN", "VMAX")})


def test_airspeed_scaling_scales_feedforward_by_v_and_feedback_by_v_squared():
    p = Px4Params(FW_AIRSPD_TRIM=20.0, FW_AIRSPD_STALL=10.0, FW_AIRSPD_MAX=30.0, FW_AIRSPD_MIN=12.0,
                  FW_RR_P=0.1, FW_RR_I=0.0, FW_RR_FF=0.4)
    for Va, s in ((20.0, 1.0), (28.0, 20.0 / 28.0), (5.0, 2.0)):  # below stall: the stall speed's scaling
        rc = RateController(p)
        c = rc.step(0.01, (1.0, 0.0, 0.0), (0.5, 0.0, 0.0), Va)
        assert c[0] == pytest.approx(0.4 * s * 1.0 + s * s * 0.1 * 0.5)


def test_fitted_gains_follow_the_model_and_are_px4_sized():
    """FF = −a/b and P from the pole placement; values of the order of PX4's defaults."""
    for name in ("aerosonde", "advanced_plane", "x8"):
        ac = load_aircraft(name)
        p = fitted_params(ac)
        d = rate_loop_design(ac, trim(ac, trim_airspeed(ac)))
        assert p.FW_RR_FF == pytest.approx(-d["roll"].damping_1_s / d["roll"].control_power)
        assert p.FW_PR_P == pytest.approx((10.0 + d["pitch"].damping_1_s) / d["pitch"].control_power)
        assert 0.0 < p.FW_RR_FF < 2.0 and 0.0 < p.FW_PR_P < 1.0
        assert p.FW_AIRSPD_MIN <= p.FW_AIRSPD_TRIM <= p.FW_AIRSPD_MAX
        assert p.FW_AIRSPD_STALL < p.FW_AIRSPD_MIN
        assert (p.FW_YR_P == 0.0) == (not ac.has_rudder)
        assert p.FW_YR_I == 0.0 and p.FW_RR_I > 0.0 and p.FW_PR_I > 0.0


# --- parameters --------------------------------------------------------------------------------

def test_defaults_are_px4_s():
    p = Px4Params()
    assert (p.NPFG_PERIOD, p.NPFG_DAMPING, p.FW_T_ALT_TC, p.FW_R_TC, p.FW_RR_P, p.FW_PR_P, p.FW_RR_FF,
            p.FW_AIRSPD_TRIM) == (10.0, 0.7, 5.0, 0.4, 0.05, 0.08, 0.5, 15.0)


QGC = """# Onboard parameters for Vehicle 1
#
# Stack: PX4 Pro
# Vehicle: Fixed Wing
#
# Vehicle-Id Component-Id Name Value Type
1\t1\tFW_RR_P\t0.07000000029802322\t9
1\t1\tNPFG_PERIOD\t12\t9
1\t1\tNPFG_TRACK_KEEP\t0\t6
1\t1\tSYS_AUTOSTART\t2100\t6
"""


def test_qgc_params_file_overrides_the_toml_section(tmp_path):
    cfg = tmp_path / "cfg.toml"
    cfg.write_text("horizon_steps = 10\n[px4]\nFW_RR_P = 0.09\nFW_T_ALT_TC = 3.0\n")
    pf = tmp_path / "vehicle.params"
    pf.write_text(QGC)
    p = load_px4_params(Px4Params(), config_file=cfg, params_file=pf)
    assert p.FW_RR_P == pytest.approx(0.07)  # the .params file wins
    assert p.FW_T_ALT_TC == 3.0 and p.NPFG_PERIOD == 12.0 and p.NPFG_TRACK_KEEP == 0
    assert "SYS_AUTOSTART" not in read_qgc_params(pf)  # a firmware parameter the baseline does not read


@pytest.mark.parametrize("text,fragment", [
    ("1\t1\tFW_RR_P\tabc\t9\n", "not a number"),
    ("1\t1\tFW_RR_P\t0.1\n", "5 tab-separated columns"),
    ("1\t1\tNPFG_TRACK_KEEP\t0.5\t6\n", "integer type"),
    ("1\t1\tFW_RR_P\t0.1\t42\n", "MAV_PARAM_TYPE"),
])
def test_bad_params_file_is_one_line_error_naming_the_file(tmp_path, text, fragment):
    pf = tmp_path / "bad.params"
    pf.write_text(text)
    with pytest.raises(ConfigError) as exc:
        read_qgc_params(pf)
    msg = str(exc.value)
    assert "bad.params" in msg and fragment in msg and "\n" not in msg


def test_unknown_toml_key_is_an_error_naming_the_file(tmp_path):
    cfg = tmp_path / "cfg.toml"
    cfg.write_text("[px4]\nFW_RR_PP = 0.1\n")
    with pytest.raises(ConfigError, match=r"cfg\.toml: unknown key 'px4\.FW_RR_PP'"):
        load_px4_params(Px4Params(), config_file=cfg)
    cfg.write_text("[px4]\nFW_AIRSPD_TRIM = 50.0\n")
    with pytest.raises(ConfigError, match=r"cfg\.toml: need FW_AIRSPD_MIN <= FW_AIRSPD_TRIM"):
        load_px4_params(Px4Params(), config_file=cfg)


def test_parse_ignores_comments_and_blank_lines():
    assert parse_qgc_params("# c\n\n1\t1\tFW_R_TC\t0.5\t9\n") == {"FW_R_TC": 0.5}


# --- PX4's parameter ranges --------------------------------------------------------------------

def test_every_parameter_has_a_range_and_every_default_is_inside_it():
    fields = {f.name: f.default for f in dataclasses.fields(Px4Params)}
    assert set(RANGES) == set(fields)
    for name, default in fields.items():
        r = RANGES[name]
        assert math.isfinite(r.min) and math.isfinite(r.max) and r.min < r.max, name
        assert range_error(name, default) is None, name


def test_a_bound_that_is_not_px4_s_says_so():
    assert RANGES["FW_R_LIM"] == (35.0, 65.0, "deg", "")  # fw_path_navigation_params.c of v1.14.4
    assert range_error("FW_R_LIM", 1e30) == "FW_R_LIM = 1e+30 is outside PX4's range [35, 65] deg"
    msg = range_error("FW_T_ALT_TC", 1e30)  # PX4: @min 2, no @max
    assert "[2, 30] s (PX4's minimum; the maximum is fwctl's, PX4 gives none" in msg and "PX4's range" not in msg


def test_a_params_file_value_outside_px4_s_range_is_refused_naming_the_file(tmp_path):
    pf = tmp_path / "flight.params"
    pf.write_text(QGC + "1\t1\tFW_R_LIM\t1e30\t9\n")
    with pytest.raises(ConfigError) as exc:
        load_px4_params(Px4Params(), params_file=pf)
    assert str(exc.value) == f"{pf}: FW_R_LIM = 1e+30 is outside PX4's range [35, 65] deg"


def test_a_params_file_value_inside_px4_s_range_is_taken(tmp_path):
    pf = tmp_path / "flight.params"
    pf.write_text(QGC + "1\t1\tFW_R_LIM\t65\t9\n1\t1\tFW_T_ALT_TC\t2\t9\n")
    p = load_px4_params(Px4Params(), params_file=pf)
    assert (p.FW_R_LIM, p.FW_T_ALT_TC) == (65.0, 2.0)


def test_a_toml_value_outside_px4_s_range_is_refused_naming_the_file(tmp_path):
    cfg = tmp_path / "cfg.toml"
    cfg.write_text("[px4]\nNPFG_DAMPING = 0.05\n")
    with pytest.raises(ConfigError, match=r"cfg\.toml: NPFG_DAMPING = 0\.05 is outside PX4's range \[0\.1, 1\]$"):
        load_px4_params(Px4Params(), config_file=cfg)


def test_a_stall_airspeed_above_the_minimum_airspeed_is_refused(tmp_path):
    pf = tmp_path / "flight.params"
    pf.write_text("1\t1\tFW_AIRSPD_STALL\t12\t9\n")
    with pytest.raises(ConfigError, match=r"flight\.params: need FW_AIRSPD_STALL <= FW_AIRSPD_MIN, got 12, 10"):
        load_px4_params(Px4Params(), params_file=pf)


@pytest.mark.parametrize("name", sorted(p.stem for p in (Path(__file__).parents[2] / "aircraft_params").glob("*.toml")))
def test_the_fitted_parameters_of_every_shipped_aircraft_are_in_px4_s_ranges(name):
    p = fitted_params(load_aircraft(name))
    assert all(range_error(k, v) is None for k, v in p.as_dict().items())
    if name in ("aerosonde", "j3cub"):  # extrapolated to 0.56 and 0.62: clipped to PX4's bound
        assert p.FW_DTRIM_P_VMIN == 0.5


def test_a_fitted_value_outside_px4_s_range_names_the_aircraft():
    ac = load_aircraft("x8")
    ac = dataclasses.replace(ac, envelope=dataclasses.replace(ac.envelope, bank_max_deg=30.0))
    with pytest.raises(ConfigError, match=r"x8: the PX4 parameters fitted to this aircraft: FW_R_LIM = 30 is outside"):
        fitted_params(ac)


def test_sim_with_a_params_file_outside_px4_s_range_is_one_error_line(tmp_path, fwctl_cli, one_error_line):
    pf = tmp_path / "flight.params"
    pf.write_text("1\t1\tFW_R_LIM\t1e30\t9\n")
    out = tmp_path / "f.mcap"
    code, _, err = fwctl_cli("sim", "--controller", "px4", "--px4-params", pf, "--duration", "1", "-o", out)
    assert code == 2
    one_error_line(err, str(pf), "FW_R_LIM = 1e+30 is outside PX4's range [35, 65] deg")
    assert not out.exists()
