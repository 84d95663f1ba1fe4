"""NPFG: PX4's nonlinear path-following guidance with excess-wind handling (horizontal plane).

The law of Stastny & Siegwart, "On Flying Backwards: Preventing Run-away of Small, Low-speed,
Fixed-wing UAVs in Strong Winds" (IROS 2019), as PX4's ``npfg`` library implements it (PX4
v1.14/1.15 ``src/lib/npfg/npfg.cpp``). All vectors are 2D (north, east), m and m/s; angles rad.

Per evaluation, with the closest path point p_c, its unit tangent t̂ and signed curvature κ
(positive for a clockwise (right) turn seen from above), ground velocity v_g, wind w, airspeed
V_a = |v_g − w|:

* track error e = t̂ × (p − p_c) (positive right of the path), bound
  e_b = V_g · T with the time constant T = ζ · P (P the adapted period, ζ NPFG_DAMPING);
* look-ahead angle θ_l = π/2 (|e|/e_b − 1)² (clamped), bearing b̂ = cos θ_l n̂_e + sin θ_l t̂,
  n̂_e pointing back to the path; track proximity sin² θ_l;
* bearing feasibility: 1 while the crosswind on the bearing stays below V_a − 1.5 m/s, falling
  smoothly to 0 when it reaches V_a (or the bearing points against a wind stronger than V_a);
* the air-velocity reference solves the wind triangle for b̂ at the nominal airspeed; when the
  bearing is infeasible the airspeed reference rises up to FW_AIRSPD_MAX (excess wind
  regulation), keeping FW_GND_SPD_MIN and a track-keeping minimum ground speed, and beyond that
  the infeasibility law points the air velocity to minimise the run-away;
* lateral acceleration a = k_P (v_a × v_a,ref) / |v_a,ref| with k_P = 4πζ/P (saturated at 90°
  heading error), plus the curvature feed-forward a_ff = V_a (1 + w·t̂ / √(V_a² − (w × t̂)²))
  · κ_p · max(v_g·t̂, 0), κ_p = κ / (1 − κ e), ramped in by track proximity and feasibility.

In still air on a circle of radius R flown at V on track, a_ff = V²/R (the centripetal
acceleration) and a = 0 from the feedback; on a straight line an offset e gives a bearing
angle θ_l towards the path and a = k_P V sin(heading error). The roll setpoint is
atan(a / g), limited to FW_R_LIM and slewed at FW_PN_R_SLEW_MAX.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fwctl.control.px4.params import Px4Params

EPSILON = 1e-6
MIN_RADIUS = 0.5  # m
NTE_FRACTION = 0.5  # normalised track error at which the track-keeping ground speed is in full
AIRSPEED_BUFFER = 1.5  # m/s, width of the feasibility transition
G = 9.80665  # PX4's CONSTANTS_ONE_G


def cross2(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


@dataclass
class NpfgOutput:
    """One evaluation: lateral acceleration (m/s², + right), its curvature feed-forward part,
    airspeed reference (m/s), signed track error (m), track error bound (m), bearing feasibility
    (combined, 0..1), track proximity (0..1), adapted period (s), roll setpoint (rad)."""

    lateral_accel: float
    lateral_accel_ff: float
    airspeed_ref: float
    track_error: float
    track_error_bound: float
    feasibility: float
    track_proximity: float
    period: float
    roll_setpoint: float
    bearing: np.ndarray


class Npfg:
    """NPFG with PX4's parameters (module docstring). ``step`` is one guidance update."""

    def __init__(self, params: Px4Params):
        self.p = params
        self.roll_setpoint = 0.0

    # --- the pieces, as named in the law --------------------------------------------------------
    def wind_factor(self, airspeed: float, wind_speed: float) -> float:
        if wind_speed > airspeed or airspeed < EPSILON:
            return 2.0
        return 2.0 * (1.0 - math.sqrt(1.0 - min(1.0, wind_speed / airspeed)))

    def period_lower_bound(self, air_turn_rate: float, wind_factor: float, feas_on_track: float) -> float:
        zeta = self.p.NPFG_DAMPING
        lb = math.pi * self.p.NPFG_ROLL_TC / zeta
        if air_turn_rate * wind_factor < EPSILON or zeta < 0.5:
            return lb
        curved = 4.0 * math.pi * self.p.NPFG_ROLL_TC * zeta
        return curved * feas_on_track + (1.0 - feas_on_track) * lb

    def period_upper_bound(self, air_turn_rate: float, wind_factor: float, feas_on_track: float) -> float:
        if air_turn_rate * wind_factor * feas_on_track > EPSILON:
            return 4.0 * math.pi * self.p.NPFG_DAMPING / (air_turn_rate * wind_factor * feas_on_track)
        return math.inf

    @staticmethod
    def track_error_bound(ground_speed: float, time_const: float) -> float:
        if ground_speed > 1.0:
            return ground_speed * time_const
        return 0.5 * time_const * (ground_speed * ground_speed + 1.0)

    @staticmethod
    def look_ahead_angle(normalized_track_error: float) -> float:
        return 0.5 * math.pi * (normalized_track_error - 1.0) ** 2

    @staticmethod
    def bearing_vector(unit_tangent, look_ahead: float, signed_track_error: float) -> np.ndarray:
        right = np.array([-unit_tangent[1], unit_tangent[0]])  # 90° clockwise of the tangent (NED: to the right)
        to_track = -(-1.0 if signed_track_error < 0.0 else 1.0) * right  # back towards the path
        return math.cos(look_ahead) * to_track + math.sin(look_ahead) * np.asarray(unit_tangent)

    @staticmethod
    def bearing_feasibility(wind_cross_bearing: float, wind_dot_bearing: float, airspeed: float,
                            wind_speed: float) -> float:
        w_x = wind_speed if wind_dot_bearing < 0.0 else abs(wind_cross_bearing)
        s = math.sin(0.5 * math.pi * min(max((airspeed - w_x) / AIRSPEED_BUFFER, 0.0), 1.0))
        return s * s

    @staticmethod
    def bearing_is_feasible(wind_cross_bearing: float, wind_dot_bearing: float, airspeed: float,
                            wind_speed: float) -> bool:
        return abs(wind_cross_bearing) < airspeed and (wind_dot_bearing > 0.0 or wind_speed < airspeed)

    @staticmethod
    def project_airspeed_on_bearing(airspeed: float, wind_cross_bearing: float) -> float:
        return math.sqrt(max(airspeed * airspeed - wind_cross_bearing * wind_cross_bearing, 0.0))

    @staticmethod
    def solve_wind_triangle(wind_cross_bearing: float, airsp_dot_bearing: float, bearing) -> np.ndarray:
        return np.array([airsp_dot_bearing * bearing[0] - wind_cross_bearing * bearing[1],
                         wind_cross_bearing * bearing[0] + airsp_dot_bearing * bearing[1]])

    @staticmethod
    def infeasible_air_vel_ref(wind, bearing, wind_speed: float, airspeed: float) -> np.ndarray:
        v = math.sqrt(max(wind_speed * wind_speed - airspeed * airspeed, 0.0)) * np.asarray(bearing) - wind
        n = float(np.linalg.norm(v))
        return v / n * airspeed if n > EPSILON else np.asarray(bearing) * airspeed

    def adapt_period(self, ground_speed, airspeed, wind_speed, track_error, curvature, feas_on_track) -> float:
        p = self.p
        period = p.NPFG_PERIOD
        air_turn_rate = abs(curvature * airspeed)
        wf = self.wind_factor(airspeed, wind_speed)
        if p.NPFG_LB_PERIOD and p.NPFG_ROLL_TC > EPSILON:
            lb = self.period_lower_bound(air_turn_rate, wf, feas_on_track) * p.NPFG_PERIOD_SF
            period = max(lb, period)
            if p.NPFG_UB_PERIOD:
                ub = self.period_upper_bound(air_turn_rate, wf, feas_on_track)
                if math.isfinite(ub) and period > ub:
                    adapted = max(lb, ub)
                    tc = period * p.NPFG_DAMPING
                    nte = min(max(track_error / self.track_error_bound(ground_speed, tc), 0.0), 1.0)
                    prox = math.sin(self.look_ahead_angle(nte)) ** 2
                    period = adapted * prox + (1.0 - prox) * period  # ramp in near the track
        return period

    def min_ground_speed(self, normalized_track_error: float, feas: float) -> float:
        p = self.p
        tk = 0.0
        if p.NPFG_TRACK_KEEP and p.NPFG_WIND_REG:
            tk = (1.0 - feas) * p.NPFG_GSP_MAX_TK * min(max(normalized_track_error / NTE_FRACTION, 0.0), 1.0)
        desired = p.FW_GND_SPD_MIN if (p.NPFG_EN_MIN_GSP and p.NPFG_WIND_REG) else 0.0
        return max(tk, desired)

    def ref_air_velocity(self, wind, bearing, wxb: float, wdb: float, wind_speed: float, min_gsp: float,
                         airspeed_nom: float, airspeed_max: float) -> np.ndarray:
        p = self.p
        reg = bool(p.NPFG_WIND_REG)
        if min_gsp > wdb and (p.NPFG_EN_MIN_GSP or p.NPFG_TRACK_KEEP) and reg:
            airspeed_min = math.hypot(min_gsp - wdb, wxb)  # airspeed giving the minimum ground speed
            if airspeed_min > airspeed_max:
                if self.bearing_is_feasible(wxb, wdb, airspeed_max, wind_speed):
                    return self.solve_wind_triangle(wxb, self.project_airspeed_on_bearing(airspeed_max, wxb), bearing)
                return self.infeasible_air_vel_ref(wind, bearing, wind_speed, airspeed_max)
            V = airspeed_min if airspeed_min > airspeed_nom else airspeed_nom
            return self.solve_wind_triangle(wxb, self.project_airspeed_on_bearing(V, wxb), bearing)
        if self.bearing_is_feasible(wxb, wdb, airspeed_nom, wind_speed):
            return self.solve_wind_triangle(wxb, self.project_airspeed_on_bearing(airspeed_nom, wxb), bearing)
        if self.bearing_is_feasible(wxb, wdb, airspeed_max, wind_speed) and reg:
            if wdb <= 0.0:
                return np.array(wind, dtype=float)  # regulate, but do not overcome, the excess wind
            return self.solve_wind_triangle(wxb, 0.0, bearing)  # least airspeed: at right angles
        return self.infeasible_air_vel_ref(wind, bearing, wind_speed, airspeed_max if reg else airspeed_nom)

    def lateral_accel_ff(self, unit_tangent, ground_vel, wdt: float, wxt: float, airspeed: float,
                         signed_track_error: float, curvature: float) -> float:
        kappa_p = curvature / max(1.0 - curvature * signed_track_error, abs(curvature) * MIN_RADIUS)
        v_t = max(float(np.dot(ground_vel, unit_tangent)), 0.0)
        speed_ratio = 1.0 + wdt / max(self.project_airspeed_on_bearing(airspeed, wxt), EPSILON)
        return airspeed * speed_ratio * kappa_p * v_t

    # --- the law ---------------------------------------------------------------------------------
    def evaluate(self, pos, ground_vel, wind, path_point, unit_tangent, curvature: float,
                 airspeed_nom: float, airspeed_max: float) -> NpfgOutput:
        """Lateral acceleration and airspeed reference for following the path through
        ``path_point`` (the closest point, 2D) with ``unit_tangent`` and signed ``curvature``
        (1/m, + right turn), at position ``pos``, ground velocity and wind (2D NE)."""
        pz = self.p
        pos, vg, w = (np.asarray(a, dtype=float)[:2] for a in (pos, ground_vel, wind))
        t = np.asarray(unit_tangent, dtype=float)[:2]
        t = t / max(float(np.linalg.norm(t)), EPSILON)
        gsp = float(np.linalg.norm(vg))
        air_vel = vg - w
        va = float(np.linalg.norm(air_vel))
        wsp = float(np.linalg.norm(w))
        e = cross2(t, pos - np.asarray(path_point, dtype=float)[:2])
        wxt, wdt = cross2(w, t), float(w @ t)
        feas_on_track = self.bearing_feasibility(wxt, wdt, va, wsp)
        period = self.adapt_period(gsp, va, wsp, abs(e), curvature, feas_on_track)
        zeta = pz.NPFG_DAMPING
        k_p = 4.0 * math.pi * zeta / period
        tc = period * zeta
        e_b = self.track_error_bound(gsp, tc)
        nte = min(max(abs(e) / e_b, 0.0), 1.0)
        la = self.look_ahead_angle(nte)
        bearing = self.bearing_vector(t, la, e)
        prox = math.sin(la) ** 2
        wxb, wdb = cross2(w, bearing), float(w @ bearing)
        feas = self.bearing_feasibility(wxb, wdb, va, wsp)
        feas_c = feas * feas_on_track
        min_gsp = self.min_ground_speed(nte, feas_c)
        v_ref = self.ref_air_velocity(w, bearing, wxb, wdb, wsp, min_gsp, airspeed_nom, airspeed_max)
        va_ref = float(np.linalg.norm(v_ref))
        if float(air_vel @ v_ref) < 0.0:  # more than 90° heading error: hold the maximum command
            a_fb = k_p * (va if cross2(air_vel, v_ref) >= 0.0 else -va)
        else:
            a_fb = k_p * cross2(air_vel, v_ref) / max(va_ref, EPSILON)
        a_ff = self.lateral_accel_ff(t, vg, wdt, wxt, va, e, curvature)
        a = a_fb + feas_c * prox * a_ff
        return NpfgOutput(a, a_ff, va_ref, e, e_b, feas_c, prox, period, self.roll_setpoint, bearing)

    def step(self, dt: float, *args, **kwargs) -> NpfgOutput:
        """:meth:`evaluate`, then the roll setpoint atan(a/g), limited to FW_R_LIM and slewed at
        FW_PN_R_SLEW_MAX over ``dt`` (s)."""
        out = self.evaluate(*args, **kwargs)
        lim = math.radians(self.p.FW_R_LIM)
        roll = min(max(math.atan(out.lateral_accel / G), -lim), lim)
        slew = math.radians(self.p.FW_PN_R_SLEW_MAX)
        if dt > 0 and slew > 0:
            roll = min(max(roll, self.roll_setpoint - slew * dt), self.roll_setpoint + slew * dt)
        if math.isfinite(roll):
            self.roll_setpoint = roll
        out.roll_setpoint = self.roll_setpoint
        return out
