"""One JSBSim aircraft driven in fwctl's terms: named state, internal inputs, NED wind.

:class:`JSBSimBridge` owns a ``jsbsim.FGFDMExec`` and translates both ways:

* **state** — JSBSim's geodetic position of the CG, Earth-relative NED velocity, Euler attitude
  and body rates become fwctl's 18-state (:data:`fwctl.model.layout.STATE`): ``p`` NED (m) about
  the home point ``home_lla`` (WGS-84 latitude, longitude in degrees, altitude AMSL in m, the
  geodesy of :mod:`fwctl.model.geodesy`), ``v`` NED (m/s), ``R`` body FRD → NED, ``ω`` body FRD
  (rad/s). JSBSim's body axes are FRD already; its Earth rotates (7.3e-5 rad/s) and is round,
  which fwctl's model neglects.
* **inputs** — fwctl's internal inputs (δt in [0, 1]; δe, δa, δr in rad, Beard & McLain signs:
  +δe trailing edge down, +δa right wing down, +δr nose left) become JSBSim FCS commands
  (``fcs/elevator-cmd-norm``, ``fcs/aileron-cmd-norm``, ``fcs/rudder-cmd-norm``,
  ``fcs/throttle-cmd-norm[i]`` of every engine) through the :class:`CommandMap`, which is
  *measured* on the FCS: each command is swept over [−1, 1] and the surface position JSBSim
  settles at is tabulated, so asymmetric ranges (the c172p's elevator: −28°/+23°) and any static
  gearing are inverted exactly. The applied inputs are read back from ``fcs/*-pos-rad``
  (aileron: (left − right)/2) and ``fcs/throttle-pos-norm[i]``.
* **sign** of each surface (JSBSim's position → Beard & McLain) is found by a known manoeuvre,
  never assumed: a positive elevator position must give a nose-down, a positive aileron position
  a right-wing-down, a positive rudder position a nose-left aerodynamic moment, or the sign is −1.
* **wind** — the velocity of the air mass, NED (m/s), is written to ``atmosphere/wind-*-fps``;
  JSBSim's own turbulence is off, so the wind is whatever fwctl's wind field says.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fwctl.errors import AircraftFileError
from fwctl.jsbsim.fdm import FT_M, LBF_N, SLUG_KG, open_fdm
from fwctl.jsbsim.model_files import JSBSimModel
from fwctl.model.geodesy import geodetic_to_ned, ned_to_geodetic
from fwctl.model.layout import INPUT, NU, STATE, make_state, rotation_from_state
from fwctl.model.rotation import R_to_euler, euler_to_R

DEFAULT_DT_S = 1.0 / 120.0
"""JSBSim's own default integration step (s)."""
DEFAULT_HOME_LLA = (47.3977, 8.5456, 0.0)
"""Home point (lat °, lon °, altitude AMSL m) when none is given: PX4 SITL's default home (Zurich),
at sea level so that fwctl's altitudes are altitudes above mean sea level."""

SURFACES = ("delta_e", "delta_a", "delta_r")
"""The internal surface inputs, in :data:`fwctl.model.layout.INPUT` names."""

_CMD = {"delta_e": "fcs/elevator-cmd-norm", "delta_a": "fcs/aileron-cmd-norm", "delta_r": "fcs/rudder-cmd-norm"}
_MOMENT = {"delta_e": ("moments/m-aero-lbsft", -1.0), "delta_a": ("moments/l-aero-lbsft", 1.0),
           "delta_r": ("moments/n-aero-lbsft", -1.0)}
"""Moment property and the sign of the moment a positive Beard & McLain deflection must give."""
_SWEEP = np.linspace(-1.0, 1.0, 41)
_SETTLE_S = 0.6  # FCS lags of JSBSim aircraft settle in well under 0.5 s


