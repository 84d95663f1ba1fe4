"""Synthetic identification flights: manoeuvres flown by ``fwctl sim``'s closed loop.

The same plant, actuators, wind and sensor models as ``fwctl sim``
(:class:`fwctl.sim.closed_loop.ClosedLoop`), with the identification autopilot as the
controller instead of the NMPC. From a trim (:func:`fwctl.model.trim.trim`):

* the controller is :class:`fwctl.sim.stabilizer.AttitudeHoldStabilizer` (PD on roll and pitch
  through aileron and elevator, a yaw damper on the rudder, proportional airspeed hold on the
  throttle, the roll reference alternating between gentle left and right banks so that the
  heading, and the wind relative to the body, changes), flying on the true state and wind;
* excitation offsets (:mod:`fwctl.sim.excitation`, by default :func:`default_excitation
  <fwctl.sim.excitation.default_excitation>`) are added to its commands;
* a mean wind plus Dryden turbulence (:class:`fwctl.sim.environment.DrydenTurbulence`);
* the plant (:class:`fwctl.sim.plant.Plant`, RK4 of the one dynamics core at ``substeps``
  sub-steps per control period, 1 kHz by default) driven through the aircraft's actuators
  (:meth:`fwctl.sim.actuators.ActuatorModel.for_aircraft`: limits, first-order lags, rate
  limits); the control loop runs at ``rate_hz`` with commands held over a period. The recorded
  inputs are the actual surface positions at the samples (as a surface position feedback would
  log them), so they are continuous in time like real servo outputs;
* sensor noise and biases (:class:`fwctl.sim.sensors.SensorModel`).

The random streams (turbulence, sensors) derive from ``seed`` as in ``fwctl sim``
(:func:`fwctl.sim.environment.random_stream`). The recorded sensor view is what a real log
would hold: attitude quaternion, gyro, accelerometer specific force (body FRD), position/velocity
(NED), airspeed magnitude, the WIND ESTIMATE (the mean wind, never the true turbulent wind), air
density and the inputs the plant received (internal deflections).
:meth:`SyntheticFlight.write_mcap` writes them as the :data:`fwctl.io.topics.SENSORS` topic,
the layout ``fwctl sysid`` reads from sim MCAPs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fwctl.aircraft import Aircraft
from fwctl.io import topics
from fwctl.io.mcap import ArtifactWriter, write_rows
from fwctl.model.dynamics import forces_function
from fwctl.model.layout import INPUT, STATE, rotation_from_state
from fwctl.model.rotation import R_to_euler, R_to_quat
from fwctl.model.trim import trim
from fwctl.sim.closed_loop import ClosedLoop, Scenario
from fwctl.sim.environment import random_stream
from fwctl.sim.excitation import Doublet, Excitation, Maneuver3211, campaign_airspeeds, default_excitation
from fwctl.sim.plant import Plant
from fwctl.sim.sensors import SensorModel
from fwctl.sim.stabilizer import AttitudeHoldStabilizer


@dataclass
class SyntheticFlight:
    """A simulated flight: truth and the noisy sensor record, sampled at ``rate_hz``.

    ``sensors`` maps every field of :data:`fwctl.io.topics.SENSORS_FIELDS` to an (n,) array;
    ``x`` (n, 18) / ``u`` (n, 4) / ``wind_true`` (n, 3, NED m/s) are the plant truth.
    """

    aircraft: Aircraft
    t_s: np.ndarray
    x: np.ndarray
    u: np.ndarray
    wind_true: np.ndarray
    wind_mean: np.ndarray
    sensors: dict[str, np.ndarray]
    rate_hz: float
    info: dict = field(default_factory=dict)

    def sensor_matrix(self) -> np.ndarray:
        return np.column_stack([self.sensors[f] for f in topics.SENSORS_FIELDS])

    def write_mcap(self, path) -> None:
        """Write the sensor record (SENSORS topic) and the truth (STATE, INPUT, WIND) as MCAP."""
        from fwctl.aircraft import aircraft_to_toml

        with ArtifactWriter(str(path), kind="sim", metadata={"aircraft": self.aircraft.name,
                                                            "generator": "sysid.synthetic"}) as w:
            write_rows(w, topics.SENSORS, topics.SENSORS_SCHEMA, topics.SENSORS_FIELDS, self.t_s,
                       self.sensor_matrix())
            write_rows(w, topics.INPUT, topics.INPUT_SCHEMA, topics.INPUT_FIELDS, self.t_s, self.u)
            est = np.column_stack([self.sensors["wind_n_m_s"], self.sensors["wind_e_m_s"],
                                   self.sensors["wind_d_m_s"]])
            write_rows(w, topics.WIND, topics.WIND_SCHEMA, topics.WIND_FIELDS, self.t_s,
                       np.column_stack([self.wind_true, est]))
            write_rows(w, topics.STATE, topics.STATE_SCHEMA, topics.STATE_FIELDS, self.t_s,
                       self.state_rows())
            w.attach(topics.ATTACHMENT_AIRCRAFT, aircraft_to_toml(self.aircraft).encode(), "application/toml")

    def state_rows(self) -> np.ndarray:
        """Rows of :data:`fwctl.io.topics.STATE_FIELDS` from the truth."""
        out = forces_function().map(len(self.t_s))(x=self.x.T, u=self.u.T, wind=self.wind_true.T,
                                                   params=self.aircraft.param_vector())
        sf = np.asarray(out["specific_force_body"]).T
        wdot = np.asarray(out["omega_dot"]).T
        va, al, be = (np.asarray(out[k]).ravel() for k in ("airspeed", "alpha", "beta"))
        R = rotation_from_state(self.x)
        q = np.array([R_to_quat(r) for r in R])
        eul = np.array([R_to_euler(r) for r in R])
        return np.column_stack([self.x[:, STATE.slice("p")], self.x[:, STATE.slice("v")], q,
                                self.x[:, STATE.slice("omega")], va, al, be, eul, sf, wdot])


class _FlightRecord:
    """The closed loop's recorder for a synthetic flight: the truth at every control step.

    The plant holds each actuator position over the sub-step it ends (:meth:`Plant.step
    <fwctl.sim.plant.Plant.step>`), so at a sample time t it applies the position u(t) just
    before t and u(t + h) just after (h the plant step). The recorded input is their mean, the
    held input averaged over the plant step centred on t: recording u(t) alone would put the
    inputs h/2 behind the response they drive (a bias of ~2 % in the roll derivatives at 1 kHz).
    """

    def __init__(self, n: int):
        self.x = np.empty((n, STATE.size))
        self.u_before = np.empty((n, INPUT.size))
        self.u_after = np.empty((n, INPUT.size))
        self.wind = np.empty((n, 3))
        self.notes: list[str] = []
        self.plant: Plant | None = None
        self._k = 0

    def record(self, *, t: float, x: np.ndarray, u_applied: np.ndarray, wind: np.ndarray, **_) -> None:
        k = self._k
        self.x[k], self.u_before[k], self.wind[k] = x, u_applied, wind
        if k > 0:
            self.u_after[k - 1] = self.plant.substep_inputs[:, 0]
        self._k += 1

    def log(self, t: float, text: str) -> None:
        self.notes.append(f"t = {t:.2f} s: {text}")

    def inputs(self) -> np.ndarray:
        """(n, 4) recorded inputs (class docstring), once the flight is over."""
        self.u_after[self._k - 1] = self.plant.substep_inputs[:, 0]
        return 0.5 * (self.u_before + self.u_after)


def _sensor_rows(sensors: SensorModel, t_s: np.ndarray, x: np.ndarray, u: np.ndarray, wind: np.ndarray,
                 wind_mean: np.ndarray, rho: float, params: np.ndarray) -> dict[str, np.ndarray]:
    """The sensor record (fields of :data:`fwctl.io.topics.SENSORS_FIELDS`, (n,) each) of the
    truth, one :meth:`SensorModel.measure` per sample in time order; the logged wind estimate is
    the mean wind."""
    n = len(t_s)
    out = forces_function().map(n)(x=x.T, u=u.T, wind=wind.T, params=params)
    sf = np.asarray(out["specific_force_body"]).T
    airspeed = np.asarray(out["airspeed"]).ravel()
    R_all = rotation_from_state(x)
    rows = {f: np.empty(n) for f in topics.SENSORS_FIELDS}
    for k in range(n):
        m = sensors.measure({
            "q_wxyz": R_to_quat(R_all[k]), "omega_body": x[k, STATE.slice("omega")],
            "specific_force_body": sf[k], "p_ned": x[k, STATE.slice("p")], "v_ned": x[k, STATE.slice("v")],
            "airspeed": airspeed[k], "wind_est_ned": wind_mean, "rho": rho, "inputs": u[k]})
        for f, v in m.items():
            rows[f][k] = v
    return rows


def transient_excitation(aircraft: Aircraft, duration_s: float, *, amplitude_scale: float = 1.0,
                         start_s: float = 3.0, spacing_s: float = 8.0, seed: int = 0) -> Excitation:
    """A PX4-style identification sequence of transient manoeuvres, no multisine: 3-2-1-1 then
    doublets on elevator (unit 0.4 s), aileron (0.5 s) and rudder (0.6 s, if present) in turn,
    one every ``spacing_s`` seconds (± 25 %, drawn from ``seed``, as a pilot flies them) from
    ``start_s``. Amplitudes as :func:`default_excitation
    <fwctl.sim.excitation.default_excitation>`'s (scaled by the aircraft's control power)."""
    a = aircraft.aero
    de = min(max(math.radians(4.0) * abs(a.C_m_alpha) / max(abs(a.C_m_delta_e), 1e-6), math.radians(2.0)),
             math.radians(6.0))
    da = min(math.radians(3.5) * abs(a.C_l_p) / max(abs(a.C_l_delta_a), 1e-6), math.radians(8.0))
    seq = [("delta_e", de, 0.4), ("delta_a", da, 0.5)]
    if aircraft.has_rudder and a.C_n_delta_r != 0:
        seq.append(("delta_r", min(math.radians(5.0) * abs(a.C_n_beta) / abs(a.C_n_delta_r), math.radians(10.0)),
                    0.6))
    parts: list[Excitation] = []
    t, k = start_s, 0
    rng = np.random.default_rng(seed)
    while t + 1.25 * spacing_s <= duration_s:
        c, amp, unit = seq[k % len(seq)]
        amp *= amplitude_scale
        parts.append(Maneuver3211(c, amp, t, unit) if (k // len(seq)) % 2 == 0 else Doublet(c, amp, t, 1.5 * unit))
        t += spacing_s * rng.uniform(0.75, 1.25)
        k += 1
    out = parts[0]
    for p in parts[1:]:
        out = out + p
    return out


def fly_campaign(aircraft: Aircraft, *, duration_s: float = 300.0, airspeeds=None, n_airspeeds: int = 3,
                 amplitude_scale: float = 2.5, seed: int = 0, **fly_options) -> list[SyntheticFlight]:
    """An identification campaign: the same excitation (:func:`default_excitation`) flown at
    several trim airspeeds (default :func:`campaign_airspeeds`), one flight of ``duration_s``
    each, seeded by the children of ``numpy.random.SeedSequence(seed)`` (one per flight, so that
    no two flights share a random stream) — what a real campaign does to gather 15–25 min of
    manoeuvres over the envelope instead of one very long flight at a single trim. Identified
    together (``identify([...])``) every period of every flight is one window of the periodic
    estimator. The deflections are scaled by min(1, (V_cruise / V)²) so that the load-factor
    excursions above cruise stay those of the cruise flight."""
    speeds = tuple(airspeeds) if airspeeds is not None else campaign_airspeeds(aircraft, n_airspeeds)
    vc = aircraft.envelope.cruise_airspeed_m_s or speeds[len(speeds) // 2]
    out = []
    for v, flight_seed in zip(speeds, np.random.SeedSequence(seed).spawn(len(speeds))):
        scale = amplitude_scale * min(1.0, (vc / v) ** 2)
        out.append(fly(aircraft, duration_s=duration_s, airspeed_m_s=v, seed=flight_seed,
                       excitation=default_excitation(aircraft, duration_s, amplitude_scale=scale), **fly_options))
    return out


def fly(aircraft: Aircraft, *, duration_s: float = 180.0, airspeed_m_s: float | None = None,
        excitation: Excitation | None = None, wind_ned=(3.0, -2.0, 0.0), turbulence: str | None = "light",
        sensors: SensorModel | None = None, rate_hz: float = 100.0, substeps: int = 10,
        seed: int | np.random.SeedSequence = 0, bank_deg: float = 15.0, bank_period_s: float = 60.0,
        rho_kg_m3: float | None = None) -> SyntheticFlight:
    """Fly ``aircraft`` for ``duration_s`` seconds (module docstring); reproducible by ``seed``.

    ``airspeed_m_s``: trim airspeed (default cruise); ``wind_ned``: mean wind (NED m/s);
    ``rate_hz``: control and record rate; ``substeps``: plant RK4 steps per control period;
    ``sensors``: default the ``"sensors"`` stream of ``seed`` at ``rate_hz``; ``rho_kg_m3``: the
    logged air density (default the aircraft's)."""
    env = aircraft.envelope
    va_trim = airspeed_m_s or env.cruise_airspeed_m_s or 0.5 * (env.airspeed_min_m_s + env.airspeed_max_m_s)
    tr = trim(aircraft, va_trim).require_feasible()
    scn = Scenario(duration_s=duration_s, control_period_s=1.0 / rate_hz, plant_dt_s=1.0 / (rate_hz * substeps),
                   wind_ned=tuple(float(w) for w in wind_ned), turbulence=turbulence, sensor_noise=False, seed=seed)
    sens = sensors if sensors is not None else SensorModel(seed=random_stream(seed, "sensors"), sample_rate_hz=rate_hz)
    exc = excitation if excitation is not None else default_excitation(aircraft, duration_s)
    n = int(round(duration_s * rate_hz))
    wind_mean = np.asarray(wind_ned, dtype=float)
    record = _FlightRecord(n)
    loop = ClosedLoop(scn, aircraft, AttitudeHoldStabilizer(aircraft, tr, bank_deg=bank_deg, bank_period_s=bank_period_s),
                      nominal_airspeed_m_s=va_trim, excitation=exc.on_grid(scn.control_period_s, n), recorder=record)
    # trim attitude and air-relative velocity, flown in the mean wind
    x0 = tr.x.copy()
    x0[STATE.slice("v")] += wind_mean
    loop.start(x0, tr.u)
    record.plant = loop.plant
    stats = loop.fly()
    t_s = np.arange(n) / rate_hz
    u = record.inputs()
    rho = aircraft.environment.rho_kg_m3 if rho_kg_m3 is None else rho_kg_m3
    rows = _sensor_rows(sens, t_s, record.x, u, record.wind, wind_mean, rho, aircraft.param_vector())
    return SyntheticFlight(aircraft=aircraft, t_s=t_s, x=record.x, u=u, wind_true=record.wind, wind_mean=wind_mean,
                           sensors=rows, rate_hz=rate_hz,
                           info={"trim_airspeed_m_s": va_trim, "turbulence": turbulence or "none",
                                 "seed": seed if isinstance(seed, int) else repr(seed), "duration_s": duration_s,
                                 "steps": stats.steps, "log": record.notes})
