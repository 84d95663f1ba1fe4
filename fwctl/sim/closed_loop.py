"""The closed loop of ``fwctl sim`` and of identification flights, read as a block diagram.

Per control period (default 10 ms), :meth:`ClosedLoop.fly`::

    w = plant.wind_seen(wind(t, x))       the true wind (the field's, or the plant's last sample)
    x̂ = estimator(x)                      state estimate (truth or noisy)
    ŵ = wind_estimator(w)                 wind estimate (truth, lagged, noisy, horizontal-only)
    cmd = controller.step(t, x̂, ŵ)        the controller block (fwctl.sim.controller)
    u = clip(cmd.u + excitation(t))       optional identification manoeuvres on the command
    recorder.record(...)                   the flight record (state, inputs, wind, sensors)
    plant.step(actuators, u, T, wind)      the plant block: built-in (1 kHz, fwctl's actuator
                                           dynamics) or JSBSim (its own step and FCS)

The controller is the NMPC with its reference sampling (:func:`run`, what ``fwctl sim`` flies;
:class:`fwctl.sim.tracking.TrackingController`) or the attitude-hold autopilot of the synthetic
identification flights (:class:`fwctl.sim.stabilizer.AttitudeHoldStabilizer`, flown by
``sysid.synthetic``): one plant, one actuator model, one wind and sensor model for both. The plant is a
:class:`fwctl.sim.plant.PlantBlock`: the built-in plant (the default) or one given to the loop,
e.g. :class:`fwctl.sim.jsbsim_plant.JSBSimPlant`.
The random streams of a flight (turbulence, wind estimate, state estimate, sensors) derive from
the scenario's seed (:func:`fwctl.sim.environment.random_stream`). A solver failure never stops
the flight: the NMPC falls back to its shifted previous solution; fallbacks are counted, logged
and recorded. Ctrl-C ends the loop; the caller closes the MCAP so that what ran is kept.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from fwctl.aircraft import Aircraft
from fwctl.control.config import NMPCConfig
from fwctl.control.nmpc import NMPC, STATUS_CONVERGED
from fwctl.control.sampling import ReferenceSampler
from fwctl.errors import ConfigError, InfeasibleError
from fwctl.model.layout import STATE, make_state, rotation_from_state
from fwctl.plan.sampling import check_progress_wind
from fwctl.sim.actuators import ActuatorModel
from fwctl.sim.controller import Command, Controller
from fwctl.sim.defaults import ACTUATIONS, DEFAULT_ACTUATION, DEFAULT_START, DEFAULT_WIND_ESTIMATE, STARTS
from fwctl.sim.environment import (CompositeWind, ConstantWind, DrydenTurbulence, OneMinusCosineGust, WindEstimator,
                                   WindModel, fill_wind, random_stream)
from fwctl.sim.plant import Measurements, Plant, PlantBlock
from fwctl.sim.sensors import SensorModel, StateEstimate
from fwctl.sim.tracking import RateController, ScheduledTracking, TrackingController


@dataclass(frozen=True)
class Gust:
    start_s: float
    duration_s: float
    amplitude_ned: tuple[float, float, float]


MIN_CONTROL_PERIODS = 10
"""The shortest flight a scenario may ask for, in control periods (0.1 s at 100 Hz): checked before
anything is flown or written, so a too-short run never replaces an existing flight file."""

MAX_PLANT_STEPS_PER_PERIOD = 1000
"""The most plant steps in one control period (a plant step of 1e-5 s at 100 Hz): the built-in
plant builds one function of every step of a period, so a step of 1e-12 s ran out of memory."""

MAX_DURATION_S = 6 * 3600.0
"""The longest flight a scenario may ask for (s): six hours, 2.16 million control periods at 100 Hz
(a flight record of a few GB, read whole by the metrics at the end). Longer is refused before
anything is flown, instead of flying until the process is killed."""

MAX_INITIAL_OFFSET_M = 1000.0
"""The largest initial position offset from the reference (m, norm): a start disturbance, which
the NMPC's horizon can close. Farther away the reference and the aircraft have nothing in common
(the solver overflows from a few km) and the scenario is refused."""


@dataclass(frozen=True)
class Scenario:
    """Everything about a simulated flight except the plan and the controller weights."""

    duration_s: float
    control_period_s: float = 0.01
    plant_dt_s: float = 0.001
    wind_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence: str | None = None  # None, "light", "moderate"
    gusts: tuple[Gust, ...] = ()
    wind_estimate: str = DEFAULT_WIND_ESTIMATE  # WindEstimator.parse spec
    state_estimate: str = "truth"  # "truth" | "noisy"
    sensor_noise: bool = True
    sampling: str = "wind-aware"
    progress: str = "integrate"
    actuation: str = DEFAULT_ACTUATION  # one of ACTUATIONS
    rate_loop_hz: float = 50.0
    rate_setpoint_lead_s: float = 0.1  # body-rate setpoint = the optimal trajectory's ω this far ahead
    initial_offset_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    start: str = DEFAULT_START  # one of STARTS (fwctl.sim.defaults)
    seed: int | np.random.SeedSequence = 0  # root of the flight's random streams (random_stream)
    horizon_every: int = 10  # record the NMPC prediction every n steps
    pose_every: int = 5

    def __post_init__(self):
        if not (self.duration_s > 0 and math.isfinite(self.duration_s)):
            raise ConfigError(f"duration must be positive, got {self.duration_s}")
        if not (self.control_period_s > 0 and 0 < self.plant_dt_s <= self.control_period_s):  # also NaN
            raise ConfigError(f"need 0 < plant step <= control period, got a plant step of {self.plant_dt_s:g} s "
                              f"and a control period of {self.control_period_s:g} s")
        if self.control_period_s / self.plant_dt_s > MAX_PLANT_STEPS_PER_PERIOD:
            raise ConfigError(f"a plant step of {self.plant_dt_s:g} s is more than {MAX_PLANT_STEPS_PER_PERIOD} steps "
                              f"per control period ({self.control_period_s:g} s)")
        if self.duration_s > MAX_DURATION_S:
            raise ConfigError(f"duration {self.duration_s:g} s is longer than the {MAX_DURATION_S:g} s (6 h) a flight "
                              "may last: split it into shorter flights")
        if self.duration_s < MIN_CONTROL_PERIODS * self.control_period_s - 1e-9:
            raise ConfigError(f"duration {self.duration_s:g} s is shorter than {MIN_CONTROL_PERIODS} control periods "
                              f"({MIN_CONTROL_PERIODS * self.control_period_s:g} s): too short a flight to record "
                              "and score")
        offset = np.asarray(self.initial_offset_ned, dtype=float)
        if offset.shape != (3,) or not np.all(np.isfinite(offset)):
            raise ConfigError(f"initial offset must be three finite numbers N E D (m), got "
                              f"{tuple(self.initial_offset_ned)}")
        if np.linalg.norm(offset) > MAX_INITIAL_OFFSET_M:
            raise ConfigError(f"initial offset {np.linalg.norm(offset):.4g} m from the reference is more than "
                              f"{MAX_INITIAL_OFFSET_M:g} m: a start that far away is another mission, not a "
                              "disturbance the NMPC can close")
        if self.actuation not in ACTUATIONS:
            raise ConfigError(f"actuation must be 'surfaces' or 'rates', got {self.actuation!r}")
        if self.start not in STARTS:
            raise ConfigError(f"start must be one of {', '.join(STARTS)}, got {self.start!r}")
        if self.turbulence not in (None, "light", "moderate"):
            raise ConfigError(f"turbulence must be light or moderate, got {self.turbulence!r}")
        if self.state_estimate not in ("truth", "noisy"):
            raise ConfigError(f"state estimate must be truth or noisy, got {self.state_estimate!r}")

    def as_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["gusts"] = [g.__dict__ for g in self.gusts]
        return d


@dataclass
class SimStats:
    """Counts of a flight: control steps, and the NMPC's fallbacks, unconverged solves, solve
    times (s) and SQP iterations (empty for a controller without a solver)."""

    steps: int = 0
    fallbacks: int = 0
    not_converged: int = 0
    interrupted: bool = False
    solve_times_s: list = field(default_factory=list)
    sqp_iterations: list = field(default_factory=list)

    def add(self, command: Command) -> None:
        """Count one control step that applied ``command``."""
        self.steps += 1
        res = command.result
        if res is not None:
            self.fallbacks += int(res.fallback)
            self.not_converged += int(res.status != STATUS_CONVERGED)
            self.solve_times_s.append(res.solve_time_s)
            self.sqp_iterations.append(res.sqp_iterations)


class Recorder(Protocol):
    """What the closed loop hands the flight record every control step (before the plant step):
    the true state ``x`` and its estimate, the input applied over the previous period and the
    new command, the true wind and its estimate (NED m/s), the controller's reference and solver
    outcome (None without), the plant's measurements and the sensor model (None: no sensors)."""

    def record(self, *, t: float, x: np.ndarray, x_hat: np.ndarray, u_applied: np.ndarray, u_cmd: np.ndarray,
               omega_sp: np.ndarray, wind: np.ndarray, wind_est: np.ndarray, sampled, result,
               meas: Measurements, sensors: SensorModel | None) -> None: ...

    def log(self, t: float, text: str) -> None: ...


