"""The test vehicle's hold mode: a PX4-like fixed-wing loiter (Hold / AUTO.LOITER).

PX4's fixed-wing Hold circles the point where it began at the current altitude. Here, per control
period::

    χ_c = γ + λ (π/2 + atan(k_o (d − R)/R))       course on the orbit's vector field (Beard & McLain),
                                                  γ the bearing from the centre, d the distance,
                                                  λ = +1 clockwise (seen from above), −1 counter-clockwise
    φ_c = λ atan(V_g²/(g R)) + k_χ (χ_c − χ)        bank: the orbit's bank plus a course correction
    θ_c = θ_trim + k_h (h_c − h)                  pitch holds the altitude
    δt  = δt_trim + k_V (V_c − V_a)               throttle holds the airspeed
    ω_sp from (φ_c − φ)/τ, (θ_c − θ)/τ and the coordinated-turn yaw rate g tan φ / V_a

and the body-rate setpoint ω_sp goes to the same rate loop that flies offboard setpoints. It is a
test vehicle's hold, not PX4's L1/NPFG and TECS controllers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fwctl.model.layout import STATE, rotation_from_state
from fwctl.model.rotation import R_to_euler

G = 9.80665


@dataclass
class Orbit:
    """A loiter circle: centre (north, east) m, altitude (m, up), radius (m), direction."""

    center_ne: tuple[float, float]
    altitude_m: float
    radius_m: float
    clockwise: bool = True


def orbit_through(position_ned: np.ndarray, course_rad: float, radius_m: float, clockwise: bool) -> Orbit:
    """The orbit tangent to a course at a position: the aircraft is on it, flying along it."""
    side = (math.pi / 2) if clockwise else (-math.pi / 2)  # centre to the right for a clockwise turn
    n = position_ned[0] + radius_m * math.cos(course_rad + side)
    e = position_ned[1] + radius_m * math.sin(course_rad + side)
    return Orbit((float(n), float(e)), float(-position_ned[2]), float(radius_m), clockwise)


class HoldController:
    """Loiter guidance and attitude loop → body-rate and thrust setpoints (module docstring)."""

    def __init__(self, airspeed_m_s: float, trim_pitch_rad: float, trim_throttle: float, *,
                 k_orbit: float = 2.0, k_course: float = 1.2, k_alt: float = 0.03, k_speed: float = 0.08,
                 tau_s: float = 0.5, max_bank_rad: float = math.radians(35.0), max_pitch_rad: float = 0.3):
        self.airspeed = airspeed_m_s
        self.trim_pitch, self.trim_throttle = trim_pitch_rad, trim_throttle
        self.k_orbit, self.k_course, self.k_alt, self.k_speed = k_orbit, k_course, k_alt, k_speed
        self.tau = tau_s
        self.max_bank, self.max_pitch = max_bank_rad, max_pitch_rad
        self.orbit: Orbit | None = None

    def setpoint(self, x: np.ndarray, airspeed_m_s: float) -> tuple[np.ndarray, float]:
        """Body-rate setpoint (rad/s, FRD) and thrust (0-1) for state ``x`` flying ``self.orbit``."""
        orb = self.orbit
        p, v = STATE.get(x, "p"), STATE.get(x, "v")
        roll, pitch, _ = R_to_euler(rotation_from_state(x))
        lam = 1.0 if orb.clockwise else -1.0
        dn, de = p[0] - orb.center_ne[0], p[1] - orb.center_ne[1]
        d = math.hypot(dn, de)
        gamma = math.atan2(de, dn)
        chi_c = gamma + lam * (math.pi / 2 + math.atan(self.k_orbit * (d - orb.radius_m) / orb.radius_m))
        chi = math.atan2(v[1], v[0])
        err = (chi_c - chi + math.pi) % (2 * math.pi) - math.pi
        vg2 = float(v[0] ** 2 + v[1] ** 2)
        phi_c = lam * math.atan(vg2 / (G * orb.radius_m)) + self.k_course * err
        phi_c = float(np.clip(phi_c, -self.max_bank, self.max_bank))
        theta_c = float(np.clip(self.trim_pitch + self.k_alt * (orb.altitude_m + p[2]), -self.max_pitch,
                                self.max_pitch))
        va = max(airspeed_m_s, 1.0)
        roll_rate = (phi_c - roll) / self.tau
        pitch_rate = (theta_c - pitch) / self.tau
        yaw_rate = G * math.tan(roll) / va
        omega = np.array([roll_rate - math.sin(pitch) * yaw_rate,
                          math.cos(roll) * pitch_rate + math.sin(roll) * math.cos(pitch) * yaw_rate,
                          -math.sin(roll) * pitch_rate + math.cos(roll) * math.cos(pitch) * yaw_rate])
        thrust = float(np.clip(self.trim_throttle + self.k_speed * (self.airspeed - airspeed_m_s), 0.0, 1.0))
        return omega, thrust
