"""JSBSim as the plant block of the closed loop (``fwctl sim --plant jsbsim:MODEL``).

:class:`JSBSimPlant` is a :class:`fwctl.sim.plant.PlantBlock` around a
:class:`fwctl.jsbsim.bridge.JSBSimBridge`: the NMPC keeps its own model (an fwctl aircraft), the
true aircraft is JSBSim's (its aerodynamic tables, engine and propeller, FCS, mass properties,
round rotating Earth and atmosphere).

Time. JSBSim integrates at its own step ``dt_s`` (default JSBSim's 1/120 s), the controller runs
at its period (10 ms): the ratio need not be whole. Each control period runs the JSBSim steps
whose *end* times fall inside the period (t, t + T], so JSBSim's clock never passes the loop's
and every period runs ⌊·⌋ or ⌈·⌉ of T / dt steps (at 120 Hz against 100 Hz: one step, or two
every fifth period). The state the loop reads at the period start t is JSBSim's state at its
last step time t_j ≤ t (at most one JSBSim step old, 8.3 ms at 120 Hz; none with a step that
divides the period, e.g. 1/200 s), and the command of the period is held from the step that
starts at t_j. The record is stamped with the loop's time t.

Actuators. JSBSim's FCS is the actuator: the command (clamped to the controller aircraft's
limits) goes to ``fcs/*-cmd-norm`` through the bridge's measured command map and JSBSim's own
FCS moves the surfaces; fwctl's actuator model (lag, rate limit) is not applied on top. The
input recorded as applied is what JSBSim applied at the end of the period (``fcs/*-pos-rad``).

Wind. fwctl's wind field (constant, Dryden, 1-cos gusts; seeded) is sampled once per JSBSim step
and written to JSBSim's atmosphere (``atmosphere/wind-*-fps``, JSBSim's turbulence off), so one
scenario flies on either plant; the field advances by one JSBSim step per sample. The wind the
loop records, measures with and estimates from is the one JSBSim flew its last step in.

Start. :meth:`JSBSimPlant.place` puts JSBSim at the plan's first state and trims it there
(:func:`fwctl.jsbsim.trim.trim_jsbsim`: the airspeed, air-relative flight-path angle and turn
rate of that state, a coordinated turn with the engines at steady RPM, at its position, altitude
and course): trimmed in still air, then placed with the ground velocity of the wind at the start
(a steady state in a constant wind is the still-air trim carried by the air mass); the loop
starts from JSBSim's trimmed state and inputs. An aircraft JSBSim cannot trim there is a
one-line :class:`fwctl.errors.InfeasibleError` (a command at its limit) or
:class:`fwctl.errors.SolverError`.
"""

from __future__ import annotations

import math

import numpy as np

from fwctl.errors import ConfigError, InfeasibleError, SolverError
from fwctl.jsbsim.bridge import DEFAULT_DT_S, JSBSimBridge
from fwctl.jsbsim.model_files import PLANT_PREFIX, JSBSimModel, resolve_model
from fwctl.jsbsim.trim import trim_jsbsim
from fwctl.model.geodesy import ned_to_geodetic
from fwctl.model.layout import STATE, rotation_from_state
from fwctl.model.rotation import R_to_euler
from fwctl.sim.plant import Measurements



def jsbsim_version() -> str:
    import jsbsim

    return str(jsbsim.__version__)


def trim_conditions(x: np.ndarray, wind_ned: np.ndarray) -> dict:
    """The trim a state asks for: airspeed (m/s), air-relative flight-path angle (rad, climb
    positive), turn rate (rad/s, ψ̇ from the body rates and Euler angles) and bank (rad)."""
    va = STATE.get(x, "v") - np.asarray(wind_ned, dtype=float)
    V = float(np.linalg.norm(va))
    roll, pitch, _ = R_to_euler(rotation_from_state(x))
    _, q, r = STATE.get(x, "omega")
    return {"airspeed_m_s": V, "flight_path_rad": float(math.asin(-va[2] / V)) if V > 0 else 0.0,
            "turn_rate_rad_s": float((q * math.sin(roll) + r * math.cos(roll)) / math.cos(pitch)),
            "bank_rad": float(roll)}


def is_jsbsim_spec(spec: str | None) -> bool:
    """Whether a ``--plant`` specification names a JSBSim aircraft (else the built-in plant)."""
    return spec is not None and spec != "builtin"


def default_plant_dt_s(spec: str | None) -> float:
    """The plant step (s) of a ``--plant`` specification: JSBSim's own 1/120 s, or the built-in
    plant's 1 ms."""
    return DEFAULT_DT_S if is_jsbsim_spec(spec) else 0.001


def plant_from_spec(spec: str | None, scenario, *, home_lla: tuple[float, float, float] | None = None
                    ) -> JSBSimPlant | None:
    """The plant block a ``--plant`` specification names for ``scenario`` (its ``plant_dt_s`` is
    JSBSim's step): None or ``builtin`` for the built-in plant (None), ``jsbsim:MODEL`` for
    JSBSim, about ``home_lla`` (the flight's home; default :data:`fwctl.model.geodesy.DEFAULT_HOME`).
    ConfigError for anything else; AircraftFileError (one line) for a model that cannot be found
    or loaded."""
    if not is_jsbsim_spec(spec):
        return None
    if not spec.startswith(PLANT_PREFIX):
        raise ConfigError(f"--plant wants builtin or {PLANT_PREFIX}MODEL (e.g. {PLANT_PREFIX}c172p), got {spec!r}")
    return JSBSimPlant(spec, dt_s=scenario.plant_dt_s, home_lla=home_lla)


