"""Aircraft files: TOML read with :mod:`tomllib` into frozen, validated dataclasses.

An aircraft file (``aircraft_params/<name>.toml``) holds the mass properties, geometry,
aerodynamic coefficients (Beard & McLain build-up), propulsion model, actuator limits, flight
envelope and the sign/scale map between the internal surface deflections and the PX4 and
ArduPilot actuator conventions. Every key carries its unit in its name (``mass_kg``,
``max_deg``); aerodynamic derivatives are per radian with non-dimensional rates
(p̂ = b p / 2V_a, q̂ = c q / 2V_a, r̂ = b r / 2V_a). Every key the model uses must be stated (a
term that is zero is written ``= 0.0``): a missing key is an error, as is a key the schema does not
know (a misspelt or deleted coefficient must not silently become 0). Only the keys of
:data:`_OPTIONAL_KEYS` may be left out. Numbers outside the plausible range of a fixed-wing UAV or
light aircraft, and inconsistent limits, are refused naming the file and the key.

Internal deflection signs follow Beard & McLain: +δe trailing edge down (nose-down moment,
C_mδe < 0), +δa gives a positive (right-wing-down) rolling moment when C_lδa > 0, +δr gives a
nose-left moment when C_nδr < 0.

:func:`load_aircraft` accepts an aircraft name (``"aerosonde"``), looked up on the search path
(:func:`aircraft_search_path`: ``$FWCTL_AIRCRAFT_PATH``, the user's config directory, then the
files shipped with fwctl from the repository's ``aircraft_params/``), or a path to a TOML file.
:meth:`Aircraft.param_vector` gives the ordered numeric parameter vector (``PARAM_NAMES``) that
the CasADi model takes as an input, so one compiled build serves every aircraft.
"""

from __future__ import annotations

import atexit
import contextlib
import dataclasses
import importlib.resources
import logging
import math
import os
import tomllib
import typing
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from fwctl.errors import AircraftFileError

if typing.TYPE_CHECKING:  # NumPy is imported by the methods that compute: reading and listing files need none
    import numpy as np

logger = logging.getLogger(__name__)

SCHEMA_VERSION = 1

# The aircraft files shipped with fwctl: the repository's aircraft_params/ folder, installed as the
# package fwctl.aircraft_params (pyproject.toml). as_file gives a real directory (the installed
# one itself on a file system), kept until the interpreter exits.
try:
    _SHIPPED = importlib.resources.files("fwctl.aircraft_params")
except ModuleNotFoundError as exc:  # e.g. an editable install made before that package existed
    raise ImportError("the aircraft files shipped with fwctl (package fwctl.aircraft_params) are not installed: "
                      "reinstall fwctl (in a checkout: pip install -e .)") from exc
_RESOURCES = contextlib.ExitStack()
atexit.register(_RESOURCES.close)
AIRCRAFT_DIR: Path = _RESOURCES.enter_context(importlib.resources.as_file(_SHIPPED))
AIRCRAFT_PATH_ENV = "FWCTL_AIRCRAFT_PATH"


# --------------------------------------------------------------------------------------------
# Sections
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Provenance:
    """Where the numbers came from (required: ``source``)."""

    source: str
    notes: str = ""
    url: str = ""
    method: str = ""
    base_aircraft: str = ""
    source_log: str = ""
    segments_s: tuple[tuple[float, float], ...] = ()
    r_squared: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class MassProperties:
    """Mass (kg) and inertia about the CG in body FRD axes (kg m²); J = [[Jx,0,-Jxz],[0,Jy,0],[-Jxz,0,Jz]]."""

    mass_kg: float
    Jx_kg_m2: float
    Jy_kg_m2: float
    Jz_kg_m2: float
    Jxz_kg_m2: float = 0.0
    accept_nonphysical_inertia: str = ""
    """Why an inertia whose principal moments violate the rigid-body triangle inequality is kept
    (e.g. published as is); empty: such an inertia is refused."""

    @property
    def inertia(self) -> np.ndarray:
        import numpy as np
        return np.array([[self.Jx_kg_m2, 0.0, -self.Jxz_kg_m2],
                         [0.0, self.Jy_kg_m2, 0.0],
                         [-self.Jxz_kg_m2, 0.0, self.Jz_kg_m2]])


@dataclass(frozen=True)
class Geometry:
    """Reference wing area S (m²), span b (m) and mean aerodynamic chord c (m)."""

    wing_area_m2: float
    span_m: float
    chord_m: float

    @property
    def aspect_ratio(self) -> float:
        return self.span_m**2 / self.wing_area_m2


@dataclass(frozen=True)
class Environment:
    """Air density ρ (kg/m³) and gravity g (m/s²) the model uses."""

    rho_kg_m3: float = 1.225
    gravity_m_s2: float = 9.81


@dataclass(frozen=True)
class Aero:
    """Aerodynamic coefficients (per rad; rates non-dimensional). Every one must be stated (a term
    the aircraft lacks is written 0.0).

    Drag: C_D = C_D_0 + C_D_alpha α + C_D_alpha2 α² + C_D_beta β + C_D_beta2 β² + C_D_q q̂
    + C_D_delta_e δe + C_D_delta_e2 δe² + k (C_L_0 + C_L_alpha α)², with k = 1/(π e AR) when
    ``oswald_efficiency`` > 0 (the polar) and 0 otherwise.
    """

    C_L_0: float
    C_L_alpha: float
    C_L_q: float
    C_L_delta_e: float
    C_D_0: float
    C_D_alpha: float
    C_D_alpha2: float
    C_D_beta: float
    C_D_beta2: float
    C_D_q: float
    C_D_delta_e: float
    C_D_delta_e2: float
    oswald_efficiency: float
    C_m_0: float
    C_m_alpha: float
    C_m_q: float
    C_m_delta_e: float
    C_Y_0: float
    C_Y_beta: float
    C_Y_p: float
    C_Y_r: float
    C_Y_delta_a: float
    C_Y_delta_r: float
    C_l_0: float
    C_l_beta: float
    C_l_p: float
    C_l_r: float
    C_l_delta_a: float
    C_l_delta_r: float
    C_n_0: float
    C_n_beta: float
    C_n_p: float
    C_n_r: float
    C_n_delta_a: float
    C_n_delta_r: float


@dataclass(frozen=True)
class Stall:
    """Beard & McLain stall blending of C_L and C_D (σ with rate M about ±α0)."""

    enabled: bool = False
    blend_rate: float = 50.0
    alpha0_rad: float = 0.47


