"""PX4's fixed-wing attitude and rate loops (``fw_att_control``, ``fw_rate_control``).

Attitude (roll, pitch: P on the angle error through the Euler-rate Jacobian; yaw: the
coordinated-turn rate), with roll φ, pitch θ, setpoints φ_sp, θ_sp and airspeed V::

    φ̇_sp = (φ_sp − φ)/FW_R_TC          θ̇_sp = (θ_sp − θ)/FW_P_TC
    ψ̇_sp = g tan(φ_c) cos θ / V        φ_c = φ limited to ±80° and to ±|φ_sp|
    p_sp = φ̇_sp − sin θ ψ̇_sp                         limited to ±FW_R_RMAX
    q_sp = cos φ θ̇_sp + cos θ sin φ ψ̇_sp             limited to [−FW_P_RMAX_NEG, FW_P_RMAX_POS]
    r_sp = −sin φ θ̇_sp + cos φ cos θ ψ̇_sp            limited to ±FW_Y_RMAX

Rates (per axis, normalised torque command c in [−1, 1]; PX4's signs: + roll right, + pitch
nose up, + yaw nose right)::

    e = ω_sp − ω;  I += i(e) FW_xR_I e dt, |I| ≤ FW_xR_IMAX  (i(e) = max(0, 1 − (e/400°/s)²))
    c = FW_xR_FF s ω_sp + s² (FW_xR_P e + I − FW_xR_D ω̇) + trim(V)

with the airspeed scaling s = FW_AIRSPD_TRIM / V (V limited to [FW_AIRSPD_STALL,
FW_AIRSPD_MAX]; s = 1 when FW_ARSP_SCALE_EN = 0): control power grows with V², aerodynamic
damping with V, so the feed-forward scales with 1/V and the feedback with 1/V². The trim is
TRIM_ROLL/PITCH/YAW plus the FW_DTRIM_*_VMIN/VMAX increments interpolated over the airspeed.
The integrator does not grow into a saturated output.
"""

from __future__ import annotations

import math

import numpy as np

from fwctl.control.px4.params import Px4Params

G = 9.80665
I_TERM_RATE_RAD_S = math.radians(400.0)


def _clip(x: float, lo: float, hi: float) -> float:
    return min(max(x, lo), hi)


class AttitudeController:
    """Roll, pitch and coordinated-turn yaw loops → body-rate setpoint (rad/s, FRD)."""

    def __init__(self, params: Px4Params):
        self.p = params
        self.euler_yaw_rate_sp = 0.0
        self.euler_pitch_rate_sp = 0.0

    def step(self, roll_sp: float, pitch_sp: float, roll: float, pitch: float, airspeed: float) -> np.ndarray:
        p = self.p
        # roll and pitch use the previous yaw Euler-rate setpoint, as PX4 runs them before yaw
        roll_rate = (roll_sp - roll) / p.FW_R_TC
        p_sp = _clip(roll_rate - math.sin(pitch) * self.euler_yaw_rate_sp, -math.radians(p.FW_R_RMAX),
                     math.radians(p.FW_R_RMAX))
        self.euler_pitch_rate_sp = (pitch_sp - pitch) / p.FW_P_TC
        q_sp = _clip(math.cos(roll) * self.euler_pitch_rate_sp + math.cos(pitch) * math.sin(roll) * self.euler_yaw_rate_sp,
                     -math.radians(p.FW_P_RMAX_NEG), math.radians(p.FW_P_RMAX_POS))
        phi_c = _clip(_clip(roll, -math.radians(80.0), math.radians(80.0)), -abs(roll_sp), abs(roll_sp))
        self.euler_yaw_rate_sp = math.tan(phi_c) * math.cos(pitch) * G / max(airspeed, 1.0)
        r_sp = -math.sin(roll) * self.euler_pitch_rate_sp + math.cos(roll) * math.cos(pitch) * self.euler_yaw_rate_sp
        r_sp = _clip(r_sp, -math.radians(p.FW_Y_RMAX), math.radians(p.FW_Y_RMAX))
        return np.array([p_sp, q_sp, r_sp])