def build_wind(scn: Scenario, airspeed: float) -> CompositeWind:
    """The scenario's wind: constant + Dryden (its ``"turbulence"`` stream) + 1-cos gusts;
    ``airspeed`` (m/s) is the turbulence's airspeed until the loop gives it one."""
    models = [ConstantWind(scn.wind_ned)]
    if scn.turbulence:
        models.append(DrydenTurbulence(intensity=scn.turbulence, seed=random_stream(scn.seed, "turbulence"),
                                       airspeed_m_s=airspeed))
    for g in scn.gusts:
        models.append(OneMinusCosineGust(g.start_s, g.duration_s, g.amplitude_ned))
    return CompositeWind(models)


def scenario_sensors(scn: Scenario) -> SensorModel | None:
    """The scenario's sensor model (its ``"sensors"`` stream), or None without sensor noise."""
    return SensorModel(seed=random_stream(scn.seed, "sensors")) if scn.sensor_noise else None


class ClosedLoop:
    """The block diagram of the module docstring for one flight of ``scenario``.

    ``aircraft`` sets the actuators (limits, lags, rate limits) and, unless ``plant_aircraft``
    or ``plant`` is given, the plant: ``plant_aircraft`` is a different aircraft for the built-in
    plant, ``plant`` another plant block (placed by :meth:`start`, which then starts the
    actuators at the input the plant returns, e.g. its trim). ``nominal_airspeed_m_s`` (m/s) is
    the airspeed with which the wind is sampled at the start of each period.
    ``excitation(t) -> (4,)`` adds manoeuvres to the commands; ``sensors`` defaults to the scenario's (:func:`scenario_sensors`). The wind and
    the estimators are built from the scenario at construction; :meth:`start` places the
    aircraft, :meth:`fly` flies it.
    """

    def __init__(self, scenario: Scenario, aircraft: Aircraft, controller: Controller, *,
                 nominal_airspeed_m_s: float, plant_aircraft: Aircraft | None = None,
                 excitation: Callable[[float], np.ndarray] | None = None, recorder: Recorder | None = None,
                 sensors: SensorModel | None = None, plant: PlantBlock | None = None):
        if plant is not None and plant_aircraft is not None:
            raise ConfigError("give the closed loop a plant aircraft (built-in plant) or a plant block, not both")
        scn = scenario
        self.scenario = scn
        self.aircraft = aircraft
        self.plant_aircraft = plant_aircraft or aircraft
        self.controller = controller
        self.nominal_airspeed_m_s = nominal_airspeed_m_s
        self.excitation = excitation
        self.recorder = recorder
        for g in scn.gusts:  # like the steady wind: a gust at the airspeed leaves the model
            peak = float(np.linalg.norm(np.asarray(scn.wind_ned, dtype=float) + np.asarray(g.amplitude_ned, dtype=float)))
            if not peak < nominal_airspeed_m_s:
                raise InfeasibleError(f"the gust at {g.start_s:g} s (amplitude {tuple(float(a) for a in g.amplitude_ned)} "
                                      f"m/s NED on the wind {tuple(float(w) for w in scn.wind_ned)}) peaks at "
                                      f"{peak:.4g} m/s, not below the airspeed {nominal_airspeed_m_s:g} m/s")
        self.wind: WindModel = build_wind(scn, nominal_airspeed_m_s)
        self.wind_estimator = WindEstimator.parse(scn.wind_estimate, seed=random_stream(scn.seed, "wind_estimate"))
        self.state_estimator = StateEstimate(scn.state_estimate, seed=random_stream(scn.seed, "state_estimate"))
        self.sensors = sensors if sensors is not None else scenario_sensors(scn)
        self.actuators = ActuatorModel.for_aircraft(aircraft)
        self._given_plant = plant
        self.plant: PlantBlock | None = None
        self._period: dict = {}  # time, position, airspeed and attitude at the start of the control period
        self._period_wind = _PeriodWind(self._wind_in_period, self._fill_period_wind)

    def start(self, x0: np.ndarray, u0: np.ndarray) -> None:
        """The plant at state ``x0`` (named state layout) with the actuators at ``u0`` (clamped);
        a given plant block is placed there and the actuators start at the input it returns."""
        scn = self.scenario
        if self._given_plant is None:
            n_sub = scn.control_period_s / scn.plant_dt_s
            if abs(n_sub - round(n_sub)) > 1e-9 * n_sub:
                raise ConfigError(f"the built-in plant needs a control period ({scn.control_period_s:g} s) that is a "
                                  f"whole number of plant steps ({scn.plant_dt_s:g} s)")
            self.plant = Plant(self.plant_aircraft, x0, dt_s=scn.plant_dt_s, period_s=scn.control_period_s)
        else:
            self.plant = self._given_plant
            R0 = rotation_from_state(x0)
            w0 = self.wind.wind_ned(0.0, STATE.get(x0, "p"), self.nominal_airspeed_m_s, R0)
            u0 = self.plant.place(x0, u0, w0)
        self.actuators.reset(np.clip(u0, self.aircraft.input_lower, self.aircraft.input_upper))

    def fly(self, progress: Callable[[int, int], None] | None = None) -> SimStats:
        """Fly the scenario's duration from :meth:`start`; ``progress(step, n_steps)`` after every
        step. KeyboardInterrupt stops the loop and returns the statistics so far with
        ``interrupted = True``."""
        if self.plant is None:
            raise ConfigError("closed loop not started: call start(x0, u0) first")
        scn = self.scenario
        plant, actuators, recorder = self.plant, self.actuators, self.recorder
        lo, hi = self.aircraft.input_lower, self.aircraft.input_upper
        Tc = scn.control_period_s
        n_steps = int(round(scn.duration_s / Tc))
        stats = SimStats()
        u_applied = actuators.applied.copy()
        try:
            for k in range(n_steps):
                t = k * Tc
                x = plant.x
                w_true = plant.wind_seen(self._wind_at_period_start(t, x))
                w_est = self.wind_estimator.estimate(t, w_true, Tc)
                x_hat = self._estimate(x)
                cmd = self.controller.step(t, x_hat, w_est)
                u_cmd = cmd.u
                if self.excitation is not None:
                    u_cmd = np.clip(u_cmd + self.excitation(t), lo, hi)
                if recorder is not None:
                    recorder.record(t=t, x=x, x_hat=x_hat, u_applied=u_applied, u_cmd=u_cmd, omega_sp=cmd.omega_sp,
                                    wind=w_true, wind_est=w_est, sampled=cmd.sampled, result=cmd.result,
                                    meas=plant.measure(u_applied, w_true), sensors=self.sensors)
                u_applied = plant.step(actuators, u_cmd, Tc, self._period_wind)
                stats.add(cmd)
                if cmd.note is not None and recorder is not None:
                    recorder.log(t, cmd.note)
                if progress is not None:
                    progress(k + 1, n_steps)
        except KeyboardInterrupt:
            stats.interrupted = True
        return stats

    def _wind_at_period_start(self, t: float, x: np.ndarray) -> np.ndarray:
        """The true wind at the period's start (sampled with the nominal airspeed); remembers the
        period's time, position, attitude and air-relative speed for the plant's sub-steps."""
        R = rotation_from_state(x)
        p = STATE.get(x, "p")
        w = self.wind.wind_ned(t, p, self.nominal_airspeed_m_s, R)
        self._period.update(t=t, p=p, R=R, va=float(np.linalg.norm(STATE.get(x, "v") - w)))
        return w

    def _wind_in_period(self, dt_offset: float) -> np.ndarray:
        """The wind ``dt_offset`` s into the period, then the wind models advance one plant step:
        the plant samples the wind with the state at the start of the period (see Plant.step)."""
        period = self._period
        w = self.wind.wind_ned(period["t"] + dt_offset, period["p"], period["va"], period["R"])
        self.wind.step(self.plant.dt_s)
        return w

    def _fill_period_wind(self, dt_s: float, out: np.ndarray) -> np.ndarray:
        """The wind of every plant step of the period at once (``out``: 3 × steps): what
        ``_wind_in_period`` at 0, dt, 2·dt, … gives."""
        period = self._period
        return fill_wind(self.wind, period["t"], period["p"], period["va"], period["R"], dt_s, out)

    def _estimate(self, x: np.ndarray) -> np.ndarray:
        est = self.state_estimator
        if est.kind == "truth":
            return x
        p, v, R, om = est.estimate(STATE.get(x, "p"), STATE.get(x, "v"), rotation_from_state(x), STATE.get(x, "omega"))
        return make_state(p, v, R, om)


