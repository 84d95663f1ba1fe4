"""The NMPC as the controller block of ``fwctl sim`` (:mod:`fwctl.sim.controller`).

Per control period (``TrackingController.step``)::

    ref = sampler.horizon(t, x̂, ŵ)        reference sampling (time / wind-aware / wind-triangle)
    res = nmpc.step(x̂, ref, ŵ)            NMPC solved to convergence
    [rates] u = rate_loop(ω_sp, x̂)        optional PX4-like inner rate loop (RateController)

A solver failure never stops the flight: the NMPC falls back to its shifted previous solution,
and the command carries a note for the flight record.
"""

from __future__ import annotations

import numpy as np

from fwctl.aircraft import Aircraft
from fwctl.control.nmpc import NMPC
from fwctl.control.sampling import ReferenceSampler
from fwctl.model.layout import INPUT, STATE
from fwctl.sim.controller import Command


class RateController:
    """PX4-like fixed-wing body-rate loop between the NMPC and the surfaces.

    Input: body-rate setpoints ω_sp (rad/s, from the optimal solution) and a collective thrust
    setpoint (the optimal throttle). Output per surface (PX4's structure, gains from the model)::

        δ = δ_trim + k(V) (ω_sp + k_p e) + k(V) k_i ∫e,   e = ω_sp − ω,   k(V) = k_ff / V

    where k_ff/V is the steady-state deflection per unit rate of that axis (−C_lp b/(2 C_lδa),
    −C_mq c/(2 C_mδe), −C_nr b/(2 C_nδr)) and δ_trim the level trim at the plan's airspeed (PX4's
    TRIM_* parameters). Updated at ``rate_hz`` (held in between, as slow actuator updates).
    """

    AXES = (("delta_a", "p"), ("delta_e", "q"), ("delta_r", "r"))

    def __init__(self, aircraft: Aircraft, rate_hz: float, trim_u, *, kp: float = 1.5, ki: float = 3.0):
        a = aircraft.aero
        b, c = aircraft.geometry.span_m, aircraft.geometry.chord_m
        self.period = 1.0 / rate_hz
        self.kp, self.ki = kp, ki
        self.lo, self.hi = aircraft.input_lower, aircraft.input_upper
        self.trim_u = np.asarray(trim_u, dtype=float)
        k_ff = {"p": -a.C_l_p * b / (2 * a.C_l_delta_a) if a.C_l_delta_a else 0.0,
                "q": -a.C_m_q * c / (2 * a.C_m_delta_e) if a.C_m_delta_e else 0.0,
                "r": (-a.C_n_r * b / (2 * a.C_n_delta_r)) if (a.C_n_delta_r and aircraft.has_rudder) else 0.0}
        self._u_idx = np.array([INPUT.index(ch) for ch, _ in self.AXES])
        self._w_idx = np.array([STATE.element_names[STATE.slice("omega")].index(ax) for _, ax in self.AXES])
        self._k_ff = np.array([k_ff[ax] for _, ax in self.AXES])
        self.integral = np.zeros(3)
        self._last_t = None
        self._u = None

    def command(self, t_s: float, omega_sp, omega, airspeed: float, thrust_sp: float) -> np.ndarray:
        if self._u is not None and t_s - self._last_t < self.period - 1e-9:
            self._u[INPUT.index("delta_t")] = thrust_sp
            return self._u
        dt = 0.0 if self._last_t is None else t_s - self._last_t
        self._last_t = t_s
        w_sp = np.asarray(omega_sp)[self._w_idx]
        e = w_sp - np.asarray(omega)[self._w_idx]
        self.integral = np.clip(self.integral + e * dt, -1.0, 1.0)
        k = self._k_ff / max(airspeed, 1.0)
        u = self.trim_u.copy()
        u[INPUT.index("delta_t")] = thrust_sp
        u[self._u_idx] += k * (w_sp + self.kp * e + self.ki * self.integral)
        self._u = np.clip(u, self.lo, self.hi)
        return self._u