class JSBSimPlant:
    """A JSBSim aircraft as the plant block (module docstring). ``model``: a resolved
    :class:`~fwctl.jsbsim.model_files.JSBSimModel` or a ``jsbsim:MODEL`` specification;
    ``dt_s``: JSBSim's step (s)."""

    def __init__(self, model: JSBSimModel | str, *, dt_s: float = DEFAULT_DT_S,
                 home_lla: tuple[float, float, float] | None = None):
        self.model = model if isinstance(model, JSBSimModel) else resolve_model(model)
        kw = {} if home_lla is None else {"home_lla": home_lla}
        self.bridge = JSBSimBridge(self.model, dt_s=dt_s, **kw)
        self.dt_s = self.bridge.dt_s
        self.x = np.zeros(STATE.size)
        self.trim: dict = {}
        self._steps = 0  # JSBSim steps flown since place()
        self._t_s = 0.0  # loop time flown since place()
        self._wind = np.zeros(3)  # the wind of JSBSim's last step (NED m/s)

    # --- the plant block ---------------------------------------------------------------------------
    def place(self, x0: np.ndarray, u0: np.ndarray, wind_ned: np.ndarray) -> np.ndarray:
        """JSBSim at ``x0`` (position, velocity, attitude, rates) in the wind ``wind_ned``, trimmed
        for the airspeed, flight path and turn of ``x0``; returns the trimmed input (internal
        convention) and leaves the trimmed state in :attr:`x`. InfeasibleError when JSBSim cannot
        be trimmed there."""
        b = self.bridge
        w = np.asarray(wind_ned, dtype=float)
        cond = trim_conditions(x0, w)
        # a steady state in a constant wind is the still-air trim carried by the air mass: trim in
        # still air at the air-relative velocity (JSBSim's initial conditions mix ground and air
        # velocity in wind), then place the trimmed aircraft again with the wind's ground velocity
        x_air = np.array(x0, dtype=float)
        x_air[STATE.slice("v")] -= w
        x_trim, u_trim, self.trim = _trim_on_plan(b, x_air, cond)
        x_trim[STATE.slice("v")] += w
        b.initialize(x_trim, u_trim, w)
        self._steps, self._t_s = 0, 0.0
        self._wind = w.copy()
        self.x = b.state()
        return b.applied_inputs()

    def step(self, actuators, u_cmd: np.ndarray, duration_s: float, wind_fn) -> np.ndarray:
        """One control period of ``duration_s``: the command, clamped to ``actuators``' limits,
        to JSBSim's FCS; the JSBSim steps ending in the period, each in the wind ``wind_fn(t_offset)``
        at its start (s after the period's start; negative for a step begun before it). Returns
        the input JSBSim applies at the end."""
        b = self.bridge
        b.set_inputs(np.clip(u_cmd, actuators.lower, actuators.upper))
        t0 = self._t_s
        self._t_s = t0 + duration_s
        n_end = int(math.floor(self._t_s / self.dt_s + 1e-6))
        while self._steps < n_end:
            w = wind_fn(self._steps * self.dt_s - t0)
            b.set_wind(w)
            b.run(1)
            self._steps += 1
            self._wind = w
        x = b.state()
        if not np.all(np.isfinite(x)):
            raise SolverError("JSBSim's state became non-finite")
        self.x = x
        return b.applied_inputs()

    def wind_seen(self, field_wind_ned: np.ndarray) -> np.ndarray:
        """The wind JSBSim flew its last step in (before the first step: the wind it was placed in)."""
        return self._wind.copy()

    def measure(self, u: np.ndarray, wind: np.ndarray) -> Measurements:
        """JSBSim's own air data, specific force at the CG and angular acceleration now (the
        arguments are JSBSim's already: its applied input and its wind)."""
        m = self.bridge.measurements()
        return Measurements(np.asarray(m["specific_force_body"], dtype=float), np.asarray(m["omega_dot"], dtype=float),
                            float(m["airspeed"]), float(m["alpha"]), float(m["beta"]))

    def description(self) -> dict:
        """What a flight record says about the plant (JSON-ready)."""
        return {"kind": "jsbsim", "name": self.model.spec, "jsbsim_version": jsbsim_version(), "dt_s": self.dt_s,
                "home_lla": list(self.bridge.home_lla)}

    @property
    def position(self) -> np.ndarray:
        return STATE.get(self.x, "p")


def _trim_on_plan(bridge: JSBSimBridge, x_air: np.ndarray, cond: dict) -> tuple[np.ndarray, np.ndarray, dict]:
    """fwctl's trim of the JSBSim FDM (:func:`fwctl.jsbsim.trim.trim_jsbsim`: still air, engines
    at steady RPM, a coordinated turn at the turn rate of ``cond``) at the airspeed, air-relative
    flight path and turn rate of ``cond``, at the position, altitude and course of the
    air-relative state ``x_air``. Returns the trimmed air-relative state (at ``x_air``'s
    position), the trimmed inputs and what was trimmed (JSON-ready)."""
    va = STATE.get(x_air, "v")
    course = math.atan2(va[1], va[0])
    lat, lon, alt = ned_to_geodetic(STATE.get(x_air, "p"), bridge.home_lla)
    try:
        tr = trim_jsbsim(bridge, cond["airspeed_m_s"], flight_path_rad=cond["flight_path_rad"],
                         turn_rate_rad_s=cond["turn_rate_rad_s"], altitude_m=float(alt), heading_rad=course,
                         latitude_deg=float(lat), longitude_deg=float(lon))
    except (InfeasibleError, SolverError) as exc:
        raise type(exc)(f"{exc.message} (the start of the plan)", path=exc.path) from None
    x = tr.x.copy()
    x[STATE.slice("p")] = STATE.get(x_air, "p")
    return x, tr.u.copy(), tr.as_dict()