@dataclass(frozen=True)
class Propulsion:
    """Thrust along body x. ``model = "linear"``: T = δt · max_thrust_N.
    ``model = "beard_mclain"``: DC motor + propeller (Beard & McLain 2nd ed. §4.3), the motor
    voltage is δt · max_voltage_V and the propeller speed solves the torque balance.
    ``model = "polynomial"``: T = Σ_ij T_t{i}v{j} · δt^i · V_a^j (i, j ≤ 2), a fit to an engine and
    propeller at steady speed (``fwctl aircraft from-jsbsim``); no propeller torque."""

    model: str = "linear"
    max_thrust_N: float = 0.0
    prop_diameter_m: float = 0.0
    KV_V_s_rad: float = 0.0
    KQ_N_m_A: float = 0.0
    resistance_ohm: float = 0.0
    no_load_current_A: float = 0.0
    max_voltage_V: float = 0.0
    C_Q2: float = 0.0
    C_Q1: float = 0.0
    C_Q0: float = 0.0
    C_T2: float = 0.0
    C_T1: float = 0.0
    C_T0: float = 0.0
    torque_on_roll: bool = True
    T_t0v0_N: float = 0.0
    T_t1v0_N: float = 0.0
    T_t2v0_N: float = 0.0
    T_t0v1_N_s_m: float = 0.0
    T_t1v1_N_s_m: float = 0.0
    T_t2v1_N_s_m: float = 0.0
    T_t0v2_N_s2_m2: float = 0.0
    T_t1v2_N_s2_m2: float = 0.0
    T_t2v2_N_s2_m2: float = 0.0


POLYNOMIAL_THRUST_KEYS: tuple[str, ...] = tuple(f"T_t{i}v{j}_{unit}" for j, unit in enumerate(("N", "N_s_m", "N_s2_m2"))
                                                for i in range(3))
"""The coefficients k_ij of ``model = "polynomial"`` (T = Σ k_ij δt^i V_a^j), j-major."""


@dataclass(frozen=True)
class Actuators:
    """Actuator limits and dynamics. A surface with ``*_max_deg = 0`` is absent (e.g. no rudder)."""

    throttle_min: float = 0.0
    throttle_max: float = 1.0
    elevator_max_deg: float = 30.0
    aileron_max_deg: float = 30.0
    rudder_max_deg: float = 30.0
    surface_rate_max_deg_s: float = 300.0
    throttle_rate_max_per_s: float = 5.0
    surface_time_constant_s: float = 0.02
    throttle_time_constant_s: float = 0.05


@dataclass(frozen=True)
class Envelope:
    """Flight envelope: the NMPC bounds and the planner's feasibility limits come from here."""

    airspeed_min_m_s: float
    airspeed_max_m_s: float
    alpha_stall_deg: float
    bank_max_deg: float
    load_factor_max: float
    climb_rate_max_m_s: float
    sink_rate_max_m_s: float
    body_rate_max_rad_s: float = 10.0
    cruise_airspeed_m_s: float = 0.0


CONTROL_NAMES = ("roll", "pitch", "yaw", "throttle")
"""Column order of normalised controls (PX4 ``actuator_controls``) and of the servo PWM of
:class:`ActuatorMap` (aileron, elevator, rudder, throttle channels)."""


@dataclass(frozen=True)
class ActuatorMap:
    """Sign/scale map from internal deflections (rad, Beard & McLain signs) to a convention.

    Normalised controls (PX4): roll = aileron_sign·δa/δa_max, pitch = elevator_sign·δe/δe_max,
    yaw = rudder_sign·δr/δr_max in [−1, 1] (PX4: +roll right wing down, +pitch nose up, +yaw
    nose right), throttle = δt in [0, 1]. Servo PWM (ArduPilot), µs: pwm = trim + range·c for a
    surface with normalised control c, pwm = throttle_min + (throttle_max − throttle_min)·δt for
    the throttle, per channel (``*_channel``, 1-based). δ_max are the :class:`Actuators` limits;
    a surface with δ_max = 0 (or sign 0) is absent and maps to 0 both ways.
    """

    aileron_sign: float = 1.0
    elevator_sign: float = -1.0
    rudder_sign: float = -1.0
    aileron_channel: int = 0
    elevator_channel: int = 0
    rudder_channel: int = 0
    throttle_channel: int = 0
    pwm_trim_us: float = 1500.0
    pwm_range_us: float = 500.0
    pwm_throttle_min_us: float = 1000.0
    pwm_throttle_max_us: float = 2000.0

    def to_controls(self, inputs, actuators: Actuators) -> np.ndarray:
        """(n, 4) normalised roll, pitch, yaw (clipped to [−1, 1]) and throttle (clipped to
        [0, 1]), :data:`CONTROL_NAMES` order, from internal inputs (n, 4) δt, δe, δa, δr (rad)."""
        import numpy as np
        u = np.asarray(inputs, dtype=float).reshape(-1, 4)
        de_max, da_max, dr_max = _surface_max_rad(actuators)
        roll = self.aileron_sign * u[:, 2] / da_max
        pitch = self.elevator_sign * u[:, 1] / de_max
        yaw = self.rudder_sign * u[:, 3] / dr_max if dr_max > 0 else np.zeros(len(u))
        return np.column_stack([np.clip(roll, -1, 1), np.clip(pitch, -1, 1), np.clip(yaw, -1, 1),
                                np.clip(u[:, 0], 0, 1)])

    def from_controls(self, controls, actuators: Actuators) -> np.ndarray:
        """Internal inputs (n, 4) δt, δe, δa, δr (rad) from normalised controls (n, 4) roll,
        pitch, yaw, throttle: the inverse of :meth:`to_controls` within the limits."""
        import numpy as np
        c = np.asarray(controls, dtype=float).reshape(-1, 4)
        de_max, da_max, dr_max = _surface_max_rad(actuators)
        return np.column_stack([c[:, 3], c[:, 1] * de_max * self.elevator_sign,
                                c[:, 0] * da_max * self.aileron_sign, c[:, 2] * dr_max * self.rudder_sign])

    def surface_from_pwm(self, pwm, *, trim_us: float | None = None, min_us: float | None = None,
                         max_us: float | None = None) -> np.ndarray:
        """Normalised surface control in [−1, 1] from servo PWM (µs): (pwm − trim) over the
        span above or below trim; 0 where pwm ≤ 0 (channel not driven). ``trim_us``, ``min_us``,
        ``max_us`` default to this map's trim ± range (a log's SERVOn_TRIM/MIN/MAX override)."""
        import numpy as np
        trim = self.pwm_trim_us if trim_us is None else trim_us
        lo = self.pwm_trim_us - self.pwm_range_us if min_us is None else min_us
        hi = self.pwm_trim_us + self.pwm_range_us if max_us is None else max_us
        p = np.asarray(pwm, dtype=float)
        s = np.where(p >= trim, (p - trim) / max(hi - trim, 1.0), (p - trim) / max(trim - lo, 1.0))
        return np.clip(np.where(p > 0, s, 0.0), -1.0, 1.0)

    def throttle_from_pwm(self, pwm, *, min_us: float | None = None, max_us: float | None = None) -> np.ndarray:
        """Throttle in [0, 1] from servo PWM (µs) between ``min_us`` and ``max_us`` (default this
        map's ``pwm_throttle_min_us`` / ``pwm_throttle_max_us``)."""
        import numpy as np
        lo = self.pwm_throttle_min_us if min_us is None else min_us
        hi = self.pwm_throttle_max_us if max_us is None else max_us
        return np.clip((np.asarray(pwm, dtype=float) - lo) / max(hi - lo, 1.0), 0.0, 1.0)

    def to_pwm(self, inputs, actuators: Actuators) -> np.ndarray:
        """(n, 4) servo PWM (µs) of the aileron, elevator, rudder and throttle channels from
        internal inputs (n, 4) δt, δe, δa, δr (rad), through :meth:`to_controls`."""
        import numpy as np
        c = self.to_controls(inputs, actuators)
        thr_span = self.pwm_throttle_max_us - self.pwm_throttle_min_us
        return np.column_stack([self.pwm_trim_us + self.pwm_range_us * c[:, :3],
                                self.pwm_throttle_min_us + thr_span * c[:, 3]])

    def from_pwm(self, pwm, actuators: Actuators) -> np.ndarray:
        """Internal inputs (n, 4) δt, δe, δa, δr (rad) from (n, 4) servo PWM (µs) of the aileron,
        elevator, rudder and throttle channels with this map's trim and ranges: the inverse of
        :meth:`to_pwm` within the limits."""
        import numpy as np
        p = np.asarray(pwm, dtype=float).reshape(-1, 4)
        controls = np.column_stack([self.surface_from_pwm(p[:, :3]), self.throttle_from_pwm(p[:, 3])])
        return self.from_controls(controls, actuators)