def _position(fdm, surface: str) -> float:
    """JSBSim's position (rad) of an internal surface (aileron: mean of left and −right)."""
    if surface == "delta_a":
        return 0.5 * (fdm["fcs/left-aileron-pos-rad"] - fdm["fcs/right-aileron-pos-rad"])
    return fdm["fcs/elevator-pos-rad"] if surface == "delta_e" else fdm["fcs/rudder-pos-rad"]


@dataclass(frozen=True)
class SurfaceMap:
    """One surface: JSBSim command property, the measured settled position (rad, JSBSim's sign)
    at each command of ``commands``, and ``sign`` (Beard & McLain deflection = sign × position)."""

    command_property: str
    commands: np.ndarray
    positions_rad: np.ndarray
    sign: float

    @property
    def present(self) -> bool:
        return float(np.ptp(self.positions_rad)) > 1e-6

    @property
    def deflection_range_rad(self) -> tuple[float, float]:
        """(lowest, highest) internal deflection (rad) the FCS can reach."""
        ends = self.sign * self.positions_rad[[0, -1]]
        return float(ends.min()), float(ends.max())

    def command_for(self, deflection_rad: float) -> float:
        """The command (in [−1, 1]) whose settled position is ``deflection_rad`` (internal sign),
        clipped to the reachable range."""
        if not self.present:
            return 0.0
        pos = deflection_rad * self.sign
        order = np.argsort(self.positions_rad)
        return float(np.interp(pos, self.positions_rad[order], self.commands[order]))


@dataclass(frozen=True)
class CommandMap:
    """The measured map between fwctl's internal inputs and a JSBSim aircraft's FCS commands
    (one :class:`SurfaceMap` per surface of :data:`SURFACES`, and the engines' throttles)."""

    surfaces: dict
    n_engines: int

    @classmethod
    def measure(cls, fdm, *, airspeed_m_s: float = 30.0, altitude_m: float = 1500.0) -> CommandMap:
        """Sweep each surface command on ``fdm`` (its state is reset afterwards by the caller's
        ``initialize``): settled position per command, and the sign of the aerodynamic moment of
        a ±30 % command at ``airspeed_m_s``, ``altitude_m``, α = 0."""
        fdm["ic/h-sl-ft"] = altitude_m / FT_M
        fdm["ic/vt-fps"] = airspeed_m_s / FT_M
        for prop in ("ic/alpha-rad", "ic/beta-rad", "ic/phi-rad", "ic/theta-rad", "ic/p-rad_sec", "ic/q-rad_sec",
                     "ic/r-rad_sec"):
            fdm[prop] = 0.0
        n_settle = max(1, int(round(_SETTLE_S / fdm.get_delta_t())))

        def settle(commands: dict[str, float]) -> None:
            for prop, value in commands.items():
                fdm[prop] = value
            fdm.run_ic()
            for _ in range(n_settle):
                fdm.run()
            fdm.run_ic()  # back to the initial condition; surface positions stay where they settled

        neutral = {p: 0.0 for p in _CMD.values()}
        surfaces = {}
        for name in SURFACES:
            prop = _CMD[name]
            positions = []
            for c in _SWEEP:
                settle({**neutral, prop: float(c)})
                positions.append(_position(fdm, name))
            positions = np.array(positions)
            moment_prop, wanted = _MOMENT[name]
            settle({**neutral, prop: 0.3})
            up = fdm[moment_prop]
            settle({**neutral, prop: -0.3})
            down = fdm[moment_prop]
            dpos = positions[np.searchsorted(_SWEEP, 0.3)] - positions[np.searchsorted(_SWEEP, -0.3)]
            dmoment = up - down
            # moment per unit JSBSim position, against the moment a positive internal deflection gives
            sign = 1.0 if dpos == 0 or np.sign(dmoment / dpos) == wanted else -1.0
            surfaces[name] = SurfaceMap(prop, _SWEEP.copy(), positions, sign)
        settle(neutral)
        return cls(surfaces=surfaces, n_engines=int(fdm.get_propulsion().get_num_engines()))


