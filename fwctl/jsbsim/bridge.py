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
  ``fcs/throttle-cmd-norm[i]`` of every engine) through the aircraft's
  :class:`fwctl.aircraft.JSBSimActuatorMap`, *measured* on the FCS when the bridge opens
  (:func:`fwctl.jsbsim.fcs.measure_actuator_map`: each command swept over [−1, 1], so asymmetric
  ranges such as the c172p's elevator, −28°/+23°, are inverted exactly; each surface's sign found
  by a held manoeuvre, never assumed). The applied inputs are read back from the map's
  ``fcs/*-pos-rad`` properties and ``fcs/throttle-pos-norm[i]``.
* **wind** — the velocity of the air mass, NED (m/s), is written to ``atmosphere/wind-*-fps``;
  JSBSim's own turbulence is off, so the wind is whatever fwctl's wind field says.
"""

from __future__ import annotations


import numpy as np

from fwctl.errors import AircraftFileError
from fwctl.jsbsim.fcs import measure_actuator_map
from fwctl.jsbsim.fdm import FT_M, LBF_N, SLUG_KG, open_fdm
from fwctl.jsbsim.model_files import JSBSimModel
from fwctl.model.geodesy import DEFAULT_HOME, geodetic_to_ned, ned_to_geodetic
from fwctl.aircraft import JSBSIM_COMMANDS
from fwctl.model.layout import STATE, make_state, rotation_from_state
from fwctl.model.rotation import R_to_euler, euler_to_R

DEFAULT_DT_S = 1.0 / 120.0
"""JSBSim's own default integration step (s)."""

_SETTLE_S = 0.6  # FCS lags of JSBSim aircraft settle in well under 0.5 s


class JSBSimBridge:
    """A JSBSim aircraft at integration step ``dt_s`` (s), its state in fwctl's layout about
    ``home_lla`` (lat °, lon °, altitude AMSL m). :meth:`initialize` places it; then
    :meth:`set_inputs`, :meth:`set_wind` and :meth:`run` fly it and :meth:`state` reads it."""

    def __init__(self, model: JSBSimModel, *, dt_s: float = DEFAULT_DT_S,
                 home_lla: tuple[float, float, float] = DEFAULT_HOME):
        self.model = model
        self.dt_s = float(dt_s)
        self.home_lla = tuple(float(v) for v in home_lla)
        self.fdm = open_fdm(model, dt_s=dt_s)
        fdm = self.fdm
        fdm["atmosphere/turb-type"] = 0  # the wind is fwctl's (set_wind), never JSBSim's own
        self.n_engines = int(fdm.get_propulsion().get_num_engines())
        if self.n_engines < 1:
            raise AircraftFileError("the JSBSim aircraft has no engine: fwctl flies powered aircraft only",
                                    path=model.xml)
        self.actuator_map, self.sweeps = measure_actuator_map(fdm, path=model.xml)
        pm = fdm.get_property_manager()
        self._positions = tuple(p if pm.hasNode(p) else None for p in self.actuator_map.position_properties)
        fdm["forces/hold-down"] = 0.0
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
        fdm["forces/hold-down"] = 0.0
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
        cmd = self.actuator_map.to_commands(u)[0]
        for k, prop in enumerate(JSBSIM_COMMANDS[1:], start=1):
            fdm[prop] = float(cmd[k])
        for i in range(self.n_engines):
            fdm[f"{JSBSIM_COMMANDS[0]}[{i}]"] = float(cmd[0])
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
        m = self.actuator_map
        pos = [fdm[p] if p is not None else 0.0 for p in self._positions]
        throttle = np.mean([fdm[f"fcs/throttle-pos-norm[{i}]"] for i in range(self.n_engines)])
        return m.from_positions([throttle], pos)[0]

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