def _surface_max_rad(actuators: Actuators) -> tuple[float, float, float]:
    """(δe_max, δa_max, δr_max) in rad."""
    return (math.radians(actuators.elevator_max_deg), math.radians(actuators.aileron_max_deg),
            math.radians(actuators.rudder_max_deg))


JSBSIM_COMMANDS = ("fcs/throttle-cmd-norm", "fcs/elevator-cmd-norm", "fcs/aileron-cmd-norm", "fcs/rudder-cmd-norm")
"""JSBSim's FCS command properties, in the input layout's order (δt, δe, δa, δr)."""


@dataclass(frozen=True)
class JSBSimActuatorMap:
    """Sign/scale map between internal deflections (rad, Beard & McLain signs) and a JSBSim
    aircraft's FCS (docs/jsbsim.md), measured by ``fwctl aircraft from-jsbsim``.

    Internal δ = ``*_sign`` · p, p being the JSBSim surface position ``*_property`` (rad); the
    FCS maps its command c = ``fcs/*-cmd-norm`` ∈ [−1, 1] to p piecewise linearly about 0:
    p = c · ``*_at_cmd_plus1_deg`` for c ≥ 0 and p = −c · ``*_at_cmd_minus1_deg`` for c < 0 (the
    signed positions at c = +1 and c = −1). The throttle is ``fcs/throttle-cmd-norm`` = δt, every
    engine alike. An all-zero surface (the default) means the aircraft has no JSBSim map.
    """

    elevator_sign: float = 1.0
    aileron_sign: float = 1.0
    rudder_sign: float = 1.0
    elevator_at_cmd_plus1_deg: float = 0.0
    elevator_at_cmd_minus1_deg: float = 0.0
    aileron_at_cmd_plus1_deg: float = 0.0
    aileron_at_cmd_minus1_deg: float = 0.0
    rudder_at_cmd_plus1_deg: float = 0.0
    rudder_at_cmd_minus1_deg: float = 0.0
    elevator_property: str = "fcs/elevator-pos-rad"
    aileron_property: str = "fcs/left-aileron-pos-rad"
    rudder_property: str = "fcs/rudder-pos-rad"

    @property
    def defined(self) -> bool:
        return any(getattr(self, f"{s}_at_cmd_{e}_deg") != 0.0 for s in ("elevator", "aileron") for e in ("plus1", "minus1"))

    @property
    def position_properties(self) -> tuple[str, str, str]:
        """The JSBSim surface positions (rad) of δe, δa, δr."""
        return self.elevator_property, self.aileron_property, self.rudder_property

    def _sides(self):
        return [(getattr(self, f"{s}_sign"), math.radians(getattr(self, f"{s}_at_cmd_plus1_deg")),
                 math.radians(getattr(self, f"{s}_at_cmd_minus1_deg"))) for s in ("elevator", "aileron", "rudder")]

    def to_commands(self, inputs) -> np.ndarray:
        """(n, 4) JSBSim commands in :data:`JSBSIM_COMMANDS` order (throttle clipped to [0, 1],
        surfaces to [−1, 1]) from internal inputs (n, 4) δt, δe, δa, δr (rad)."""
        import numpy as np
        u = np.asarray(inputs, dtype=float).reshape(-1, 4)
        if len(u) == 1:  # one command (a simulator's every step): the same map in scalar arithmetic
            row = [min(max(float(u[0, 0]), 0.0), 1.0)]
            for k, (sign, plus, minus) in enumerate(self._sides(), start=1):
                p = sign * float(u[0, k])
                c = (p / plus if plus else 0.0) if p * plus >= 0 else (-p / minus if minus else 0.0)
                row.append(min(max(c, -1.0), 1.0))
            return np.array([row])
        out = np.zeros_like(u)
        out[:, 0] = np.clip(u[:, 0], 0.0, 1.0)
        for k, (sign, plus, minus) in enumerate(self._sides(), start=1):
            p = sign * u[:, k]
            c_plus = np.divide(p, plus, out=np.zeros_like(p), where=plus != 0) if plus else np.zeros_like(p)
            c_minus = np.divide(-p, minus, out=np.zeros_like(p), where=minus != 0) if minus else np.zeros_like(p)
            out[:, k] = np.clip(np.where(p * plus >= 0, c_plus, c_minus), -1.0, 1.0)
        return out

    def from_commands(self, commands) -> np.ndarray:
        """Internal inputs (n, 4) from JSBSim commands (n, 4) in :data:`JSBSIM_COMMANDS` order:
        the inverse of :meth:`to_commands` within the limits."""
        import numpy as np
        c = np.asarray(commands, dtype=float).reshape(-1, 4)
        out = np.zeros_like(c)
        out[:, 0] = c[:, 0]
        for k, (sign, plus, minus) in enumerate(self._sides(), start=1):
            out[:, k] = sign * np.where(c[:, k] >= 0, c[:, k] * plus, -c[:, k] * minus)
        return out

    def from_positions(self, throttle, positions_rad) -> np.ndarray:
        """Internal inputs (n, 4) from the throttle (n,) and the JSBSim surface positions (n, 3),
        rad, of :attr:`position_properties`."""
        import numpy as np
        pos = np.asarray(positions_rad, dtype=float).reshape(-1, 3)
        signs = np.array([self.elevator_sign, self.aileron_sign, self.rudder_sign])
        return np.column_stack([np.asarray(throttle, dtype=float).reshape(-1), pos * signs])


