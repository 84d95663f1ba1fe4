"""TECS: PX4's total energy control of airspeed and altitude (``src/lib/tecs/TECS.cpp``).

Specific (per unit weight·g) energy rates, with altitude h, its rate ḣ, true airspeed V and its
rate V̇ (PX4's names in brackets)::

    demanded ḣ   = (h_ref − h)/FW_T_ALT_TC + FW_T_HRATE_FF ḣ_ref    limited to [−FW_T_SINK_MAX, FW_T_CLMB_MAX]
    demanded V̇   = (V_sp − V)/FW_T_TAS_TC                            limited to ±½ STE-rate limits / V
    SPE rate      = g ḣ            SKE rate = V V̇                    (setpoint from demands, estimate from state)
    STE rate      = SPE + SKE rate  → throttle    (total energy: a climb or a speed-up both need thrust)
    SEB rate      = w_spe SPE − w_ske SKE → pitch (energy balance: trading speed for height is pitch)

with w_ske = FW_T_SPDWEIGHT and w_spe = 2 − w_ske. Throttle = FW_THR_TRIM + STE-rate setpoint ×
(thr_max − trim)/STE_max (above trim; below trim towards FW_THR_MIN with STE_min) + damping
FW_T_THR_DAMP × STE-rate error / (STE_max − STE_min) + integrator (FW_T_I_GAIN_THR) + the turn
feed-forward FW_T_RLL2THR (1/cos φ − 1); STE_max = g FW_T_CLMB_MAX, STE_min = −g FW_T_SINK_MIN.
Pitch = (FW_T_PTCH_DAMP × SEB-rate error + FW_T_SEB_R_FF × SEB-rate setpoint)/(V g) + integrator
(FW_T_I_GAIN_PIT), rate-limited by FW_T_VERT_ACC and limited to FW_P_LIM_MIN/MAX. Underspeed
(V below FW_AIRSPD_MIN minus a 15 % band) ramps the speed weight to 2 and the throttle to max.

The airspeed and its rate come from PX4's airspeed filter (a steady-state Kalman filter of a
constant-rate model, FW_T_SPD_STD and FW_T_SPD_PRC_STD); it is fed the measured airspeed only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fwctl.control.px4.params import Px4Params

G = 9.80665
TAS_ERROR_PERCENTAGE = 0.15  # PX4's underspeed band, fraction of the trim airspeed


class AirspeedFilter:
    """Speed and speed-rate estimate of a constant-rate model (steady-state Kalman gains of the
    continuous double integrator: k_V = √2 (q/r)^¼, k_V̇ = √(q/r), q = FW_T_SPD_PRC_STD²,
    r = FW_T_SPD_STD²)."""

    def __init__(self, params: Px4Params):
        ratio = (params.FW_T_SPD_PRC_STD / params.FW_T_SPD_STD) ** 2
        self.k_speed = math.sqrt(2.0) * ratio ** 0.25
        self.k_rate = math.sqrt(ratio)
        self.speed: float | None = None
        self.rate = 0.0

    def step(self, dt: float, airspeed: float) -> tuple[float, float]:
        if self.speed is None or dt <= 0:
            self.speed = float(airspeed)
            return self.speed, self.rate
        pred = self.speed + dt * self.rate
        innov = airspeed - pred
        self.speed = max(pred + dt * self.k_speed * innov, 0.0)
        self.rate = self.rate + dt * self.k_rate * innov
        return self.speed, self.rate


@dataclass
class TecsOutput:
    """Pitch setpoint (rad), throttle setpoint, the energy rates behind them (m²/s³) and the
    demanded altitude rate (m/s) and airspeed rate (m/s²)."""

    pitch_setpoint: float
    throttle_setpoint: float
    ste_rate_setpoint: float
    ste_rate_estimate: float
    seb_rate_setpoint: float
    seb_rate_estimate: float
    altitude_rate_setpoint: float
    tas_rate_setpoint: float
    underspeed_ratio: float


class Tecs:
    """TECS with PX4's parameters (module docstring). ``step`` is one update."""

    def __init__(self, params: Px4Params):
        self.p = params
        self.filter = AirspeedFilter(params)
        self.pitch_integ = 0.0
        self.throttle_integ = 0.0
        self.ste_rate_filtered: float | None = None
        self.pitch_setpoint: float | None = None
        self.throttle_setpoint: float | None = None

    @property
    def ste_rate_max(self) -> float:
        return max(self.p.FW_T_CLMB_MAX, 1e-6) * G

    @property
    def ste_rate_min(self) -> float:
        return -max(self.p.FW_T_SINK_MIN, 1e-6) * G

    def throttle_trim(self, airspeed_sp: float) -> float:
        """FW_THR_TRIM at FW_AIRSPD_TRIM, interpolated towards FW_THR_ASPD_MIN / _MAX at
        FW_AIRSPD_MIN / _MAX when those are set (PX4's trim-throttle schedule over airspeed)."""
        p = self.p
        if airspeed_sp < p.FW_AIRSPD_TRIM and p.FW_THR_ASPD_MIN > 0 and p.FW_AIRSPD_TRIM > p.FW_AIRSPD_MIN:
            f = (p.FW_AIRSPD_TRIM - max(airspeed_sp, p.FW_AIRSPD_MIN)) / (p.FW_AIRSPD_TRIM - p.FW_AIRSPD_MIN)
            return p.FW_THR_TRIM + f * (p.FW_THR_ASPD_MIN - p.FW_THR_TRIM)
        if airspeed_sp > p.FW_AIRSPD_TRIM and p.FW_THR_ASPD_MAX > 0 and p.FW_AIRSPD_MAX > p.FW_AIRSPD_TRIM:
            f = (min(airspeed_sp, p.FW_AIRSPD_MAX) - p.FW_AIRSPD_TRIM) / (p.FW_AIRSPD_MAX - p.FW_AIRSPD_TRIM)
            return p.FW_THR_TRIM + f * (p.FW_THR_ASPD_MAX - p.FW_THR_TRIM)
        return p.FW_THR_TRIM

    def underspeed_ratio(self, tas: float) -> float:
        p = self.p
        band = TAS_ERROR_PERCENTAGE * p.FW_AIRSPD_TRIM
        fully = max(p.FW_AIRSPD_MIN - 2.0 * band, 0.0)
        starting = max(p.FW_AIRSPD_MIN - band, fully)
        return 1.0 - min(max((tas - fully) / max(starting - fully, 1e-6), 0.0), 1.0)

    def energy_rates(self, hdot_sp: float, vdot_sp: float, hdot: float, tas: float, tas_rate: float):
        """(SPE rate sp, SKE rate sp, SPE rate estimate, SKE rate estimate), m²/s³."""
        return G * hdot_sp, tas * vdot_sp, G * hdot, tas * tas_rate

    def speed_weights(self, underspeed: float) -> tuple[float, float]:
        """(w_spe, w_ske) of the energy balance."""
        w = min(max(self.p.FW_T_SPDWEIGHT, 0.0), 2.0)
        w = underspeed * 2.0 + (1.0 - underspeed) * w
        return min(max(2.0 - w, 0.0), 2.0), min(max(w, 0.0), 2.0)

    def step(self, dt: float, *, altitude: float, altitude_rate: float, airspeed: float, altitude_sp: float,
             altitude_rate_ff: float, airspeed_sp: float, roll_setpoint: float) -> TecsOutput:
        """One update over ``dt`` (s): altitude (m, up) and its rate (m/s), measured true airspeed
        (m/s), the altitude setpoint and its rate (feed-forward), the airspeed setpoint (m/s) and
        the roll setpoint (rad, for the turn's induced drag)."""
        p = self.p
        tas, tas_rate = self.filter.step(dt, airspeed)
        ste_max, ste_min = self.ste_rate_max, self.ste_rate_min
        # outer loops: altitude -> climb-rate demand, airspeed -> acceleration demand
        hdot_sp = (altitude_sp - altitude) / p.FW_T_ALT_TC + p.FW_T_HRATE_FF * altitude_rate_ff
        hdot_sp = min(max(hdot_sp, -p.FW_T_SINK_MAX), p.FW_T_CLMB_MAX)
        vdot_lim_hi, vdot_lim_lo = 0.5 * ste_max / max(tas, 1e-6), 0.5 * ste_min / max(tas, 1e-6)
        vdot_sp = min(max((airspeed_sp - tas) / p.FW_T_TAS_TC, vdot_lim_lo), vdot_lim_hi)
        spe_sp, ske_sp, spe_est, ske_est = self.energy_rates(hdot_sp, vdot_sp, altitude_rate, tas, tas_rate)
        under = self.underspeed_ratio(tas)
        # --- pitch: energy balance
        w_spe, w_ske = self.speed_weights(under)
        seb_sp = spe_sp * w_spe - ske_sp * w_ske
        seb_est = spe_est * w_spe - ske_est * w_ske
        seb_err = seb_sp - seb_est
        pmin, pmax = math.radians(p.FW_P_LIM_MIN), math.radians(p.FW_P_LIM_MAX)
        prev_pitch = self.pitch_setpoint
        if p.FW_T_I_GAIN_PIT > 0:
            inp = seb_err * p.FW_T_I_GAIN_PIT / (max(tas, p.FW_AIRSPD_MIN) * G)
            if prev_pitch is not None and prev_pitch >= pmax:
                inp = min(inp, 0.0)
            elif prev_pitch is not None and prev_pitch <= pmin:
                inp = max(inp, 0.0)
            self.pitch_integ += inp * dt
        else:
            self.pitch_integ = 0.0
        seb_corr = seb_err * p.FW_T_PTCH_DAMP + p.FW_T_SEB_R_FF * seb_sp
        pitch = min(max(seb_corr / (max(tas, 1e-6) * G) + self.pitch_integ, pmin), pmax)
        if prev_pitch is not None:
            inc = dt * p.FW_T_VERT_ACC / max(tas, 1e-6)
            pitch = min(max(pitch, prev_pitch - inc), prev_pitch + inc)
        self.pitch_setpoint = min(max(pitch, pmin), pmax)
        # --- throttle: total energy
        raw = spe_est + ske_est
        if self.ste_rate_filtered is None:
            self.ste_rate_filtered = raw
        elif p.FW_T_STE_R_TC > 0:
            a = dt / (dt + p.FW_T_STE_R_TC)
            self.ste_rate_filtered += a * (raw - self.ste_rate_filtered)
        else:
            self.ste_rate_filtered = raw
        load_factor = 1.0 / max(math.cos(roll_setpoint), 0.1)
        ste_sp = spe_sp + ske_sp + p.FW_T_RLL2THR * (load_factor - 1.0)
        ste_sp = min(max(ste_sp, ste_min), ste_max)
        ste_err = ste_sp - self.ste_rate_filtered
        to_thr = 1.0 / (ste_max - ste_min)
        tmin, tmax = p.FW_THR_MIN, p.FW_THR_MAX
        prev_thr = self.throttle_setpoint
        if p.FW_T_I_GAIN_THR > 0:
            inp = ste_err * p.FW_T_I_GAIN_THR * dt * to_thr * (1.0 - under)
            if prev_thr is not None and prev_thr >= tmax:
                inp = min(inp, 0.0)
            if prev_thr is not None and prev_thr <= tmin:
                inp = max(inp, 0.0)
            self.throttle_integ += inp
        else:
            self.throttle_integ = 0.0
        trim = self.throttle_trim(airspeed_sp)
        if ste_sp >= 0:
            predicted = trim + ste_sp * (tmax - trim) / ste_max
        else:
            predicted = trim - ste_sp * (trim - tmin) / ste_min
        thr = ste_err * p.FW_T_THR_DAMP * to_thr + predicted + self.throttle_integ
        thr = under * tmax + (1.0 - under) * thr
        thr = min(max(thr, tmin), tmax)
        if p.FW_THR_SLEW_MAX > 0 and prev_thr is not None:
            inc = dt * (tmax - tmin) * p.FW_THR_SLEW_MAX
            thr = min(max(thr, prev_thr - inc), prev_thr + inc)
        self.throttle_setpoint = min(max(thr, tmin), tmax)
        return TecsOutput(self.pitch_setpoint, self.throttle_setpoint, ste_sp, self.ste_rate_filtered, seb_sp,
                          seb_est, hdot_sp, vdot_sp, under)