class TrackingController:
    """Reference sampling, the NMPC and (``rate_loop`` given) the inner rate loop as one block.

    ``control_period_s``: the period (s) by which the sampler's path parameter advances per
    step. With a rate loop, the body-rate setpoint is the optimal trajectory's ω
    ``rate_setpoint_lead_s`` (s) ahead (its first node is the measured rate itself, which would
    give the inner loop nothing to do); without one it is the ω of the second node.
    """

    def __init__(self, nmpc: NMPC, sampler: ReferenceSampler, *, control_period_s: float,
                 rate_loop: RateController | None = None, rate_setpoint_lead_s: float = 0.1):
        self.nmpc = nmpc
        self.sampler = sampler
        self.control_period_s = control_period_s
        self.rate_loop = rate_loop
        self.rate_setpoint_lead_s = rate_setpoint_lead_s
        self._omega = STATE.slice("omega")
        self._i_thrust = INPUT.index("delta_t")

    def step(self, t_s: float, x_hat: np.ndarray, wind_est: np.ndarray, *, predicted: np.ndarray | None = None,
             ahead_s: float = 0.0) -> Command:
        """One period from the estimate ``x_hat``; ``predicted``: that state carried ``ahead_s``
        (s) forward (over a link's dead time), which the NMPC then solves from, against the
        reference that far ahead (:meth:`ReferenceSampler.horizon`)."""
        mpc = self.nmpc
        sampled = self.sampler.horizon(t_s, x_hat, wind_est, advance_s=self.control_period_s, ahead_s=ahead_s)
        res = mpc.step(x_hat if predicted is None else predicted, sampled.horizon, wind_est)
        u_cmd = res.u.copy()
        om = self._omega
        if self.rate_loop is not None:
            om_sp = self.lead_rate_setpoint(res)
            va_hat = float(np.linalg.norm(STATE.get(x_hat, "v") - wind_est))
            u_cmd = self.rate_loop.command(t_s, om_sp, STATE.get(x_hat, "omega"), va_hat, res.u[self._i_thrust])
        else:
            om_sp = res.predicted_states[1, om]
        note = (f"NMPC fallback at t = {t_s:.2f} s ({res.status_name}); shifted previous solution applied"
                if res.fallback else None)
        return Command(u=u_cmd, omega_sp=om_sp, sampled=sampled, result=res, note=note)

    def lead_rate_setpoint(self, res) -> np.ndarray:
        """The body-rate setpoint (rad/s, FRD) of a solve for a rate loop: the optimal trajectory's
        ω ``rate_setpoint_lead_s`` ahead (linear between its first two nodes)."""
        om = self._omega
        frac = min(self.rate_setpoint_lead_s / self.nmpc.dt, 1.0)
        return (1 - frac) * res.predicted_states[0, om] + frac * res.predicted_states[1, om]


class ScheduledTracking:
    """The NMPC tracking one path at a schedule of trim airspeeds (identification flights at
    several airspeeds in one flight).

    ``segments`` = [(start_s, make_controller)] in time order, the first starting at or before
    the first step; ``make_controller(s0_m)`` builds the :class:`TrackingController` of that
    segment (the same geometry at the segment's airspeed, sharing one NMPC) starting at arc
    length ``s0_m`` (m), so the reference continues where the previous segment's left it. The
    switch is a step in the reference airspeed that the NMPC flies out, as a pilot changing the
    airspeed setpoint would.
    """

    def __init__(self, segments):
        self._segments = sorted(segments, key=lambda seg: seg[0])
        if not self._segments:
            raise ValueError("a schedule needs at least one segment")
        self._index = 0
        self.current: TrackingController = self._segments[0][1](0.0)

    @property
    def sampler(self) -> ReferenceSampler:
        return self.current.sampler

    @property
    def segment(self) -> int:
        """Index of the segment being flown."""
        return self._index

    def step(self, t_s: float, x_hat: np.ndarray, wind_est: np.ndarray) -> Command:
        while self._index + 1 < len(self._segments) and t_s >= self._segments[self._index + 1][0] - 1e-9:
            self._index += 1
            self.current = self._segments[self._index][1](self.current.sampler.s)
        return self.current.step(t_s, x_hat, wind_est)