@dataclass(frozen=True)
class ActuatorMaps:
    px4: ActuatorMap = field(default_factory=ActuatorMap)
    ardupilot: ActuatorMap = field(default_factory=ActuatorMap)
    jsbsim: JSBSimActuatorMap = field(default_factory=JSBSimActuatorMap)


@dataclass(frozen=True)
class Aircraft:
    """One aircraft file, validated. ``path`` is where it was read from (None if built in code)."""

    name: str
    description: str
    provenance: Provenance
    mass: MassProperties
    geometry: Geometry
    environment: Environment
    aero: Aero
    stall: Stall
    propulsion: Propulsion
    actuators: Actuators
    envelope: Envelope
    actuator_map: ActuatorMaps
    schema_version: int = SCHEMA_VERSION
    path: str | None = None

    # ---- derived -----------------------------------------------------------------------------
    @property
    def has_rudder(self) -> bool:
        return self.actuators.rudder_max_deg > 0.0

    @property
    def input_lower(self) -> np.ndarray:
        """Lower input bounds in layout order (δt, δe rad, δa rad, δr rad)."""
        import numpy as np
        a = self.actuators
        return np.array([a.throttle_min, -math.radians(a.elevator_max_deg),
                         -math.radians(a.aileron_max_deg), -math.radians(a.rudder_max_deg)])

    @property
    def input_upper(self) -> np.ndarray:
        import numpy as np
        a = self.actuators
        return np.array([a.throttle_max, math.radians(a.elevator_max_deg),
                         math.radians(a.aileron_max_deg), math.radians(a.rudder_max_deg)])

    @property
    def alpha_stall_rad(self) -> float:
        return math.radians(self.envelope.alpha_stall_deg)

    def param_vector(self) -> np.ndarray:
        """The numeric parameter vector of the CasADi model, ordered as :data:`PARAM_NAMES`."""
        import numpy as np
        return np.array([_PARAM_GETTERS[n](self) for n in PARAM_NAMES], dtype=float)

    def with_aero(self, **coefficients: float) -> Aircraft:
        """A copy with some aerodynamic coefficients replaced (sysid, perturbed plants)."""
        return replace(self, aero=replace(self.aero, **coefficients), path=None)

    def scaled(self, *, aero: float = 1.0, mass: float = 1.0, inertia: float = 1.0,
               coefficients: typing.Iterable[str] | None = None) -> Aircraft:
        """A perturbed copy: chosen coefficients (default: all) times ``aero``, mass and inertia scaled."""
        names = [f.name for f in fields(Aero) if f.name != "oswald_efficiency"] if coefficients is None \
            else list(coefficients)
        new_aero = replace(self.aero, **{n: getattr(self.aero, n) * aero for n in names})
        m = self.mass
        new_mass = replace(m, mass_kg=m.mass_kg * mass, Jx_kg_m2=m.Jx_kg_m2 * inertia,
                           Jy_kg_m2=m.Jy_kg_m2 * inertia, Jz_kg_m2=m.Jz_kg_m2 * inertia,
                           Jxz_kg_m2=m.Jxz_kg_m2 * inertia)
        return replace(self, aero=new_aero, mass=new_mass, path=None)


# --------------------------------------------------------------------------------------------
# The parameter vector (one CasADi build for every aircraft)
# --------------------------------------------------------------------------------------------
def _induced_k(ac: Aircraft) -> float:
    e = ac.aero.oswald_efficiency
    return 0.0 if e <= 0.0 else 1.0 / (math.pi * e * ac.geometry.aspect_ratio)


_PARAM_GETTERS: dict[str, typing.Callable[[Aircraft], float]] = {
    "mass_kg": lambda a: a.mass.mass_kg,
    "Jx_kg_m2": lambda a: a.mass.Jx_kg_m2,
    "Jy_kg_m2": lambda a: a.mass.Jy_kg_m2,
    "Jz_kg_m2": lambda a: a.mass.Jz_kg_m2,
    "Jxz_kg_m2": lambda a: a.mass.Jxz_kg_m2,
    "wing_area_m2": lambda a: a.geometry.wing_area_m2,
    "span_m": lambda a: a.geometry.span_m,
    "chord_m": lambda a: a.geometry.chord_m,
    "rho_kg_m3": lambda a: a.environment.rho_kg_m3,
    "gravity_m_s2": lambda a: a.environment.gravity_m_s2,
}
for _f in fields(Aero):
    if _f.name != "oswald_efficiency":
        _PARAM_GETTERS[_f.name] = (lambda n: (lambda a: getattr(a.aero, n)))(_f.name)