class RateController:
    """The three rate loops with airspeed scaling (module docstring) → normalised torques
    (roll, pitch, yaw) in [−1, 1]. ``has_yaw``: False for an aircraft without a yaw actuator
    (its yaw output stays at the trim)."""

    def __init__(self, params: Px4Params, *, has_yaw: bool = True):
        p = self.p = params
        self.kp = np.array([p.FW_RR_P, p.FW_PR_P, p.FW_YR_P])
        self.ki = np.array([p.FW_RR_I, p.FW_PR_I, p.FW_YR_I])
        self.kd = np.array([p.FW_RR_D, p.FW_PR_D, p.FW_YR_D])
        self.kff = np.array([p.FW_RR_FF, p.FW_PR_FF, p.FW_YR_FF])
        self.imax = np.array([p.FW_RR_IMAX, p.FW_PR_IMAX, p.FW_YR_IMAX])
        self.has_yaw = has_yaw
        self.integral = np.zeros(3)
        self._last_rates: np.ndarray | None = None
        self._last_out = np.zeros(3)

    def airspeed_scaling(self, airspeed: float) -> float:
        p = self.p
        if not p.FW_ARSP_SCALE_EN:
            return 1.0
        return p.FW_AIRSPD_TRIM / _clip(airspeed, p.FW_AIRSPD_STALL, p.FW_AIRSPD_MAX)

    def trim(self, airspeed: float) -> np.ndarray:
        p = self.p
        base = np.array([p.TRIM_ROLL, p.TRIM_PITCH, p.TRIM_YAW])
        if airspeed < p.FW_AIRSPD_TRIM:
            span = max(p.FW_AIRSPD_TRIM - p.FW_AIRSPD_MIN, 1e-6)
            f = _clip((p.FW_AIRSPD_TRIM - airspeed) / span, 0.0, 1.0)
            return base + f * np.array([p.FW_DTRIM_R_VMIN, p.FW_DTRIM_P_VMIN, p.FW_DTRIM_Y_VMIN])
        span = max(p.FW_AIRSPD_MAX - p.FW_AIRSPD_TRIM, 1e-6)
        f = _clip((airspeed - p.FW_AIRSPD_TRIM) / span, 0.0, 1.0)
        return base + f * np.array([p.FW_DTRIM_R_VMAX, p.FW_DTRIM_P_VMAX, p.FW_DTRIM_Y_VMAX])

    def step(self, dt: float, rates_sp, rates, airspeed: float) -> np.ndarray:
        """Normalised (roll, pitch, yaw) torque commands for body-rate setpoints ``rates_sp`` and
        measured ``rates`` (rad/s, FRD) at ``airspeed`` (m/s), over ``dt`` (s)."""
        w_sp, w = np.asarray(rates_sp, dtype=float), np.asarray(rates, dtype=float)
        e = w_sp - w
        accel = np.zeros(3) if self._last_rates is None or dt <= 0 else (w - self._last_rates) / dt
        self._last_rates = w.copy()
        if dt > 0:
            i_factor = np.maximum(0.0, 1.0 - (e / I_TERM_RATE_RAD_S) ** 2)
            grow = self.integral + i_factor * self.ki * e * dt
            # anti-windup: no growth into an output already saturated in that direction
            sat_hi, sat_lo = self._last_out >= 1.0, self._last_out <= -1.0
            grow = np.where((sat_hi & (grow > self.integral)) | (sat_lo & (grow < self.integral)), self.integral, grow)
            self.integral = np.clip(grow, -self.imax, self.imax)
        s = self.airspeed_scaling(airspeed)
        out = self.kff * s * w_sp + s * s * (self.kp * e + self.integral - self.kd * accel) + self.trim(airspeed)
        if not self.has_yaw:
            out[2] = 0.0
            self.integral[2] = 0.0
        self._last_out = np.clip(out, -1.0, 1.0)
        return self._last_out.copy()