@dataclass(frozen=True)
class _PeriodWind:
    """The wind of one control period as the plant block takes it: called with a sub-step's
    offset (s into the period) it gives that sub-step's wind; ``fill(dt, out)`` gives every
    sub-step's at once."""

    at: Callable[[float], np.ndarray]
    fill: Callable[[float, np.ndarray], np.ndarray]

    def __call__(self, dt_offset: float) -> np.ndarray:
        return self.at(dt_offset)


def start_on_plan(plan, scn: Scenario, s_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The ``trim-on-plan`` start (:data:`STARTS`): (state, inputs) of the plan's wind-triangle
    reference at arc length ``s_m`` in the scenario's constant wind (not its estimate, turbulence
    or gusts), plus the initial offset. The same for every sampling strategy and controller."""
    ref = plan.reference_at(np.array([float(s_m)]), np.asarray(scn.wind_ned, dtype=float), sampling="wind-triangle")
    x0 = ref["x"][0].copy()
    x0[STATE.slice("p")] += np.asarray(scn.initial_offset_ned)
    return x0, ref["u"][0].copy()


def initial_state(plan, sampler: ReferenceSampler, scn: Scenario, wind_est) -> np.ndarray:
    """The initial state of an NMPC flight (:attr:`Scenario.start`, :data:`STARTS`)."""
    if scn.start == "trim-on-plan":
        return start_on_plan(plan, scn, sampler.s)[0]
    ref = plan.reference_at(np.array([sampler.s]), np.asarray(wind_est),
                            sampling=sampler.strategy if sampler.strategy != "time" else "wind-triangle")
    x0 = ref["x"][0].copy()
    x0[STATE.slice("p")] += np.asarray(scn.initial_offset_ned)
    return x0


def tracking_controller(plan, scn: Scenario, mpc: NMPC, cfg: NMPCConfig, *, s0_m: float = 0.0) -> TrackingController:
    """The NMPC of ``mpc`` with the scenario's reference sampling (from arc length ``s0_m``, m)
    and (actuation "rates") rate loop."""
    sampler = ReferenceSampler(plan, scn.sampling, horizon_steps=mpc.N, dt_s=mpc.dt, progress=scn.progress,
                               u_ref=cfg.u_ref, s0_m=s0_m)
    rate_loop = None
    if scn.actuation == "rates":
        from fwctl.model.trim import trim

        rate_loop = RateController(plan.aircraft, scn.rate_loop_hz, trim(plan.aircraft, plan.airspeed_m_s).u)
    return TrackingController(mpc, sampler, control_period_s=scn.control_period_s, rate_loop=rate_loop,
                              rate_setpoint_lead_s=scn.rate_setpoint_lead_s)


def with_airspeed(plan, airspeed_m_s: float):
    """The plan's geometry, aircraft and nominal wind at another planned airspeed (m/s)."""
    if abs(airspeed_m_s - plan.airspeed_m_s) < 1e-9:
        return plan
    return type(plan)(plan.path, plan.aircraft, airspeed_m_s, wind_ned_m_s=plan.wind_ned_m_s,
                      source={**plan.source, "airspeed_override_m_s": float(airspeed_m_s)},
                      spacing_m=plan.spacing_m, jit=plan.jit)