_PARAM_GETTERS.update({
    "induced_drag_k": _induced_k,
    "stall_enabled": lambda a: 1.0 if a.stall.enabled else 0.0,
    "stall_blend_rate": lambda a: a.stall.blend_rate,
    "stall_alpha0_rad": lambda a: a.stall.alpha0_rad,
    "prop_is_motor": lambda a: 1.0 if a.propulsion.model == "beard_mclain" else 0.0,
    "max_thrust_N": lambda a: a.propulsion.max_thrust_N,
    "prop_diameter_m": lambda a: a.propulsion.prop_diameter_m,
    "KV_V_s_rad": lambda a: a.propulsion.KV_V_s_rad,
    "KQ_N_m_A": lambda a: a.propulsion.KQ_N_m_A,
    "resistance_ohm": lambda a: a.propulsion.resistance_ohm,
    "no_load_current_A": lambda a: a.propulsion.no_load_current_A,
    "max_voltage_V": lambda a: a.propulsion.max_voltage_V,
    "C_Q2": lambda a: a.propulsion.C_Q2,
    "C_Q1": lambda a: a.propulsion.C_Q1,
    "C_Q0": lambda a: a.propulsion.C_Q0,
    "C_T2": lambda a: a.propulsion.C_T2,
    "C_T1": lambda a: a.propulsion.C_T1,
    "C_T0": lambda a: a.propulsion.C_T0,
    "prop_torque_on_roll": lambda a: 1.0 if a.propulsion.torque_on_roll else 0.0,
    "prop_is_polynomial": lambda a: 1.0 if a.propulsion.model == "polynomial" else 0.0,
})
for _k in POLYNOMIAL_THRUST_KEYS:
    _PARAM_GETTERS[_k] = (lambda n: (lambda a: getattr(a.propulsion, n)))(_k)
PARAM_NAMES: tuple[str, ...] = tuple(_PARAM_GETTERS)
AERO_COEFFICIENTS: tuple[str, ...] = tuple(f.name for f in fields(Aero) if f.name != "oswald_efficiency")


# --------------------------------------------------------------------------------------------
# Loading and validation
# --------------------------------------------------------------------------------------------
_SECTIONS: dict[str, type] = {
    "provenance": Provenance,
    "mass": MassProperties,
    "geometry": Geometry,
    "environment": Environment,
    "aero": Aero,
    "stall": Stall,
    "propulsion": Propulsion,
    "actuators": Actuators,
    "envelope": Envelope,
    "actuator_map": ActuatorMaps,
}
_REQUIRED_SECTIONS = ("provenance", "mass", "geometry", "environment", "aero", "stall", "propulsion",
                      "actuators", "envelope", "actuator_map")

PROPULSION_MODELS: dict[str, tuple[str, ...]] = {
    "linear": ("max_thrust_N",),
    "beard_mclain": ("prop_diameter_m", "KV_V_s_rad", "KQ_N_m_A", "resistance_ohm", "no_load_current_A",
                     "max_voltage_V", "C_Q2", "C_Q1", "C_Q0", "C_T2", "C_T1", "C_T0", "torque_on_roll"),
    "polynomial": POLYNOMIAL_THRUST_KEYS,
}
"""The keys of ``[propulsion]`` each ``model`` uses: all of them must be stated, and keys of another
model are refused (they would be silently ignored). A new propulsion model adds its entry here."""

_MAP_OPTIONAL = ("aileron_channel", "elevator_channel", "rudder_channel", "throttle_channel", "pwm_trim_us",
                 "pwm_range_us", "pwm_throttle_min_us", "pwm_throttle_max_us")
_OPTIONAL_KEYS: dict[str, tuple[str, ...]] = {
    # what the numbers are not: notes and identification metadata
    "provenance": ("notes", "url", "method", "base_aircraft", "source_log", "segments_s", "r_squared"),
    # empty: a non-physical inertia is refused
    "mass": ("accept_nonphysical_inertia",),
    # channel 0: not known (a log's SERVOn_FUNCTION parameters are then needed); PWM: the RC standard
    "actuator_map.px4": _MAP_OPTIONAL,
    "actuator_map.ardupilot": _MAP_OPTIONAL,
    # absent: no JSBSim map (an aircraft not converted from JSBSim); the FCS position properties
    # default to JSBSim's standard names
    "actuator_map": ("jsbsim",),
    "actuator_map.jsbsim": ("elevator_property", "aileron_property", "rudder_property"),
}
"""Keys an aircraft file may leave out, per table, where leaving them out has a documented meaning
(the dataclass default). Every other key must be stated: a coefficient the model uses is written
``= 0.0`` when the term is zero. ``[stall]`` ``blend_rate`` / ``alpha0_rad`` may be left out when
``enabled = false``; ``[propulsion]`` follows :data:`PROPULSION_MODELS`."""


def _optional_keys(where: str, table: dict, fail) -> set[str]:
    optional = set(_OPTIONAL_KEYS.get(where, ()))
    if where == "stall" and table.get("enabled") is False:
        optional |= {"blend_rate", "alpha0_rad"}
    if where == "propulsion":
        model = table.get("model")
        if model is None:
            fail("missing key 'propulsion.model'")
        if model not in PROPULSION_MODELS:
            fail(f"'propulsion.model' must be one of {', '.join(repr(m) for m in PROPULSION_MODELS)}, got {model!r}")
        used = set(PROPULSION_MODELS[model]) | {"model"}
        for key, value in table.items():
            # another model's key would be silently ignored: an error, unless it is zero (files
            # and artifacts written by earlier fwctl versions list every model's keys, unused ones 0)
            if key not in used and key in {f.name for f in fields(Propulsion)} and value not in (0, 0.0, False):
                fail(f"'propulsion.{key}' is not a key of model = {model!r} (its keys: "
                     f"{', '.join(PROPULSION_MODELS[model])}; another model's keys may only be 0)")
        optional |= {f.name for f in fields(Propulsion)} - used
    return optional


_TOP_KEYS = {"schema_version", "name", "description"} | set(_SECTIONS)


# --------------------------------------------------------------------------------------------
# Finding aircraft files by name
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class AircraftDir:
    """One directory of the aircraft search path. ``origin``: ``"env"`` (an entry of
    ``$FWCTL_AIRCRAFT_PATH``), ``"user"`` (the user's config directory) or ``"shipped"``."""

    origin: str
    path: Path


@dataclass(frozen=True)
class AircraftFile:
    """An aircraft file found on the search path. ``shadowed_by`` is the file of the same name
    earlier on the path, which is the one used (None: this file is used)."""

    name: str
    path: Path
    origin: str
    shadowed_by: Path | None = None


def user_aircraft_dir() -> Path:
    """The user's aircraft directory: ``$XDG_CONFIG_HOME/fwctl/aircraft``, by default
    ``~/.config/fwctl/aircraft`` (a relative ``XDG_CONFIG_HOME`` is ignored, as the XDG base
    directory specification says)."""
    base = os.environ.get("XDG_CONFIG_HOME", "")
    root = Path(base) if base and Path(base).is_absolute() else Path.home() / ".config"
    return root / "fwctl" / "aircraft"


