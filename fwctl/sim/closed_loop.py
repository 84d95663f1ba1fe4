"""The closed loop of ``fwctl sim``, read as a block diagram.

Per control period (default 10 ms)::

    x̂ = estimator(x)                      state estimate (truth or noisy)
    ŵ = wind_estimator(w)                 wind estimate (truth, lagged, noisy, horizontal-only)
    ref = sampler.horizon(t, x̂, ŵ)        reference sampling (time / wind-aware / wind-triangle)
    cmd = controller.step(x̂, ref, ŵ)      NMPC solved to convergence
    [rates] u = rate_loop(cmd, x̂)         optional PX4-like inner rate loop
    plant.step(actuators, u, T, wind)      fine-step plant (1 kHz) with actuator dynamics
    recorder.record(...)                   MCAP rows

A solver failure never stops the flight: the NMPC falls back to its shifted previous solution;
fallbacks are counted, logged and recorded. Ctrl-C ends the loop; the caller closes the MCAP so
that what ran is kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fwctl.aircraft import Aircraft
from fwctl.control.config import NMPCConfig
from fwctl.control.nmpc import NMPC, STATUS_CONVERGED
from fwctl.control.sampling import ReferenceSampler
from fwctl.errors import ConfigError
from fwctl.model.layout import INPUT, STATE, rotation_from_state
from fwctl.sim.actuators import ActuatorModel
from fwctl.sim.environment import CompositeWind, ConstantWind, DrydenTurbulence, OneMinusCosineGust, WindEstimator
from fwctl.sim.plant import Plant
from fwctl.sim.sensors import SensorModel, StateEstimate


@dataclass(frozen=True)
class Gust:
    start_s: float
    duration_s: float
    amplitude_ned: tuple[float, float, float]


@dataclass(frozen=True)
class Scenario:
    """Everything about a simulated flight except the plan and the controller weights."""

    duration_s: float
    control_period_s: float = 0.01
    plant_dt_s: float = 0.001
    wind_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence: str | None = None  # None, "light", "moderate"
    gusts: tuple[Gust, ...] = ()
    wind_estimate: str = "truth"  # WindEstimator.parse spec
    state_estimate: str = "truth"  # "truth" | "noisy"
    sensor_noise: bool = True
    sampling: str = "wind-aware"
    progress: str = "integrate"
    actuation: str = "surfaces"  # "surfaces" | "rates"
    rate_loop_hz: float = 50.0
    rate_setpoint_lead_s: float = 0.1  # body-rate setpoint = the optimal trajectory's ω this far ahead
    initial_offset_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    seed: int = 0
    horizon_every: int = 10  # record the NMPC prediction every n steps
    pose_every: int = 5

    def __post_init__(self):
        if not (self.duration_s > 0 and math.isfinite(self.duration_s)):
            raise ConfigError(f"duration must be positive, got {self.duration_s}")
        if self.control_period_s <= 0 or self.plant_dt_s <= 0 or self.plant_dt_s > self.control_period_s:
            raise ConfigError("need 0 < plant step <= control period")
        if self.actuation not in ("surfaces", "rates"):
            raise ConfigError(f"actuation must be 'surfaces' or 'rates', got {self.actuation!r}")
        if self.turbulence not in (None, "light", "moderate"):
            raise ConfigError(f"turbulence must be light or moderate, got {self.turbulence!r}")
        if self.state_estimate not in ("truth", "noisy"):
            raise ConfigError(f"state estimate must be truth or noisy, got {self.state_estimate!r}")

    def as_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["gusts"] = [g.__dict__ for g in self.gusts]
        return d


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


@dataclass
class SimStats:
    steps: int = 0
    fallbacks: int = 0
    not_converged: int = 0
    interrupted: bool = False
    solve_times_s: list = field(default_factory=list)
    sqp_iterations: list = field(default_factory=list)


def build_wind(scn: Scenario, airspeed: float):
    models = [ConstantWind(scn.wind_ned)]
    if scn.turbulence:
        models.append(DrydenTurbulence(intensity=scn.turbulence, seed=scn.seed, airspeed_m_s=airspeed))
    for g in scn.gusts:
        models.append(OneMinusCosineGust(g.start_s, g.duration_s, g.amplitude_ned))
    return CompositeWind(models)


def initial_state(plan, sampler: ReferenceSampler, scn: Scenario, wind_est) -> np.ndarray:
    ref = plan.reference_at(np.array([sampler.s]), np.asarray(wind_est),
                            sampling=sampler.strategy if sampler.strategy != "time" else "wind-triangle")
    x0 = ref["x"][0].copy()
    x0[STATE.slice("p")] += np.asarray(scn.initial_offset_ned)
    return x0


def run(plan, scenario: Scenario, *, nmpc_config: NMPCConfig | None = None, plant_aircraft: Aircraft | None = None,
        controller: NMPC | None = None, recorder=None, progress=None, excitation=None) -> SimStats:
    """Fly ``plan`` under ``scenario``; rows go to ``recorder`` (see :mod:`fwctl.sim.recorder`).

    ``plant_aircraft`` defaults to the plan's aircraft (a perturbed copy tests robustness);
    ``excitation(t) -> (4,)`` adds manoeuvres to the commanded inputs (system identification);
    ``progress(step, n_steps)`` is called every step. KeyboardInterrupt stops the loop and
    returns the statistics so far with ``interrupted = True``.
    """
    scn = scenario
    ac = plan.aircraft
    cfg = nmpc_config or NMPCConfig()
    mpc = controller or NMPC(ac, cfg, control_period_s=scn.control_period_s)
    sampler = ReferenceSampler(plan, scn.sampling, horizon_steps=mpc.N, dt_s=mpc.dt, progress=scn.progress,
                               u_ref=cfg.u_ref)
    wind_model = build_wind(scn, plan.airspeed_m_s)
    wind_est_model = WindEstimator.parse(scn.wind_estimate, seed=scn.seed + 1)
    w0 = wind_model.wind_ned(0.0, np.zeros(3), plan.airspeed_m_s)
    sampler.check_wind(w0)
    x0 = initial_state(plan, sampler, scn, wind_est_model.estimate(0.0, w0, 0.0))
    plant = Plant(plant_aircraft or ac, x0, dt_s=scn.plant_dt_s, period_s=scn.control_period_s)
    act = ac.actuators
    surf_rate = math.radians(act.surface_rate_max_deg_s)
    actuators = ActuatorModel(ac.input_lower, ac.input_upper,
                              rate_limit=[act.throttle_rate_max_per_s, surf_rate, surf_rate, surf_rate],
                              time_constant_s=[act.throttle_time_constant_s] + [act.surface_time_constant_s] * 3)
    ref0 = plan.reference_at(np.array([sampler.s]), w0, sampling="wind-triangle")
    actuators.reset(np.clip(ref0["u"][0], ac.input_lower, ac.input_upper))
    estimator = StateEstimate(scn.state_estimate, seed=scn.seed + 2)
    sensors = SensorModel(seed=scn.seed + 3) if scn.sensor_noise else None
    rate_loop = None
    if scn.actuation == "rates":
        from fwctl.model.trim import trim

        rate_loop = RateController(ac, scn.rate_loop_hz, trim(ac, plan.airspeed_m_s).u)
    n_steps = int(round(scn.duration_s / scn.control_period_s))
    Tc = scn.control_period_s
    stats = SimStats()
    period = {}  # time, position, airspeed and attitude at the start of the control period

    def wind_fn(dt_offset):
        # the plant samples the wind with the state at the start of the period (see Plant.step)
        w = wind_model.wind_ned(period["t"] + dt_offset, period["p"], period["va"], period["R"])
        wind_model.step(plant.dt_s)
        return w

    u_applied = actuators.applied.copy()
    try:
        for k in range(n_steps):
            t = k * Tc
            x = plant.x
            R_true = rotation_from_state(x)
            w_true = wind_model.wind_ned(t, STATE.get(x, "p"), plan.airspeed_m_s, R_true)
            period.update(t=t, p=STATE.get(x, "p"), R=R_true, va=float(np.linalg.norm(STATE.get(x, "v") - w_true)))
            w_est = wind_est_model.estimate(t, w_true, Tc)
            x_hat = _estimate(estimator, x)
            sampled = sampler.horizon(t, x_hat, w_est, advance_s=Tc)
            res = mpc.step(x_hat, sampled.horizon, w_est)
            u_cmd = res.u.copy()
            if rate_loop is not None:
                # the rate the optimal trajectory wants a moment ahead (its first node is the measured
                # rate itself, which would give the inner loop nothing to do)
                frac = min(scn.rate_setpoint_lead_s / mpc.dt, 1.0)
                om = STATE.slice("omega")
                om_sp = (1 - frac) * res.predicted_states[0, om] + frac * res.predicted_states[1, om]
                va_hat = float(np.linalg.norm(STATE.get(x_hat, "v") - w_est))
                u_cmd = rate_loop.command(t, om_sp, STATE.get(x_hat, "omega"), va_hat, res.u[INPUT.index("delta_t")])
            else:
                om_sp = res.predicted_states[1, STATE.slice("omega")]
            if excitation is not None:
                u_cmd = np.clip(u_cmd + excitation(t), ac.input_lower, ac.input_upper)
            if recorder is not None:
                meas = plant.measure(u_applied, w_true)
                recorder.record(t=t, x=x, x_hat=x_hat, u_applied=u_applied, u_cmd=u_cmd, omega_sp=om_sp,
                                wind=w_true, wind_est=w_est, sampled=sampled, result=res, meas=meas,
                                sensors=sensors)
            u_applied = plant.step(actuators, u_cmd, Tc, wind_fn)
            stats.steps += 1
            stats.fallbacks += int(res.fallback)
            stats.not_converged += int(res.status != STATUS_CONVERGED)
            stats.solve_times_s.append(res.solve_time_s)
            stats.sqp_iterations.append(res.sqp_iterations)
            if res.fallback and recorder is not None:
                recorder.log(t, f"NMPC fallback at t = {t:.2f} s ({res.status_name}); shifted previous solution applied")
            if progress is not None:
                progress(k + 1, n_steps)
    except KeyboardInterrupt:
        stats.interrupted = True
    return stats


def _estimate(estimator: StateEstimate, x: np.ndarray) -> np.ndarray:
    if estimator.kind == "truth":
        return x
    p, v, R, om = estimator.estimate(STATE.get(x, "p"), STATE.get(x, "v"), rotation_from_state(x), STATE.get(x, "omega"))
    from fwctl.model.layout import make_state

    return make_state(p, v, R, om)