class JSBSimBridge:
    """A JSBSim aircraft at integration step ``dt_s`` (s), its state in fwctl's layout about
    ``home_lla`` (lat °, lon °, altitude AMSL m). :meth:`initialize` places it; then
    :meth:`set_inputs`, :meth:`set_wind` and :meth:`run` fly it and :meth:`state` reads it."""

    def __init__(self, model: JSBSimModel, *, dt_s: float = DEFAULT_DT_S,
                 home_lla: tuple[float, float, float] = DEFAULT_HOME_LLA):
        self.model = model
        self.dt_s = float(dt_s)
        self.home_lla = tuple(float(v) for v in home_lla)
        self.fdm = open_fdm(model, dt_s=dt_s)
        fdm = self.fdm
        fdm["atmosphere/turb-type"] = 0  # the wind is fwctl's (set_wind), never JSBSim's own
        self.command_map = CommandMap.measure(fdm)
        self.n_engines = self.command_map.n_engines
        if self.n_engines < 1:
            raise AircraftFileError("the JSBSim aircraft has no engine: fwctl flies powered aircraft only",
                                    path=model.xml)
        self._wind = np.zeros(3)

    # --- placing the aircraft -------------------------------------------------------------------
    def initialize(self, x: np.ndarray, u: np.ndarray, wind_ned=(0.0, 0.0, 0.0)) -> None:
        """JSBSim's initial condition from an fwctl state ``x`` and inputs ``u``: position, NED
        velocity, attitude and body rates; surfaces and throttle commanded to ``u`` and settled
        there; engines running at the steady state of that throttle; the wind ``wind_ned``."""
        fdm = self.fdm
        x = np.asarray(x, dtype=float)
        lat, lon, alt = ned_to_geodetic(STATE.get(x, "p"), self.home_lla)
        roll, pitch, yaw = R_to_euler(rotation_from_state(x))
        v = STATE.get(x, "v")
        om = STATE.get(x, "omega")
        w = np.asarray(wind_ned, dtype=float)
        ic = {"ic/lat-geod-rad": np.radians(float(lat)), "ic/long-gc-rad": np.radians(float(lon)),
              "ic/h-sl-ft": float(alt) / FT_M, "ic/phi-rad": roll, "ic/theta-rad": pitch, "ic/psi-true-rad": yaw,
              "ic/vn-fps": v[0] / FT_M, "ic/ve-fps": v[1] / FT_M, "ic/vd-fps": v[2] / FT_M,
              "ic/p-rad_sec": om[0], "ic/q-rad_sec": om[1], "ic/r-rad_sec": om[2],
              # run_ic replaces the atmosphere's wind by the initial condition's (horizontal only;
              # the direction is where the air moves to)
              "ic/vw-mag-fps": float(np.hypot(w[0], w[1])) / FT_M,
              "ic/vw-dir-deg": float(np.degrees(np.arctan2(w[1], w[0])))}
        self.set_inputs(u)
        self._set_ic(ic)
        n_settle = max(1, int(round(_SETTLE_S / self.dt_s)))
        for _ in range(n_settle):  # the FCS lags settle at the commands; the state is reset below
            fdm.run()
        fdm["propulsion/set-running"] = -1
        self._set_ic(ic)
        fdm.get_propulsion().get_steady_state()
        fdm.run_ic()
        self.set_wind(w)

    def _set_ic(self, ic: dict) -> None:
        fdm = self.fdm
        for prop, value in ic.items():
            fdm[prop] = float(value)
        fdm.run_ic()

    # --- driving it -----------------------------------------------------------------------------
    def set_inputs(self, u: np.ndarray) -> None:
        """Command internal inputs ``u`` (δt in [0, 1]; δe, δa, δr rad) to the FCS."""
        fdm = self.fdm
        u = np.asarray(u, dtype=float)
        for name in SURFACES:
            sm = self.command_map.surfaces[name]
            fdm[sm.command_property] = sm.command_for(float(u[INPUT.index(name)]))
        thr = float(np.clip(u[INPUT.index("delta_t")], 0.0, 1.0))
        for i in range(self.command_map.n_engines):
            fdm[f"fcs/throttle-cmd-norm[{i}]"] = thr
            fdm[f"fcs/mixture-cmd-norm[{i}]"] = 1.0

    def set_wind(self, wind_ned) -> None:
        """The velocity of the air mass, NED (m/s), from now on."""
        w = np.asarray(wind_ned, dtype=float)
        self._wind = w.copy()
        fdm = self.fdm
        fdm["atmosphere/wind-north-fps"] = w[0] / FT_M
        fdm["atmosphere/wind-east-fps"] = w[1] / FT_M
        fdm["atmosphere/wind-down-fps"] = w[2] / FT_M

    def run(self, n: int = 1) -> None:
        """``n`` JSBSim steps of ``dt_s``."""
        fdm = self.fdm
        for _ in range(n):
            fdm.run()

    @property
    def time_s(self) -> float:
        return float(self.fdm.get_sim_time())

    # --- reading it ------------------------------------------------------------------------------
    def state(self) -> np.ndarray:
        """fwctl's state (:data:`STATE`) of the aircraft now."""
        fdm = self.fdm
        p = geodetic_to_ned(np.degrees(fdm["position/lat-geod-rad"]), np.degrees(fdm["position/long-gc-rad"]),
                            fdm["position/h-sl-meters"], self.home_lla)
        v = np.array([fdm["velocities/v-north-fps"], fdm["velocities/v-east-fps"], fdm["velocities/v-down-fps"]]) * FT_M
        R = euler_to_R(fdm["attitude/phi-rad"], fdm["attitude/theta-rad"], fdm["attitude/psi-rad"])
        om = np.array([fdm["velocities/p-rad_sec"], fdm["velocities/q-rad_sec"], fdm["velocities/r-rad_sec"]])
        return make_state(p, v, R, om)

    def applied_inputs(self) -> np.ndarray:
        """The inputs JSBSim applies now (internal convention): surface positions × sign, mean
        throttle position of the engines."""
        fdm = self.fdm
        u = np.zeros(NU)
        for name in SURFACES:
            sm = self.command_map.surfaces[name]
            u[INPUT.index(name)] = sm.sign * _position(fdm, name) if sm.present else 0.0
        u[INPUT.index("delta_t")] = np.mean([fdm[f"fcs/throttle-pos-norm[{i}]"] for i in range(self.n_engines)])
        return u

    def wind(self) -> np.ndarray:
        """The wind JSBSim flies in (``atmosphere/total-wind-*``, NED m/s)."""
        fdm = self.fdm
        return np.array([fdm["atmosphere/total-wind-north-fps"], fdm["atmosphere/total-wind-east-fps"],
                         fdm["atmosphere/total-wind-down-fps"]]) * FT_M

    def measurements(self) -> dict:
        """What an IMU and air-data system would see, from JSBSim: ``specific_force_body`` (m/s²,
        body FRD, at the CG: every force but weight over the mass), ``omega_dot`` (rad/s²),
        ``airspeed`` (m/s), ``alpha`` and ``beta`` (rad)."""
        fdm = self.fdm
        mass = fdm["inertia/mass-slugs"] * SLUG_KG
        f = np.array([sum(fdm[f"forces/fb{a}-{src}-lbs"] for src in ("aero", "prop", "gear", "external"))
                      for a in "xyz"]) * LBF_N
        return {"specific_force_body": f / mass,
                "omega_dot": np.array([fdm["accelerations/pdot-rad_sec2"], fdm["accelerations/qdot-rad_sec2"],
                                       fdm["accelerations/rdot-rad_sec2"]]),
                "airspeed": fdm["velocities/vt-fps"] * FT_M, "alpha": fdm["aero/alpha-rad"],
                "beta": fdm["aero/beta-rad"]}