def aircraft_search_path() -> list[AircraftDir]:
    """The directories an aircraft name is looked up in, first match wins: the entries of
    ``$FWCTL_AIRCRAFT_PATH`` (separated by :data:`os.pathsep`, in order, empty entries ignored),
    then :func:`user_aircraft_dir`, then the shipped files. Directories that do not exist are
    listed too (and skipped by the lookup)."""
    entries = os.environ.get(AIRCRAFT_PATH_ENV, "").split(os.pathsep)
    dirs = [AircraftDir("env", Path(e).expanduser()) for e in entries if e]
    dirs.append(AircraftDir("user", user_aircraft_dir()))
    dirs.append(AircraftDir("shipped", AIRCRAFT_DIR))
    return dirs


def aircraft_files() -> list[AircraftFile]:
    """Every ``*.toml`` file on the search path, sorted by name and, within a name, in search
    order: the first of each name is used, the others are shadowed. A directory that appears
    twice on the path is read once."""
    files: list[AircraftFile] = []
    used: dict[str, Path] = {}
    seen: set[Path] = set()
    for d in aircraft_search_path():
        real = d.path.resolve()
        if real in seen or not d.path.is_dir():
            continue
        seen.add(real)
        for f in sorted(d.path.glob("*.toml")):
            if f.is_file():
                winner = used.setdefault(f.stem, f)
                files.append(AircraftFile(f.stem, f, d.origin, None if winner == f else winner))
    return sorted(files, key=lambda a: a.name)  # stable: search order kept within a name


def list_aircraft() -> list[str]:
    """The aircraft names the search path resolves, sorted."""
    return sorted({a.name for a in aircraft_files()})


