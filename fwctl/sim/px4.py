"""The PX4-style baseline as the controller block of the closed loop (:mod:`fwctl.sim.controller`).

Per control period (:meth:`Px4StyleController.step`), on the same plan the NMPC flies::

    s      = closest point of the path to x̂ (local projection from the previous one)
    V_sp   the plan's airspeed, limited to [FW_AIRSPD_MIN √n, FW_AIRSPD_MAX], n the load factor
           of the previous roll setpoint (PX4's adaptation, :mod:`fwctl.control.px4.airspeed`)
    NPFG   (p, v_g, ŵ_h, path point, horizontal tangent and curvature at s; V_sp) → roll
           setpoint, airspeed reference (V_sp, raised only in excess wind)
    TECS   (altitude, climb rate, airspeed; the path's altitude and climb rate at s) → pitch
           setpoint (+ FW_PSP_OFF) and throttle
    attitude loops (roll, pitch, coordinated-turn yaw) → body-rate setpoint
    rate loops with airspeed scaling → normalised torques → surfaces (the aircraft's PX4 map)

The flight starts trimmed on the path (:func:`run_px4`), as a vehicle already flying it, so the
first roll setpoint is NPFG's own rather than slewed at FW_PN_R_SLEW_MAX from the 0 NPFG holds
at power-on: slewed, a start in a 37° bank (the J-3 Cub's on the 150 m circle in 10 m/s wind)
first rolls 8° towards wings level (the roll-rate setpoint at −FW_R_RMAX), and the track error
that leaves is flown back at FW_R_LIM. The wind it sees is the horizontal part of the wind
estimate, as PX4's estimator provides (no vertical wind). The airspeed is |v − ŵ| of the
estimate. The reference it records (and the score compares with) is the plan's reference at the
closest path point: its position (so the position error is the distance to the path) and the
plan's airspeed; the cross-track and airspeed metrics mean the same as for the NMPC. The chain
runs at the control period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fwctl.aircraft import Aircraft
from fwctl.control.px4.airspeed import AirspeedSetpoint
from fwctl.control.px4.attitude import AttitudeController, RateController
from fwctl.control.px4.npfg import Npfg, NpfgOutput
from fwctl.control.px4.params import Px4Params
from fwctl.control.px4.tecs import Tecs, TecsOutput
from fwctl.control.sampling import NominalTable
from fwctl.model.layout import STATE, rotation_from_state
from fwctl.model.rotation import R_to_euler
from fwctl.plan.plan import Plan
from fwctl.sim.closed_loop import ClosedLoop, Scenario, SimStats, start_on_plan
from fwctl.sim.controller import Command


@dataclass
class PathReference:
    """The reference row a path follower records: REFERENCE_FIELDS columns (one node) at the
    closest path point (what the flight record reads as ``sampled.reference``)."""

    reference: dict
    npfg: NpfgOutput
    tecs: TecsOutput


def horizontal_path_geometry(d1: np.ndarray, d2: np.ndarray) -> tuple[np.ndarray, float, float]:
    """(unit horizontal tangent (2,), signed horizontal curvature (1/m, + right turn in NED), climb
    per horizontal metre) from dp/ds and d²p/ds² (NED)."""
    th = d1[:2]
    n = float(np.hypot(th[0], th[1]))
    if n < 1e-9:
        return np.array([1.0, 0.0]), 0.0, 0.0
    kappa = float(th[0] * d2[1] - th[1] * d2[0]) / n ** 3
    return th / n, kappa, float(-d1[2] / n)


class Px4StyleController:
    """NPFG + TECS + attitude + rate loops on ``plan`` with ``params`` (module docstring).

    ``control_period_s``: the loop period (s). ``s0_m``: where on the path to start looking for
    the closest point."""

    def __init__(self, plan: Plan, params: Px4Params, *, control_period_s: float, s0_m: float = 0.0):
        self.plan = plan
        self.params = params
        self.aircraft: Aircraft = plan.aircraft
        self.dt = float(control_period_s)
        self.airspeed = AirspeedSetpoint(params)
        self.npfg = Npfg(params)
        self.tecs = Tecs(params)
        self.attitude = AttitudeController(params)
        self.rates = RateController(params, has_yaw=self.aircraft.has_rudder)
        self._map = self.aircraft.actuator_map.px4
        self._table = NominalTable(plan)
        self._sigma_fn = plan.sigma_fn
        self.s = float(s0_m)
        self._started = False

    def _closest(self, p: np.ndarray, v: np.ndarray) -> tuple[float, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """The closest path point's arc length (m) and (p, dp/ds, d²p/ds²) there: Newton on
        (p(s) − p)·p'(s) = 0 from the previous point advanced by the along-track speed (a local
        minimum, so a helix's turns and a figure's crossings are not confused); steps are limited
        to 20 m."""
        path, fn = self.plan.path, self._sigma_fn
        s = self.s
        if self._started:
            s += float(v @ path.eval_s(np.array([s]), 1, sigma_fn=fn)[1][0]) * self.dt
        for _ in range(6):
            pc, d1, d2 = (a[0] for a in path.eval_s(np.array([s]), 2, sigma_fn=fn))
            e = pc - p
            f, fp = float(e @ d1), float(d1 @ d1 + e @ d2)
            step = -f / fp if fp > 0.1 else -f
            step = min(max(step, -20.0), 20.0)
            s_new = s + step if path.closed else min(max(s + step, 0.0), self.plan.length_m)
            done = abs(s_new - s) < 1e-6
            s = s_new
            if done:
                break
        return s, tuple(a[0] for a in path.eval_s(np.array([s]), 2, sigma_fn=fn))

    def step(self, t_s: float, x_hat: np.ndarray, wind_est: np.ndarray) -> Command:
        prm = self.params
        dt = self.dt
        w = np.array([wind_est[0], wind_est[1], 0.0])  # PX4's wind estimate is horizontal
        p, v, om = STATE.get(x_hat, "p"), STATE.get(x_hat, "v"), STATE.get(x_hat, "omega")
        roll, pitch, _ = R_to_euler(rotation_from_state(x_hat))
        va = float(np.linalg.norm(v - w))
        first = not self._started
        self.s, (pc, d1, d2) = self._closest(p, v)
        self._started = True
        t_h, kappa, slope = horizontal_path_geometry(d1, d2)
        # the plan's airspeed, raised to FW_AIRSPD_MIN √n of the previous roll setpoint (PX4)
        airspeed_sp = self.airspeed.step(dt, self.plan.airspeed_m_s, self.npfg.roll_setpoint)
        # the flight starts trimmed on the path, as a vehicle already flying it: the first roll
        # setpoint is NPFG's own, not slewed from the 0 NPFG holds at power-on (module docstring)
        nav = self.npfg.step(0.0 if first else dt, p[:2], v[:2], w[:2], pc[:2], t_h, kappa,
                             airspeed_nom=airspeed_sp, airspeed_max=prm.FW_AIRSPD_MAX)
        along = max(float(v[:2] @ t_h), 0.0)
        tecs = self.tecs.step(dt, altitude=-float(p[2]), altitude_rate=-float(v[2]), airspeed=va,
                              altitude_sp=-float(pc[2]), altitude_rate_ff=slope * along,
                              airspeed_sp=nav.airspeed_ref, roll_setpoint=nav.roll_setpoint)
        pitch_sp = tecs.pitch_setpoint + math.radians(prm.FW_PSP_OFF)
        omega_sp = self.attitude.step(nav.roll_setpoint, pitch_sp, roll, pitch, va)
        torque = self.rates.step(dt, omega_sp, om, va)
        u = self._map.from_controls(np.r_[torque, tecs.throttle_setpoint], self.aircraft.actuators)[0]
        ref = self._table.evaluate(np.array([self.s]), pc[None, :])
        ref["airspeed_m_s"] = np.array([self.plan.airspeed_m_s])
        return Command(u=u, omega_sp=omega_sp, sampled=PathReference(ref, nav, tecs))


def run_px4(plan: Plan, scenario: Scenario, params: Px4Params, *, plant_aircraft: Aircraft | None = None,
            recorder=None, progress=None, excitation=None, plant=None) -> SimStats:
    """Fly ``plan`` under ``scenario`` with the PX4-style baseline (the counterpart of
    :func:`fwctl.sim.closed_loop.run`). The flight starts on the plan's wind-triangle reference
    at s = 0 for the estimated wind (trimmed in the wind, as every strategy of a sweep starts); in
    a wind not weaker than the airspeed, where no wind triangle exists, on the still-air reference
    carried by the wind (NPFG's excess-wind handling then takes over). With the scenario's start
    ``trim-on-plan``: where the NMPC starts (:func:`fwctl.sim.closed_loop.start_on_plan`). KeyboardInterrupt stops the
    loop and returns the statistics so far (``interrupted``)."""
    ctrl = Px4StyleController(plan, params, control_period_s=scenario.control_period_s)
    loop = ClosedLoop(scenario, plan.aircraft, ctrl, nominal_airspeed_m_s=plan.airspeed_m_s,
                      plant_aircraft=plant_aircraft, excitation=excitation, recorder=recorder, plant=plant)
    w0 = loop.wind.wind_ned(0.0, np.zeros(3), plan.airspeed_m_s)
    w_est = loop.wind_estimator.estimate(0.0, w0, 0.0)
    w_h = np.array([w_est[0], w_est[1], 0.0])
    if scenario.start == "trim-on-plan":
        x0, u0 = start_on_plan(plan, scenario)
        loop.start(x0, u0)
        return loop.fly(progress)
    if float(np.linalg.norm(w_h)) < 0.95 * plan.airspeed_m_s:
        ref0 = plan.reference_at(np.array([0.0]), w_h, sampling="wind-triangle")
        x0 = ref0["x"][0].copy()
    else:
        ref0 = plan.reference_at(np.array([0.0]), np.zeros(3), sampling="wind-triangle")
        x0 = ref0["x"][0].copy()
        x0[STATE.slice("v")] += w_h
    x0[STATE.slice("p")] += np.asarray(scenario.initial_offset_ned)
    loop.start(x0, ref0["u"][0])
    return loop.fly(progress)