def scheduled_controller(plan, scn: Scenario, mpc: NMPC, cfg: NMPCConfig, schedule) -> ScheduledTracking:
    """The NMPC flying ``plan``'s path at the trim airspeeds of ``schedule`` = [(start_s,
    airspeed_m_s)] (:class:`fwctl.sim.tracking.ScheduledTracking`)."""
    def maker(v):
        p = with_airspeed(plan, v)
        return lambda s0: tracking_controller(p, scn, mpc, cfg, s0_m=s0)

    return ScheduledTracking([(float(t0), maker(float(v))) for t0, v in schedule])


def run(plan, scenario: Scenario, *, nmpc_config: NMPCConfig | None = None, plant_aircraft: Aircraft | None = None,
        controller: NMPC | None = None, recorder=None, progress=None, excitation=None,
        plant: PlantBlock | None = None, airspeed_schedule=()) -> SimStats:
    """Fly ``plan`` under ``scenario`` with the NMPC; rows go to ``recorder`` (a :class:`Recorder`, e.g.
    :class:`fwctl.io.flight_artifact.FlightRecorder`).

    ``plant_aircraft`` defaults to the plan's aircraft (a perturbed copy tests robustness);
    ``plant`` replaces the built-in plant by another plant block (e.g. JSBSim);
    ``controller`` is a prebuilt NMPC (default: one from ``nmpc_config``); ``excitation(t) -> (4,)``
    adds manoeuvres to the commanded inputs (system identification); ``progress(step, n_steps)``
    is called every step; ``airspeed_schedule`` = [(start_s, airspeed_m_s)] flies the plan's path at
    those planned airspeeds in turn (:func:`scheduled_controller`; the first segment's airspeed
    is the one the flight starts at). KeyboardInterrupt stops the loop and returns the statistics
    so far with ``interrupted = True``.
    """
    scn = scenario
    ac = plan.aircraft
    cfg = nmpc_config or NMPCConfig()
    mpc = controller or NMPC(ac, cfg, control_period_s=scn.control_period_s)
    if airspeed_schedule:
        tracking = scheduled_controller(plan, scn, mpc, cfg, airspeed_schedule)
        plan = tracking.sampler.plan
    else:
        tracking = tracking_controller(plan, scn, mpc, cfg)
    loop = ClosedLoop(scn, ac, tracking, nominal_airspeed_m_s=plan.airspeed_m_s, plant_aircraft=plant_aircraft,
                      excitation=excitation, recorder=recorder, plant=plant)
    w0 = loop.wind.wind_ned(0.0, np.zeros(3), plan.airspeed_m_s)
    tracking.sampler.check_wind(w0)
    for _, v in airspeed_schedule:
        check_progress_wind(float(np.linalg.norm(w0)), float(v), airspeed_label="scheduled airspeed")
    if scn.start == "trim-on-plan":  # one inversion gives both the state and the inputs
        x0, u0 = start_on_plan(plan, scn, tracking.sampler.s)
    else:
        x0 = initial_state(plan, tracking.sampler, scn, loop.wind_estimator.estimate(0.0, w0, 0.0))
        u0 = plan.reference_at(np.array([tracking.sampler.s]), w0, sampling="wind-triangle")["u"][0]
    loop.start(x0, u0)
    return loop.fly(progress)
