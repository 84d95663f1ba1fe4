"""Steady-trim references: straight or turning trim flight in the air mass, drifting with the wind.

A dynamically feasible reference that needs no planner (the NMPC benchmark's reference, and a
built-in for tests): the trimmed aircraft flies a circle (or a line) in the air mass while the
air mass moves with a constant wind, so over ground it traces a trochoid.
"""

from __future__ import annotations

import numpy as np

from fwctl.aircraft import Aircraft
from fwctl.control.nmpc import Horizon
from fwctl.model.layout import STATE, make_state, rotation_from_state
from fwctl.model.rotation import R_to_euler, rz
from fwctl.model.trim import trim


class SteadyTrimReference:
    """x_ref(t) of a steady trim at airspeed V (m/s), turn radius r (m, + right, None straight)."""

    def __init__(self, aircraft: Aircraft, airspeed_m_s: float, *, turn_radius_m: float | None = None,
                 wind_ned=(0.0, 0.0, 0.0), p0_ned=(0.0, 0.0, -100.0), coordination: str = "lateral_force",
                 initial_heading: str = "velocity"):
        """``initial_heading``: at t = 0 the air-relative velocity points north (``"velocity"``)
        or the body x axis has zero yaw (``"body"``, as the benchmark anchor)."""
        self.trim = trim(aircraft, airspeed_m_s, turn_radius_m=turn_radius_m,
                         coordination=coordination).require_feasible()
        self.wind = np.asarray(wind_ned, dtype=float)
        self.p0 = np.asarray(p0_ned, dtype=float)
        self.va0 = STATE.get(self.trim.x, "v").copy()
        self.R0 = rotation_from_state(self.trim.x)
        if initial_heading == "body":
            Rz = rz(-float(R_to_euler(self.R0)[2]))
            self.R0 = Rz @ self.R0
            self.va0 = Rz @ self.va0
        elif initial_heading != "velocity":
            raise ValueError(f"initial_heading must be 'velocity' or 'body', got {initial_heading!r}")
        self.omega = STATE.get(self.trim.x, "omega").copy()
        self.u = self.trim.u.copy()

    def state(self, t: float) -> np.ndarray:
        w = self.trim.turn_rate_rad_s
        if abs(w) < 1e-12:
            pa = self.va0 * t
            Rz = np.eye(3)
        else:
            s, c = np.sin(w * t), np.cos(w * t)
            A = np.array([[s, -(1 - c), 0.0], [1 - c, s, 0.0], [0.0, 0.0, w * t]]) / w
            pa = A @ self.va0
            Rz = rz(w * t)
        return make_state(self.p0 + pa + self.wind * t, Rz @ self.va0 + self.wind, Rz @ self.R0, self.omega)

    def horizon(self, t: float, N: int, dt: float) -> Horizon:
        xr = np.stack([self.state(t + k * dt) for k in range(N + 1)])
        return Horizon(xr, np.tile(self.u, (N, 1)))
