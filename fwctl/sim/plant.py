"""The simulated aircraft: the dynamics core integrated at a fine step (default 1 kHz).

``plant.step(actuators, u_cmd, dt, wind_fn)`` advances the true state by one control period
``dt`` (s) in one compiled call of RK4 steps of ``plant.dt_s``, sampling the wind at every
sub-step (zero-order hold over one sub-step) and holding the actuator positions that
``actuators`` produce. R is re-orthonormalised after every
call (SVD projection onto SO(3)), which bounds the drift RK4 would otherwise accumulate.
A perturbed plant (scaled coefficients, mass, inertia) is built with :func:`perturbed_aircraft`.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from fwctl.aircraft import AERO_COEFFICIENTS, Aircraft
from fwctl.codegen import compiled_direct
from fwctl.errors import SolverError
from fwctl.model.dynamics import NP, forces_function, rk4_expr
from fwctl.model.layout import NU, NX, STATE, orthonormalize

_PLANT_CACHE: dict = {}


def _plant_step_function(n: int):
    """n RK4 steps in one call, with per-step inputs U (4 x n) and winds W (3 x n)."""
    key = ("rk4", n)
    if key not in _PLANT_CACHE:
        x, p = ca.SX.sym("x", NX), ca.SX.sym("params", NP)
        U, W, h = ca.SX.sym("U", NU, n), ca.SX.sym("W", 3, n), ca.SX.sym("h")
        step = ca.Function("rk4_1", [x, U[:, 0], W[:, 0], p, h], [rk4_expr(x, U[:, 0], W[:, 0], p, h, 1)])
        xk = x
        for i in range(n):
            xk = step(xk, U[:, i], W[:, i], p, h)
        f = ca.Function(f"fwctl_plant_rk4_x{n}", [x, U, W, p, h], [xk])
        _PLANT_CACHE[key] = compiled_direct(f)[0]
    if "forces" not in _PLANT_CACHE:
        x, u, w, p = ca.SX.sym("x", NX), ca.SX.sym("u", NU), ca.SX.sym("wind", 3), ca.SX.sym("params", NP)
        ff = forces_function()
        outs = ff.call({"x": x, "u": u, "wind": w, "params": p})
        g = ca.Function("fwctl_plant_forces", [x, u, w, p],
                        [outs["specific_force_body"], outs["omega_dot"], outs["airspeed"], outs["alpha"], outs["beta"]])
        _PLANT_CACHE["forces"] = compiled_direct(g)[0]
    return _PLANT_CACHE[key], _PLANT_CACHE["forces"]


@dataclass
class Measurements:
    """Quantities of the true state an IMU/air-data system would see (body FRD, SI)."""

    specific_force_body: np.ndarray
    omega_dot: np.ndarray
    airspeed_m_s: float
    alpha_rad: float
    beta_rad: float


class Plant:
    """True aircraft state and its integration (``x`` in the named state layout)."""

    def __init__(self, aircraft: Aircraft, x0: np.ndarray, *, dt_s: float = 0.001, period_s: float = 0.01):
        if dt_s <= 0:
            raise ValueError("plant step must be positive")
        self.aircraft = aircraft
        self.params = aircraft.param_vector()
        self.dt_s = dt_s
        self.n_sub = max(1, int(round(period_s / dt_s)))
        self.x = np.array(x0, dtype=float)
        self._rk4, self._forces = _plant_step_function(self.n_sub)
        self._rk4.set(3, self.params)
        self._rk4.set(4, dt_s)
        self._forces.set(3, self.params)
        self._U = np.zeros((NU, self.n_sub), order="F")
        self._W = np.zeros((3, self.n_sub), order="F")

    def step(self, actuators, u_cmd: np.ndarray, duration_s: float, wind_fn) -> np.ndarray:
        """Advance ``duration_s`` (a whole control period) in RK4 sub-steps of ``dt_s``.

        ``actuators.step(u_cmd, dt)`` gives the applied input of each sub-step (actuator dynamics do
        not depend on the state) and ``wind_fn(t_offset)`` the wind of each sub-step (s after the
        start of the period), sampled with the state at the start of the period (the aircraft moves ~0.2 m in 10 ms, against
        turbulence scales of 50-200 m). Returns the last applied input."""
        n = max(1, int(round(duration_s / self.dt_s)))
        if n != self.n_sub:
            raise ValueError(f"plant built for {self.n_sub} sub-steps per call, asked for {n}")
        for i in range(n):
            self._U[:, i] = actuators.step(u_cmd, self.dt_s)
            self._W[:, i] = wind_fn(i * self.dt_s)
        rk4 = self._rk4
        rk4.set(0, self.x)
        rk4.set(1, self._U)
        rk4.set(2, self._W)
        rk4.evaluate()
        self.x = rk4.out[0][:, 0].copy()
        u_app = self._U[:, -1].copy()
        if not np.all(np.isfinite(self.x)):
            raise SolverError("plant state became non-finite (the aircraft left the model's validity)")
        self.x = orthonormalize(self.x)
        return u_app

    def measure(self, u: np.ndarray, wind: np.ndarray) -> Measurements:
        f = self._forces
        f.set(0, self.x)
        f.set(1, u)
        f.set(2, wind)
        f.evaluate()
        o = f.out
        return Measurements(o[0][:, 0].copy(), o[1][:, 0].copy(), float(o[2][0, 0]), float(o[3][0, 0]),
                            float(o[4][0, 0]))

    @property
    def position(self) -> np.ndarray:
        return STATE.get(self.x, "p")


MAIN_COEFFICIENTS = ("C_L_alpha", "C_L_delta_e", "C_D_0", "C_m_0", "C_m_alpha", "C_m_q", "C_m_delta_e",
                     "C_Y_beta", "C_l_beta", "C_l_p", "C_l_delta_a", "C_n_beta", "C_n_r", "C_n_delta_r")


def perturbed_aircraft(aircraft: Aircraft, *, scale: float, seed: int, mass_scale: float = 1.0,
                       inertia_scale: float = 1.0, coefficients=MAIN_COEFFICIENTS) -> Aircraft:
    """A copy with each listed coefficient multiplied by a random factor in [1 − scale, 1 + scale]
    (seeded, reproducible) and mass/inertia scaled — the robustness plant."""
    rng = np.random.default_rng(seed)
    unknown = set(coefficients) - set(AERO_COEFFICIENTS)
    if unknown:
        raise ValueError(f"unknown coefficients {sorted(unknown)}")
    changes = {c: getattr(aircraft.aero, c) * float(rng.uniform(1 - scale, 1 + scale)) for c in coefficients}
    ac = aircraft.with_aero(**changes)
    return ac.scaled(mass=mass_scale, inertia=inertia_scale, coefficients=[])
