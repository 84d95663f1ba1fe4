"""The simulated aircraft: the plant block of the closed loop, and the built-in plant.

:class:`PlantBlock` is what the closed loop (:mod:`fwctl.sim.closed_loop`) asks of a plant; two
exist: the built-in :class:`Plant` below (fwctl's own dynamics core) and JSBSim
(:class:`fwctl.sim.jsbsim_plant.JSBSimPlant`).

The built-in plant integrates the dynamics core at a fine step (default 1 kHz):
``plant.step(actuators, u_cmd, dt, wind_fn)`` advances the true state by one control period
``dt`` (s) in one compiled call of RK4 steps of ``plant.dt_s``, sampling the wind at every
sub-step (zero-order hold over one sub-step) and holding the actuator positions that
``actuators`` produce. R is re-orthonormalised after every
call (SVD projection onto SO(3)), which bounds the drift RK4 would otherwise accumulate.
A perturbed plant (scaled coefficients, mass, inertia) is built with :func:`perturbed_aircraft`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import casadi as ca
import numpy as np

from fwctl.aircraft import AERO_COEFFICIENTS, Aircraft
from fwctl.codegen import compiled_named
from fwctl.errors import SolverError
from fwctl.model.dynamics import NP, forces_function, rk4_expr
from fwctl.model.layout import NU, NX, STATE, orthonormalize
from fwctl.sim.environment import random_stream

_PLANT_CACHE: dict = {}


#: outputs of the plant's measurement function, in its output order
MEASURED = ("specific_force_body", "omega_dot", "airspeed", "alpha", "beta")


def _plant_step_function(n: int):
    """``fwctl_plant_rk4_x{n}(x, U, W, params, h) -> x_next``: n RK4 steps of h in one call, with
    per-step inputs U (4 x n) and winds W (3 x n); and ``fwctl_plant_forces(x, u, wind, params)``
    with the outputs :data:`MEASURED`. Both compiled (shared by every plant of that step count)."""
    key = ("rk4", n)
    if key not in _PLANT_CACHE:
        def build_step() -> ca.Function:
            x, p = ca.SX.sym("x", NX), ca.SX.sym("params", NP)
            U, W, h = ca.SX.sym("U", NU, n), ca.SX.sym("W", 3, n), ca.SX.sym("h")
            step = ca.Function("rk4_1", [x, U[:, 0], W[:, 0], p, h], [rk4_expr(x, U[:, 0], W[:, 0], p, h, 1)])
            xk = x
            for i in range(n):
                xk = step(xk, U[:, i], W[:, i], p, h)
            return ca.Function(f"fwctl_plant_rk4_x{n}", [x, U, W, p, h], [xk], ["x", "U", "W", "params", "h"],
                               ["x_next"])

        _PLANT_CACHE[key] = compiled_named(f"fwctl_plant_rk4_x{n}", build_step)[0]
    if "forces" not in _PLANT_CACHE:
        def build_forces() -> ca.Function:
            x, u, w, p = ca.SX.sym("x", NX), ca.SX.sym("u", NU), ca.SX.sym("wind", 3), ca.SX.sym("params", NP)
            outs = forces_function().call({"x": x, "u": u, "wind": w, "params": p})
            return ca.Function("fwctl_plant_forces", [x, u, w, p], [outs[k] for k in MEASURED],
                               ["x", "u", "wind", "params"], list(MEASURED))

        _PLANT_CACHE["forces"] = compiled_named("fwctl_plant_forces", build_forces)[0]
    return _PLANT_CACHE[key], _PLANT_CACHE["forces"]


@dataclass
class Measurements:
    """Quantities of the true state an IMU/air-data system would see (body FRD, SI)."""

    specific_force_body: np.ndarray
    omega_dot: np.ndarray
    airspeed_m_s: float
    alpha_rad: float
    beta_rad: float


class PlantBlock(Protocol):
    """The plant of the closed loop: the true aircraft.

    ``x``: its state now (named state layout); ``dt_s``: its integration step (s), by which the
    loop advances the wind field once per call of ``wind_fn``. :meth:`place` puts it at a state
    of the plan and returns the input it starts with (a plant may trim there);
    :meth:`step` flies one control period under the command and returns the input applied at
    its end; :meth:`wind_seen` is the wind it flies in now, given the field's wind at the
    period's start; :meth:`measure` gives what an IMU and air-data system would see now.
    """

    x: np.ndarray
    dt_s: float

    def place(self, x0: np.ndarray, u0: np.ndarray, wind_ned: np.ndarray) -> np.ndarray: ...

    def step(self, actuators, u_cmd: np.ndarray, duration_s: float, wind_fn) -> np.ndarray: ...

    def wind_seen(self, field_wind_ned: np.ndarray) -> np.ndarray: ...

    def measure(self, u: np.ndarray, wind: np.ndarray) -> Measurements: ...

    def description(self) -> dict: ...


class Plant:
    """True aircraft state and its integration (``x`` in the named state layout): the built-in
    :class:`PlantBlock`."""

    def __init__(self, aircraft: Aircraft, x0: np.ndarray, *, dt_s: float = 0.001, period_s: float = 0.01):
        if dt_s <= 0:
            raise ValueError("plant step must be positive")
        self.aircraft = aircraft
        self.params = aircraft.param_vector()
        self.dt_s = dt_s
        self.n_sub = max(1, int(round(period_s / dt_s)))
        self.x = np.array(x0, dtype=float)
        self._rk4, self._forces = rk4, forces = _plant_step_function(self.n_sub)
        # the buffers of the compiled functions, by name (written in place on every call; the
        # functions are shared by the plants of one step count, so every call sets all inputs)
        self._rk4_x, self._rk4_U, self._rk4_W = rk4.input("x"), rk4.input("U"), rk4.input("W")
        self._rk4_params, self._rk4_h = rk4.input("params"), rk4.input("h")
        self._x_next = rk4.output("x_next")
        self._f_x, self._f_u, self._f_wind = forces.input("x"), forces.input("u"), forces.input("wind")
        self._f_params = forces.input("params")
        self._measured = tuple(forces.output(k) for k in MEASURED)
        self._params_col = self.params.reshape(-1, 1)
        self._U = np.zeros((NU, self.n_sub), order="F")
        self._W = np.zeros((3, self.n_sub), order="F")

    def step(self, actuators, u_cmd: np.ndarray, duration_s: float, wind_fn) -> np.ndarray:
        """Advance ``duration_s`` (a whole control period) in RK4 sub-steps of ``dt_s``.

        ``actuators.step(u_cmd, dt)`` gives the applied input of each sub-step (actuator dynamics
        do not depend on the state; ``actuators.fill(u_cmd, dt, out)``, when it has one, gives
        them all at once) and ``wind_fn(t_offset)`` the wind of each sub-step (s after the start
        of the period; ``wind_fn.fill(dt, out)``, when it has one, gives them all at once),
        sampled with the state at the start of the period (the aircraft moves ~0.2 m in 10 ms,
        against turbulence scales of 50-200 m). Returns the last applied input."""
        n = max(1, int(round(duration_s / self.dt_s)))
        if n != self.n_sub:
            raise ValueError(f"plant built for {self.n_sub} sub-steps per call, asked for {n}")
        fill_actuators = getattr(actuators, "fill", None)
        if fill_actuators is not None:
            fill_actuators(u_cmd, self.dt_s, self._U)
        else:
            for i in range(n):
                self._U[:, i] = actuators.step(u_cmd, self.dt_s)
        fill_winds = getattr(wind_fn, "fill", None)
        if fill_winds is not None:
            fill_winds(self.dt_s, self._W)
        else:
            for i in range(n):
                self._W[:, i] = wind_fn(i * self.dt_s)
        self._rk4_x[:, 0] = self.x
        self._rk4_U[...] = self._U
        self._rk4_W[...] = self._W
        self._rk4_params[...] = self._params_col
        self._rk4_h[0, 0] = self.dt_s
        self._rk4.evaluate()
        self.x = self._x_next[:, 0].copy()
        u_app = self._U[:, -1].copy()
        if not np.all(np.isfinite(self.x)):
            raise SolverError("plant state became non-finite (the aircraft left the model's validity)")
        self.x = orthonormalize(self.x)
        return u_app

    def place(self, x0: np.ndarray, u0: np.ndarray, wind_ned: np.ndarray) -> np.ndarray:
        """Put the aircraft at ``x0``; it starts with the input ``u0`` as given (no trim)."""
        self.x = np.array(x0, dtype=float)
        return np.asarray(u0, dtype=float)

    def wind_seen(self, field_wind_ned: np.ndarray) -> np.ndarray:
        """The built-in plant flies in the field's wind as sampled at the period's start."""
        return field_wind_ned

    def description(self) -> dict:
        """What a flight record says about the plant (JSON-ready)."""
        return {"kind": "builtin", "name": self.aircraft.name, "dt_s": self.dt_s}

    def measure(self, u: np.ndarray, wind: np.ndarray) -> Measurements:
        """Air data, specific force and angular acceleration at the state now under ``u`` and
        ``wind`` (NED m/s)."""
        self._f_x[:, 0] = self.x
        self._f_u[:, 0] = u
        self._f_wind[:, 0] = wind
        self._f_params[...] = self._params_col
        self._forces.evaluate()
        sf, wdot, va, alpha, beta = self._measured
        return Measurements(sf[:, 0].copy(), wdot[:, 0].copy(), float(va[0, 0]), float(alpha[0, 0]),
                            float(beta[0, 0]))

    @property
    def substep_inputs(self) -> np.ndarray:
        """The inputs (4, n_sub) the last :meth:`step` held over each of its sub-steps (a copy;
        sub-step i is held at the actuator position at its end)."""
        return self._U.copy()

    @property
    def position(self) -> np.ndarray:
        return STATE.get(self.x, "p")


MAIN_COEFFICIENTS = ("C_L_alpha", "C_L_delta_e", "C_D_0", "C_m_0", "C_m_alpha", "C_m_q", "C_m_delta_e",
                     "C_Y_beta", "C_l_beta", "C_l_p", "C_l_delta_a", "C_n_beta", "C_n_r", "C_n_delta_r")


def perturbed_aircraft(aircraft: Aircraft, *, scale: float, seed: int, mass_scale: float = 1.0,
                       inertia_scale: float = 1.0, coefficients=MAIN_COEFFICIENTS) -> Aircraft:
    """A copy with each listed coefficient multiplied by a random factor in [1 − scale, 1 + scale]
    (seeded, reproducible: the ``"perturbation"`` stream of :func:`fwctl.sim.environment.random_stream`,
    independent of the flight's turbulence and noise of the same seed) and mass/inertia scaled —
    the robustness plant."""
    rng = random_stream(seed, "perturbation")
    unknown = set(coefficients) - set(AERO_COEFFICIENTS)
    if unknown:
        raise ValueError(f"unknown coefficients {sorted(unknown)}")
    changes = {c: getattr(aircraft.aero, c) * float(rng.uniform(1 - scale, 1 + scale)) for c in coefficients}
    ac = aircraft.with_aero(**changes)
    return ac.scaled(mass=mass_scale, inertia=inertia_scale, coefficients=[])