def resolve_aircraft_path(name_or_path: str | Path) -> Path:
    """A path to a TOML file (given with a ``.toml`` suffix or a directory part, or an existing
    file), or an aircraft name looked up on :func:`aircraft_search_path`."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists() or len(p.parts) > 1:
        if not p.is_file():
            raise AircraftFileError("no such aircraft file", path=p)
        return p
    search = aircraft_search_path()
    for d in search:
        candidate = d.path / f"{p.name}.toml"
        if candidate.is_file():
            return candidate
    known = ", ".join(list_aircraft())
    searched = ", ".join(f"{d.path} ({AIRCRAFT_PATH_ENV if d.origin == 'env' else d.origin})" for d in search)
    raise AircraftFileError(f"unknown aircraft '{name_or_path}' (known: {known}; searched: {searched}; "
                            "or give a path to a TOML file)")


def load_aircraft(name_or_path: str | Path) -> Aircraft:
    """Read and validate an aircraft file; errors name the file and the key."""
    path = resolve_aircraft_path(name_or_path)
    logger.debug("aircraft %s: reading %s", name_or_path, path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise AircraftFileError(f"not valid TOML: {exc}", path=path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise AircraftFileError(f"cannot read: {exc}", path=path) from None
    return aircraft_from_dict(data, path=path, default_name=path.stem)


def aircraft_from_dict(data: dict, *, path: str | Path | None = None, default_name: str = "aircraft") -> Aircraft:
    def fail(msg: str):
        raise AircraftFileError(msg, path=path)

    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        fail(f"unknown key '{unknown[0]}' (allowed top-level keys: {', '.join(sorted(_TOP_KEYS))})")
    version = data.get("schema_version")
    if version is None:
        fail("missing key 'schema_version'")
    if version != SCHEMA_VERSION:
        fail(f"schema_version = {version!r} is not supported (this fwctl reads {SCHEMA_VERSION})")
    for sec in _REQUIRED_SECTIONS:
        if sec not in data:
            fail(f"missing table [{sec}]")
    built = {}
    for sec, cls in _SECTIONS.items():
        table = data.get(sec, {})
        if not isinstance(table, dict):
            fail(f"'{sec}' must be a table")
        built[sec] = _build(cls, table, sec, fail)
    name = data.get("name", default_name)
    desc = data.get("description", "")
    if not isinstance(name, str) or not isinstance(desc, str):
        fail("'name' and 'description' must be strings")
    ac = Aircraft(name=name, description=desc, path=None if path is None else str(path), **built)
    _check_physics(ac, fail)
    return ac


def _build(cls: type, table: dict, where: str, fail):
    hints = typing.get_type_hints(cls)
    known = {f.name: f for f in fields(cls)}
    for key in table:
        if key not in known:
            fail(f"unknown key '{where}.{key}'")
    optional = _optional_keys(where, table, fail)
    kwargs = {}
    for name, f in known.items():
        key = f"{where}.{name}"
        if name not in table:
            if name not in optional:
                fail(f"missing table [{key}]" if dataclasses.is_dataclass(hints[name]) else f"missing key '{key}'")
            continue
        kwargs[name] = _convert(hints[name], table[name], key, fail)
    return cls(**kwargs)


def _convert(tp, value, key: str, fail):
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            fail(f"'{key}' must be a table")
        return _build(tp, value, key, fail)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            fail(f"'{key}' must be a number, got {type(value).__name__}")
        if not math.isfinite(value):
            fail(f"'{key}' must be finite, got {value}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            fail(f"'{key}' must be an integer, got {type(value).__name__}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            fail(f"'{key}' must be true or false, got {type(value).__name__}")
        return value
    if tp is str:
        if not isinstance(value, str):
            fail(f"'{key}' must be a string, got {type(value).__name__}")
        return value
    if origin is dict:
        if not isinstance(value, dict):
            fail(f"'{key}' must be a table")
        return {str(k): _convert(float, v, f"{key}.{k}", fail) for k, v in value.items()}
    if origin is tuple:  # tuple[tuple[float, float], ...]
        if not isinstance(value, list) or not all(isinstance(v, list) and len(v) == 2 for v in value):
            fail(f"'{key}' must be a list of [start, end] pairs")
        return tuple((_convert(float, a, key, fail), _convert(float, b, key, fail)) for a, b in value)
    raise TypeError(f"unsupported field type {tp} for {key}")  # programming error


# Plausible ranges of a fixed-wing UAV or light aircraft (up to the 5700 kg of a light aeroplane,
# CS-23 / FAR 23 normal category): a number outside is a typing or unit error, not an aircraft.
MASS_RANGE_KG = (0.01, 5700.0)
SPAN_RANGE_M = (0.05, 40.0)
ASPECT_RATIO_RANGE = (0.5, 40.0)
RHO_RANGE_KG_M3 = (0.01, 1.6)
GRAVITY_RANGE_M_S2 = (9.7, 9.9)
AERO_COEFFICIENT_MAX = 1000.0
THRUST_TO_WEIGHT_MAX = 10.0
AIRSPEED_MAX_M_S = 150.0
TIME_CONSTANT_MAX_S = 5.0


def _check_physics(ac: Aircraft, fail) -> None:
    def in_range(key: str, value: float, lo: float, hi: float, what: str = "") -> None:
        if not (lo <= value <= hi):
            fail(f"'{key}' = {value:g} is implausible{what}: it must lie in [{lo:g}, {hi:g}]")

    m = ac.mass
    if m.mass_kg <= 0:
        fail(f"'mass.mass_kg' must be positive, got {m.mass_kg}")
    in_range("mass.mass_kg", m.mass_kg, *MASS_RANGE_KG, " for a fixed-wing UAV or light aircraft")
    for k in ("Jx_kg_m2", "Jy_kg_m2", "Jz_kg_m2"):
        if getattr(m, k) <= 0:
            fail(f"'mass.{k}' must be positive, got {getattr(m, k)}")
    g = ac.geometry
    for k in ("wing_area_m2", "span_m", "chord_m"):
        if getattr(g, k) <= 0:
            fail(f"'geometry.{k}' must be positive, got {getattr(g, k)}")
    in_range("geometry.span_m", g.span_m, *SPAN_RANGE_M)
    in_range("geometry.wing_area_m2", g.wing_area_m2, g.span_m**2 / ASPECT_RATIO_RANGE[1],
             g.span_m**2 / ASPECT_RATIO_RANGE[0], f" for span_m = {g.span_m:g} (aspect ratio "
             f"{ASPECT_RATIO_RANGE[0]:g} to {ASPECT_RATIO_RANGE[1]:g})")
    in_range("geometry.chord_m", g.chord_m, g.wing_area_m2 / g.span_m / 4, 4 * g.wing_area_m2 / g.span_m,
             " (within a factor 4 of wing_area_m2 / span_m)")
    for k in ("Jx_kg_m2", "Jy_kg_m2", "Jz_kg_m2"):
        # radius of gyration sqrt(J/m) at most the span
        in_range(f"mass.{k}", getattr(m, k), 0.0, m.mass_kg * g.span_m**2,
                 f" for mass_kg = {m.mass_kg:g} and span_m = {g.span_m:g} (radius of gyration above the span)")
    if m.Jx_kg_m2 * m.Jz_kg_m2 <= m.Jxz_kg_m2**2:
        fail(f"inertia is not positive definite: mass.Jx_kg_m2 * Jz_kg_m2 ({m.Jx_kg_m2 * m.Jz_kg_m2:.6g}) must "
             f"exceed Jxz_kg_m2^2 ({m.Jxz_kg_m2**2:.6g})")
    # principal moments of [[Jx, 0, -Jxz], [0, Jy, 0], [-Jxz, 0, Jz]]: Jy and those of the x-z block
    mid, radius = 0.5 * (m.Jx_kg_m2 + m.Jz_kg_m2), math.hypot(0.5 * (m.Jx_kg_m2 - m.Jz_kg_m2), m.Jxz_kg_m2)
    principal = sorted((mid - radius, m.Jy_kg_m2, mid + radius))
    if principal[2] > (principal[0] + principal[1]) * (1 + 1e-9) and not m.accept_nonphysical_inertia.strip():
        fail(f"inertia is not a rigid body's: its principal moments {[round(j, 4) for j in principal]} kg m^2 "
             "violate the triangle inequality (the largest exceeds the sum of the others); fix "
             "mass.Jx/Jy/Jz/Jxz_kg_m2, or say why they are kept in 'mass.accept_nonphysical_inertia'")
    if ac.environment.rho_kg_m3 <= 0:
        fail("'environment.rho_kg_m3' must be positive")
    in_range("environment.rho_kg_m3", ac.environment.rho_kg_m3, *RHO_RANGE_KG_M3)
    in_range("environment.gravity_m_s2", ac.environment.gravity_m_s2, *GRAVITY_RANGE_M_S2)
    for k in AERO_COEFFICIENTS:
        in_range(f"aero.{k}", getattr(ac.aero, k), -AERO_COEFFICIENT_MAX, AERO_COEFFICIENT_MAX)
    a = ac.actuators
    if not (a.throttle_min < a.throttle_max):
        fail(f"limits out of order: actuators.throttle_min ({a.throttle_min}) >= throttle_max ({a.throttle_max})")
    if a.throttle_min < 0 or a.throttle_max > 1:
        fail("actuators.throttle_min/max must lie in [0, 1]")
    for k in ("elevator_max_deg", "aileron_max_deg", "rudder_max_deg"):
        if not (0 <= getattr(a, k) <= 90):
            fail(f"'actuators.{k}' must lie in [0, 90], got {getattr(a, k)}")
    if a.elevator_max_deg == 0 or a.aileron_max_deg == 0:
        fail("actuators: elevator and aileron (or elevon) deflections are required (max_deg > 0)")
    for k in ("surface_rate_max_deg_s", "throttle_rate_max_per_s", "surface_time_constant_s",
              "throttle_time_constant_s"):
        if getattr(a, k) <= 0:
            fail(f"'actuators.{k}' must be positive, got {getattr(a, k)}")
    for k in ("surface_time_constant_s", "throttle_time_constant_s"):
        in_range(f"actuators.{k}", getattr(a, k), 0.0, TIME_CONSTANT_MAX_S)
    env = ac.envelope
    if not (0 < env.airspeed_min_m_s < env.airspeed_max_m_s):
        fail(f"limits out of order: envelope.airspeed_min_m_s ({env.airspeed_min_m_s}) must be positive and "
             f"below airspeed_max_m_s ({env.airspeed_max_m_s})")
    in_range("envelope.airspeed_max_m_s", env.airspeed_max_m_s, 0.0, AIRSPEED_MAX_M_S)
    if not (env.airspeed_min_m_s <= env.cruise_airspeed_m_s <= env.airspeed_max_m_s):
        fail(f"'envelope.cruise_airspeed_m_s' ({env.cruise_airspeed_m_s}) must lie within [airspeed_min_m_s, "
             f"airspeed_max_m_s] ([{env.airspeed_min_m_s}, {env.airspeed_max_m_s}])")
    if not (0 < env.alpha_stall_deg < 45):
        fail(f"'envelope.alpha_stall_deg' must lie in (0, 45), got {env.alpha_stall_deg}")
    if not (0 < env.bank_max_deg < 90):
        fail(f"'envelope.bank_max_deg' must lie in (0, 90), got {env.bank_max_deg}")
    if env.load_factor_max <= 1:
        fail(f"'envelope.load_factor_max' must exceed 1, got {env.load_factor_max}")
    in_range("envelope.load_factor_max", env.load_factor_max, 1.0, 15.0)
    if env.load_factor_max * math.cos(math.radians(env.bank_max_deg)) < 1 - 1e-9:
        fail(f"'envelope.load_factor_max' ({env.load_factor_max}) is below the load factor of a level turn at "
             f"bank_max_deg ({1 / math.cos(math.radians(env.bank_max_deg)):.3f})")
    for k in ("climb_rate_max_m_s", "sink_rate_max_m_s", "body_rate_max_rad_s"):
        if getattr(env, k) <= 0:
            fail(f"'envelope.{k}' must be positive")
    for k in ("climb_rate_max_m_s", "sink_rate_max_m_s"):
        if getattr(env, k) >= env.airspeed_max_m_s:
            fail(f"'envelope.{k}' ({getattr(env, k)}) must be below airspeed_max_m_s ({env.airspeed_max_m_s})")
    in_range("envelope.body_rate_max_rad_s", env.body_rate_max_rad_s, 0.0, 50.0)
    p = ac.propulsion
    if p.model not in PROPULSION_MODELS:
        fail(f"'propulsion.model' must be one of {', '.join(repr(k) for k in PROPULSION_MODELS)}, got {p.model!r}")
    weight_n = m.mass_kg * ac.environment.gravity_m_s2
    if p.model == "linear":
        if p.max_thrust_N <= 0:
            fail("'propulsion.max_thrust_N' must be positive for model = \"linear\"")
        in_range("propulsion.max_thrust_N", p.max_thrust_N, 0.0, THRUST_TO_WEIGHT_MAX * weight_n,
                 f" (thrust-to-weight at most {THRUST_TO_WEIGHT_MAX:g})")
    elif p.model == "beard_mclain":
        for k in ("prop_diameter_m", "KV_V_s_rad", "KQ_N_m_A", "resistance_ohm", "max_voltage_V"):
            if getattr(p, k) <= 0:
                fail(f"'propulsion.{k}' must be positive for model = \"beard_mclain\"")
        if p.no_load_current_A < 0:
            fail("'propulsion.no_load_current_A' must not be negative")
        in_range("propulsion.prop_diameter_m", p.prop_diameter_m, 0.0, g.span_m)
    elif p.model == "polynomial":
        if not any(getattr(p, k) for k in POLYNOMIAL_THRUST_KEYS):
            fail("model = \"polynomial\" needs thrust coefficients (propulsion.T_t*v*_*)")
    if ac.stall.enabled and (ac.stall.blend_rate <= 0 or ac.stall.alpha0_rad <= 0):
        fail("stall.blend_rate and stall.alpha0_rad must be positive")
    if ac.stall.enabled:
        in_range("stall.alpha0_rad", ac.stall.alpha0_rad, 0.0, math.pi / 2)
    if ac.aero.oswald_efficiency < 0 or ac.aero.oswald_efficiency > 1.5:
        fail("'aero.oswald_efficiency' must lie in [0, 1.5] (0 = no polar term)")
    surfaces = {"aileron": a.aileron_max_deg, "elevator": a.elevator_max_deg, "rudder": a.rudder_max_deg}
    for conv in ("px4", "ardupilot"):
        amap = getattr(ac.actuator_map, conv)
        for surface, max_deg in surfaces.items():
            sign = getattr(amap, f"{surface}_sign")
            key = f"actuator_map.{conv}.{surface}_sign"
            if max_deg > 0 and sign not in (-1.0, 1.0):
                fail(f"'{key}' must be 1 or -1 for a surface the aircraft has (actuators.{surface}_max_deg = "
                     f"{max_deg:g}), got {sign:g}")
            if max_deg == 0 and sign not in (-1.0, 0.0, 1.0):
                fail(f"'{key}' must be 0, 1 or -1, got {sign:g}")
        seen: dict[int, str] = {}
        for role in ("aileron", "elevator", "rudder", "throttle"):
            ch = getattr(amap, f"{role}_channel")
            key = f"actuator_map.{conv}.{role}_channel"
            if not (0 <= ch <= 32):
                fail(f"'{key}' must lie in [1, 32] (0: not known), got {ch}")
            if ch and ch in seen:
                fail(f"'{key}' = {ch} is also {seen[ch]}_channel: each output needs its own servo channel")
            if ch:
                seen[ch] = role
        if not (amap.pwm_range_us > 0 and amap.pwm_throttle_min_us < amap.pwm_throttle_max_us):
            fail(f"actuator_map.{conv}: pwm_range_us must be positive and pwm_throttle_min_us below "
                 "pwm_throttle_max_us")


# --------------------------------------------------------------------------------------------
# Writing (sysid output)
# --------------------------------------------------------------------------------------------
def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int,)) and not isinstance(v, bool):
        return str(v)
    if isinstance(v, float):
        return repr(float(v))
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(type(v))


def aircraft_to_toml(ac: Aircraft, *, header: str = "") -> str:
    """Serialise to TOML text that :func:`load_aircraft` reads back to an equal :class:`Aircraft`."""
    lines = [f"# {line}" for line in header.splitlines()] if header else []
    lines += [f"schema_version = {ac.schema_version}", f"name = {_toml_value(ac.name)}",
              f"description = {_toml_value(ac.description)}"]

    def emit(table_name: str, obj) -> None:
        scalars, subtables = [], []
        for f in fields(obj):
            if isinstance(obj, Propulsion) and f.name != "model" and f.name not in PROPULSION_MODELS[obj.model]:
                continue  # another model's key: refused by the loader
            if isinstance(obj, MassProperties) and f.name == "accept_nonphysical_inertia" and not obj.accept_nonphysical_inertia:
                continue  # no reason given: the inertia is physical
            v = getattr(obj, f.name)
            if dataclasses.is_dataclass(v):
                subtables.append((f"{table_name}.{f.name}", v))
            elif isinstance(v, dict):
                if v:
                    subtables.append((f"{table_name}.{f.name}", v))
            else:
                if isinstance(v, tuple) and not v:
                    continue
                if isinstance(v, tuple):
                    v = [list(x) for x in v]
                scalars.append(f"{f.name} = {_toml_value(v)}")
        lines.append("")
        lines.append(f"[{table_name}]")
        lines.extend(scalars)
        for name, sub in subtables:
            if isinstance(sub, dict):
                lines.append("")
                lines.append(f"[{name}]")
                lines.extend(f"{k} = {_toml_value(float(x))}" for k, x in sub.items())
            else:
                emit(name, sub)

    for sec in _SECTIONS:
        emit(sec, getattr(ac, sec))
    return "\n".join(lines) + "\n"
