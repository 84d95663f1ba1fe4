"""The autopilot of identification flights: attitude and airspeed hold around a trim.

A controller block of the closed loop (:mod:`fwctl.sim.controller`) that keeps the aircraft
near its trim for minutes while the manoeuvres of :mod:`fwctl.sim.excitation` are added to its
commands (the closed loop's excitation input), as a safety pilot's stabilised mode would. Per
control step, with roll φ and pitch θ of the estimated attitude, body rates p, q, r (rad/s),
the air-relative speed V_a = |v − ŵ| (m/s) and the trim input u_trim::

    δe = δe_trim + k_θ (θ − θ_trim) + k_q q
    δa = δa_trim − k_φ (φ − φ_ref(t)) − k_p p
    δr = δr_trim + s k_r r                       yaw damper, s = +1 if C_n_δr < 0 else −1
    δt = δt_trim + k_V (V_trim − V_a)

(Beard & McLain signs: +δe trailing edge down gives a nose-down moment, so a pitch above the
trim pushes δe positive). The roll reference φ_ref(t) = φ_bank · tanh(3 sin(2π t / T_bank))
alternates between gentle left and right banks, so that the heading, and the wind relative to
the body, changes over the flight. Gains are in rad of surface per rad (per rad/s) of attitude
(rate) error, and throttle per m/s of airspeed error. The command is not clamped here: the
closed loop clamps the command plus excitation to the input limits, and so do the actuators.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fwctl.aircraft import Aircraft
from fwctl.model.layout import INPUT, STATE, rotation_from_state
from fwctl.model.rotation import R_to_euler
from fwctl.model.trim import TrimResult
from fwctl.sim.controller import Command


@dataclass(frozen=True)
class StabilizerGains:
    """Feedback gains of :class:`AttitudeHoldStabilizer` (module docstring for the law)."""

    k_theta: float = 0.8  # rad δe per rad of pitch error
    k_q: float = 0.15  # rad δe per rad/s of pitch rate
    k_phi: float = 0.5  # rad δa per rad of roll error
    k_p: float = 0.08  # rad δa per rad/s of roll rate
    k_r: float = 0.25  # rad δr per rad/s of yaw rate (yaw damper; 0 without a rudder)
    k_v: float = 0.05  # throttle per m/s of airspeed error


class AttitudeHoldStabilizer:
    """Attitude and airspeed hold around ``trim`` (module docstring).

    ``bank_deg`` (deg) and ``bank_period_s`` (s) shape the alternating roll reference; an
    aircraft without a rudder gets no yaw damper.
    """

    def __init__(self, aircraft: Aircraft, trim: TrimResult, *, bank_deg: float = 15.0,
                 bank_period_s: float = 60.0, gains: StabilizerGains = StabilizerGains()):
        self.u_trim = np.array(trim.u, dtype=float)
        self.theta_trim = float(trim.euler[1])
        self.airspeed_trim_m_s = float(trim.airspeed_m_s)
        self.bank_rad = math.radians(bank_deg)
        self.bank_period_s = float(bank_period_s)
        self.gains = gains
        self._k_r = gains.k_r if aircraft.has_rudder else 0.0
        self._yaw_sign = 1.0 if aircraft.aero.C_n_delta_r < 0 else -1.0
        self._i_t, self._i_e, self._i_a, self._i_r = (INPUT.index(c) for c in ("delta_t", "delta_e", "delta_a",
                                                                              "delta_r"))
        self._zero_rates = np.zeros(3)

    def roll_reference(self, t_s: float) -> float:
        """φ_ref (rad) at ``t_s`` (s)."""
        return self.bank_rad * math.tanh(3.0 * math.sin(2 * math.pi * t_s / self.bank_period_s))

    def step(self, t_s: float, x_hat: np.ndarray, wind_est: np.ndarray) -> Command:
        g = self.gains
        R = rotation_from_state(x_hat)
        roll, pitch, _ = R_to_euler(R)
        p, q, r = STATE.get(x_hat, "omega")
        va = float(np.linalg.norm(R.T @ (STATE.get(x_hat, "v") - wind_est)))
        u = self.u_trim.copy()
        u[self._i_e] += g.k_theta * (pitch - self.theta_trim) + g.k_q * q
        u[self._i_a] += -g.k_phi * (roll - self.roll_reference(t_s)) - g.k_p * p
        u[self._i_r] += self._k_r * r * self._yaw_sign
        u[self._i_t] += g.k_v * (self.airspeed_trim_m_s - va)
        return Command(u=u, omega_sp=self._zero_rates.copy())
