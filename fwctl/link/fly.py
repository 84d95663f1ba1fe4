"""``fwctl fly``: the NMPC flies a PX4 vehicle in offboard mode over MAVLink, in real time.

The loop, once per control period T (default 10 ms, the paper's 100 Hz)::

    messages → telemetry              the vehicle's state as PX4 streams it (fwctl.link.telemetry)
    x̂, ŵ = telemetry.state(), .wind() in the plan's frame; stale (> 0.2 s) → hand back
    x̂⁺ = predict(x̂, d)                the state carried over the link's dead time d (below)
    cmd = controller.step(t, x̂, ŵ)    the NMPC with its reference sampling (fwctl.sim.tracking),
                                      solved from x̂⁺ against the reference d ahead
    ω_sp, T_sp = lead rate setpoint, thrust of the optimal solution
    link ← SET_ATTITUDE_TARGET         body rates + thrust, attitude ignored (streaming only)
    recorder ← the period's rows       the topics of a fwctl sim flight + the deadline accounting
    checks                             corridor (--max-deviation), solver fallbacks in a row, mode

Latency compensation (``latency_compensation``, off by default: measured worse than without it
against ``fwctl sitl``, see docs/fly.md): a setpoint acts on the vehicle
one dead time d after the state it was computed from was measured: d = the state's age here +
the link's round trip (MAVLink ``TIMESYNC``, which PX4 answers; requested every
:data:`TIMESYNC_EVERY_S`) + the expected solve time. The NMPC solves from the measured state
carried d forward by the dynamics core (RK4) under the last command, against the reference d
ahead, so the dead time does not eat into its stability margin; the flight record keeps the
measured state and the reference of now.

PX4's offboard rules: setpoints stream (``prestream_s``) before ``MAV_CMD_DO_SET_MODE`` asks for
OFFBOARD, and keep streaming; handing back stops the stream and asks for the mode the vehicle was
in. It never arms or takes off: it takes over an aircraft already flying, and only with
``takeover``; without it, the NMPC runs "shadowing" the vehicle and the flight records what it
would have commanded. A mode change by the vehicle itself (a pilot, a failsafe) ends the flight:
the vehicle is then in charge and nothing more is requested.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from fwctl.control.config import NMPCConfig
from fwctl.control.nmpc import NMPC, STATUS_CONVERGED
from fwctl.control.sampling import ReferenceSampler
from fwctl.errors import ConfigError, LinkError
from fwctl.io.flight_artifact import FlightRun
from fwctl.io.fly_artifact import FlyRecorder
from fwctl.link import protocol as proto
from fwctl.link.defaults import LATENCY_COMPENSATION
from fwctl.link.telemetry import FRAMES, VehicleTelemetry
from fwctl.model.airdata import air_data_from_kinematics
from fwctl.model.layout import INPUT, STATE, orthonormalize, rotation_from_state
from fwctl.sim.closed_loop import SimStats
from fwctl.sim.plant import Measurements
from fwctl.sim.runner import solver_summary
from fwctl.sim.tracking import TrackingController

#: Telemetry fwctl fly asks for, Hz (None: the control rate).
REQUESTED_RATES_HZ = {"ATTITUDE_QUATERNION": None, "LOCAL_POSITION_NED": None, "VFR_HUD": 20.0,
                      "WIND_COV": 10.0, "HIGHRES_IMU": 50.0, "HOME_POSITION": 1.0}

#: How often (s) fwctl fly measures the link's round trip with a TIMESYNC request.
TIMESYNC_EVERY_S = 0.5

#: The longest dead time (s) a state is predicted over (a staler state ends the flight anyway).
MAX_PREDICTION_S = 0.2

#: RK4 sub-steps of the dead-time prediction (≤ 12.5 ms each at 50 ms).
PREDICTION_SUBSTEPS = 4

#: The corridor check (distance to the plan) runs every this many periods.
CORRIDOR_EVERY = 10

#: Why a flight ended (FlyOutcome.ended_by); those after "interrupted" are safety hand-backs.
ENDINGS = ("duration", "interrupted", "stale_state", "deviation", "fallbacks", "vehicle_left_offboard",
           "offboard_refused")


@dataclass(frozen=True)
class FlyConfig:
    """Settings of one flown flight (module docstring); times in s, distances in m."""

    duration_s: float | None = None  # None: until Ctrl-C (or the vehicle ends it)
    control_period_s: float = 0.01
    takeover: bool = False
    max_deviation_m: float = 50.0
    stale_state_s: float = 0.2
    max_fallbacks: int = 5
    prestream_s: float = 0.5
    offboard_timeout_s: float = 3.0
    connect_timeout_s: float = 10.0
    handback_confirm_s: float = 3.0
    frame: str = "home"
    sampling: str = "wind-aware"
    progress: str = "integrate"
    rate_setpoint_lead_s: float = 0.1
    horizon_every: int = 10
    pose_every: int = 5
    busy_wait: bool = True  # spin between periods instead of sleeping (see _wait_until)
    latency_compensation: bool = LATENCY_COMPENSATION  # predict the state over the link's dead time (module docstring)

    def __post_init__(self):
        if self.duration_s is not None and not self.duration_s > 0:
            raise ConfigError(f"duration must be positive, got {self.duration_s}")
        if not self.control_period_s > 0:
            raise ConfigError("the control period must be positive")
        if not self.connect_timeout_s > 0:  # also NaN
            raise ConfigError(f"connect timeout must be positive, got {self.connect_timeout_s:g} s")
        if not self.max_deviation_m > 0 or not self.stale_state_s > 0 or self.max_fallbacks < 1:
            raise ConfigError("max deviation, stale-state time and fallback count must be positive")
        if self.frame not in FRAMES:
            raise ConfigError(f"frame must be one of {', '.join(FRAMES)}, got {self.frame!r}")

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@dataclass
class FlyOutcome:
    """What :func:`fly` did: the MCAP written, the controller's statistics, why it ended
    (:data:`ENDINGS`) with a one-line ``message``, the hand-back (``requested_s``: from the end
    decision to the mode request; ``mode``: the vehicle's mode after it), the vehicle's mode
    history and the real-time summary (:func:`realtime_summary`)."""

    path: object
    stats: SimStats
    ended_by: str
    message: str
    handback: dict
    realtime: dict
    solver: dict
    vehicle: dict = field(default_factory=dict)

    @property
    def safety_stop(self) -> bool:
        return self.ended_by not in ("duration", "interrupted")


def realtime_summary(rows: dict[str, list[float]], period_s: float) -> dict:
    """Periods, missed deadlines (count and %), state-to-setpoint latency and send time median /
    p99 (ms), state age median / max (ms) of the streamed periods (all periods in shadow mode)."""
    n = len(rows["missed_deadline"])
    if n == 0:
        return {"periods": 0}
    missed = int(np.sum(rows["missed_deadline"]))
    out = {"periods": n, "missed_deadlines": missed, "missed_pct": 100.0 * missed / n,
           "period_ms": period_s * 1e3}
    for key, name in (("state_to_setpoint_s", "state_to_setpoint"), ("send_time_s", "send_time"),
                      ("state_age_s", "state_age"), ("solve_time_s", "solve_time")):
        a = np.asarray(rows[key], dtype=float) * 1e3
        a = a[np.isfinite(a)]
        if a.size:
            out[f"{name}_median_ms"] = float(np.median(a))
            out[f"{name}_p99_ms"] = float(np.percentile(a, 99))
            out[f"{name}_max_ms"] = float(a.max())
    return out


def nearest_arc_length(plan, p_ned: np.ndarray) -> float:
    """Arc length (m) of the plan's point nearest to ``p_ned``: a 2 m grid, refined by projection."""
    s, pts = plan.path.sample(2.0)
    s0 = float(s[int(np.argmin(np.linalg.norm(pts - p_ned, axis=1)))])
    return float(plan.path.project(p_ned, s0))


def _wait_until(due: float, spin_s: float) -> None:
    """Sleep until ``spin_s`` before the monotonic time ``due``, then busy-wait to it. Measured on
    a loaded 2-core machine, a loop that sleeps between periods loses its core: the NMPC's solve
    took 9 ms median instead of 1.6 ms when spinning; a real-time loop keeps its core."""
    rest = due - time.monotonic() - spin_s
    if rest > 0:
        time.sleep(rest)
    while time.monotonic() < due:
        pass


class StatePredictor:
    """The measured state carried over a dead time: :meth:`predict` integrates the dynamics core
    (RK4, :data:`PREDICTION_SUBSTEPS` sub-steps) for ``d`` s under a held input and wind, with R
    re-orthonormalised (the named state layout; NED m, m/s; body FRD rad/s)."""

    def __init__(self, aircraft):
        from fwctl.codegen import compiled_direct
        from fwctl.model.dynamics import rk4_function

        self._f = compiled_direct(rk4_function(PREDICTION_SUBSTEPS))[0]  # compiled once, cached
        self._f.set("params", aircraft.param_vector())
        self._x_next = self._f.output("x_next")

    def predict(self, x: np.ndarray, u: np.ndarray, wind_ned: np.ndarray, d_s: float) -> np.ndarray:
        """``x`` after ``d_s`` s (clamped to [0, MAX_PREDICTION_S]) under input ``u`` (the input
        layout) in the wind ``wind_ned`` (NED m/s); ``x`` itself when d_s is 0."""
        d = min(max(float(d_s), 0.0), MAX_PREDICTION_S)
        if d == 0.0:
            return x
        f = self._f
        f.set("x", x)
        f.set("u", u)
        f.set("wind", wind_ned)
        f.set("h", d)
        f.evaluate()
        xn = self._x_next[:, 0].copy()
        return orthonormalize(xn) if np.all(np.isfinite(xn)) else x


class _Clock:
    def __init__(self):
        self.t0 = time.monotonic()

    def now(self) -> float:
        return time.monotonic()

    def boot_ms(self) -> int:
        return int((time.monotonic() - self.t0) * 1e3) & 0xFFFFFFFF


def wait_for_vehicle(link: proto.MavLink, timeout_s: float) -> tuple[int, int]:
    """The (system, component) of the first autopilot heartbeat on ``link``; LinkError after
    ``timeout_s`` without one (naming rejected signatures when there were any)."""
    m = proto.mavlink_module()
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        _heartbeat(link)
        for msg in link.poll():
            if msg.get_type() == "HEARTBEAT" and msg.autopilot != m.MAV_AUTOPILOT_INVALID \
                    and msg.type not in (m.MAV_TYPE_GCS, m.MAV_TYPE_ONBOARD_CONTROLLER):
                return msg.get_srcSystem(), msg.get_srcComponent()
        time.sleep(0.05)
    hint = (f"; {link.rejected} message(s) refused for their signature: is the signing key the vehicle's?"
            if link.rejected else "")
    raise LinkError(f"no vehicle heartbeat on {link.url} within {timeout_s:g} s{hint}")


def _heartbeat(link: proto.MavLink, every_s: float = 1.0) -> None:
    """Our own HEARTBEAT (an onboard controller) once per ``every_s`` on ``link``."""
    now = time.monotonic()
    if now - link.last_heartbeat_s < every_s:
        return
    link.last_heartbeat_s = now
    m = proto.mavlink_module()
    link.send(link.mav.heartbeat_encode(m.MAV_TYPE_ONBOARD_CONTROLLER, m.MAV_AUTOPILOT_INVALID, 0, 0,
                                        m.MAV_STATE_ACTIVE))


class OffboardFlight:
    """One flown flight (module docstring): ``plan`` flown by ``mpc`` over ``link``, recorded
    to ``output``. :meth:`run` connects, flies and hands back; it returns a :class:`FlyOutcome`."""

    def __init__(self, plan, config: FlyConfig, link: proto.MavLink, mpc: NMPC, nmpc_config: NMPCConfig, output, *,
                 labels: dict | None = None, command_line: str | None = None,
                 on_event: Callable[[str], None] | None = None):
        self.plan, self.cfg, self.link, self.mpc, self.nmpc_cfg = plan, config, link, mpc, nmpc_config
        self.output, self.labels, self.command_line = output, dict(labels or {}), command_line
        self.on_event = on_event
        self.m = proto.mavlink_module()
        self.clock = _Clock()
        # built before connecting, like the NMPC (only when asked for: it compiles a function)
        self.predictor = StatePredictor(plan.aircraft) if config.latency_compensation else None

    # --- helpers ----------------------------------------------------------------------------------
    def _event(self, text: str) -> None:
        if self.on_event is not None:
            self.on_event(text)

    def _command(self, command: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.link.send(self.link.mav.command_long_encode(self.sys, self.comp, command, 0, *p))

    def _request_mode(self, mode: tuple[int, int]) -> None:
        self._command(self.m.MAV_CMD_DO_SET_MODE, self.m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode[0], mode[1])

    def _send_setpoint(self, omega_sp: np.ndarray, thrust: float) -> None:
        self.link.send(self.link.mav.set_attitude_target_encode(
            self.clock.boot_ms(), self.sys, self.comp, proto.rate_setpoint_type_mask(), [1.0, 0.0, 0.0, 0.0],
            float(omega_sp[0]), float(omega_sp[1]), float(omega_sp[2]), float(np.clip(thrust, 0.0, 1.0))))

    def _send_timesync(self) -> None:
        """A TIMESYNC request stamped with our clock (ns); the reply gives the round trip."""
        self.link.send(self.link.mav.timesync_encode(0, time.monotonic_ns()))

    def _poll(self) -> None:
        now = self.clock.now()
        for msg in self.link.poll():
            self.tel.update(msg, now)

    def _request_rates(self) -> None:
        for name, hz in REQUESTED_RATES_HZ.items():
            hz = hz or 1.0 / self.cfg.control_period_s
            self._command(self.m.MAV_CMD_SET_MESSAGE_INTERVAL, getattr(self.m, f"MAVLINK_MSG_ID_{name}"), 1e6 / hz)

    def _wait_state(self, timeout_s: float = 5.0) -> None:
        end = self.clock.now() + timeout_s
        next_sync = -math.inf
        while self.clock.now() < end:
            _heartbeat(self.link)
            if self.clock.now() >= next_sync:
                self._send_timesync()
                next_sync = self.clock.now() + 0.1
            self._poll()
            if self.tel.complete and self.tel.mode is not None and self.tel.age_s(self.clock.now()) < 0.5:
                return
            time.sleep(0.01)
        need = "home position, " if self.cfg.frame == "home" else ""
        raise LinkError(f"vehicle {self.sys} streams no complete state ({need}ATTITUDE_QUATERNION and "
                        f"LOCAL_POSITION_NED) within {timeout_s:g} s of asking for it")

    def _controller(self, s0: float) -> TrackingController:
        cfg, mpc = self.cfg, self.mpc
        sampler = ReferenceSampler(self.plan, cfg.sampling, horizon_steps=mpc.N, dt_s=mpc.dt, progress=cfg.progress,
                                   u_ref=self.nmpc_cfg.u_ref, s0_m=s0)
        return TrackingController(mpc, sampler, control_period_s=cfg.control_period_s,
                                  rate_setpoint_lead_s=cfg.rate_setpoint_lead_s)

    def _warm_up(self, tries: int = 10, converged_within: int = 15) -> float:
        """Solve on the vehicle's latest state until a solve converges within ``converged_within``
        SQP iterations (at most ``tries`` solves, each from the plan's point nearest the aircraft),
        so the real-time loop starts from a warm solution; returns that point's arc length (m)."""
        s0 = 0.0
        for _ in range(tries):
            _heartbeat(self.link)
            self._poll()
            x = self.tel.state()
            s0 = nearest_arc_length(self.plan, STATE.get(x, "p"))
            res = self._controller(s0).step(0.0, x, self.tel.wind()).result
            if res.status == STATUS_CONVERGED and res.sqp_iterations <= converged_within:
                break
        self._poll()
        return nearest_arc_length(self.plan, STATE.get(self.tel.state(), "p"))

    def _recorder(self, s0: float) -> FlyRecorder:
        cfg, plan, mpc, ncfg = self.cfg, self.plan, self.mpc, self.nmpc_cfg
        lab = {"aircraft": plan.aircraft.name, "sampling": cfg.sampling, "actuation": "rates", "flown": "mavlink",
               "takeover": cfg.takeover}
        lab.update(self.labels)
        scenario = cfg.as_dict() | {"connect": self.link.url, "signed": self.link.signed, "vehicle_system": self.sys,
                                    "start_s_m": s0}
        run = FlightRun(aircraft=plan.aircraft, labels=lab, scenario=scenario,
                        nmpc={"horizon_steps": mpc.N, "horizon_s": ncfg.horizon_s, "rk4_substeps": mpc.substeps,
                              "mode": ncfg.mode, "u_ref": ncfg.u_ref, "max_solve_time_s": ncfg.max_solve_time_s,
                              "weights": ncfg.weights.__dict__},
                        plan=plan.summary(), command_line=self.command_line)
        return FlyRecorder(self.output, run, plan.sample(), horizon_every=cfg.horizon_every,
                           pose_every=cfg.pose_every)

    # --- the flight -------------------------------------------------------------------------------
    def run(self) -> FlyOutcome:
        cfg = self.cfg
        self.sys, self.comp = wait_for_vehicle(self.link, cfg.connect_timeout_s)
        self.tel = VehicleTelemetry(self.sys, frame=cfg.frame)
        self._request_rates()
        self._wait_state()
        if cfg.takeover and self.tel.autopilot != self.m.MAV_AUTOPILOT_PX4:
            raise LinkError(f"vehicle {self.sys} is not a PX4 autopilot (MAV_AUTOPILOT {self.tel.autopilot}): "
                            "offboard takeover speaks PX4's modes only")
        if cfg.takeover and self.tel.mode == proto.OFFBOARD:
            raise LinkError(f"vehicle {self.sys} is already in OFFBOARD: another offboard controller is flying it")
        s0 = self._warm_up()
        self.controller = self._controller(s0)
        recorder = self._recorder(s0)
        self._event(f"vehicle {self.sys} in {proto.mode_name(self.tel.mode)}; plan joined at s = {s0:.1f} m")
        try:
            outcome = self._fly(recorder)
        except BaseException:
            if recorder.steps == 0:
                recorder.abort()
            else:
                recorder.close_interrupted()
            raise
        recorder.write_summary({**outcome.solver, **{f"realtime_{k}": v for k, v in outcome.realtime.items()},
                                "ended_by": outcome.ended_by, "message": outcome.message,
                                "handback": outcome.handback})
        outcome.path = recorder.close()
        return outcome

    def _fly(self, recorder: FlyRecorder) -> FlyOutcome:
        cfg, tel, clock = self.cfg, self.tel, self.clock
        T = cfg.control_period_s
        stats = SimStats()
        rows = {f: [] for f in ("state_age_s", "solve_time_s", "send_time_s", "state_to_setpoint_s", "missed_deadline")}
        streaming = cfg.takeover
        previous_mode = tel.mode
        seen_offboard = False
        offboard_requested_at = None
        last_request = -math.inf
        fallbacks_in_row = 0
        s_proj = self.controller.sampler.s
        predictor = self.predictor
        u_last = None
        next_sync = 0.0
        ended_by, message = "duration", ""
        decided_at = None
        start = clock.now()
        k = 0
        k_last = -1
        t = 0.0
        try:
            while cfg.duration_s is None or t < cfg.duration_s - 1e-9:
                due = start + k * T
                now = clock.now()
                if due > now:
                    _wait_until(due, T if cfg.busy_wait else 0.0)
                elif now - due >= T:  # a whole period late: skip to the current one, counting the missed
                    skipped = int((now - due) // T)
                    for f in rows:
                        rows[f].extend([math.nan] * skipped if f != "missed_deadline" else [1.0] * skipped)
                    k += skipped
                    due = start + k * T
                t = k * T
                wake = clock.now()
                _heartbeat(self.link)
                self._poll()
                age = tel.age_s(clock.now())
                if age > cfg.stale_state_s:
                    ended_by = "stale_state"
                    message = (f"no vehicle state for {age:.2f} s (> {cfg.stale_state_s:g} s) at t = {t:.2f} s: "
                               "link lost?")
                    break
                mode = tel.mode
                if mode == proto.OFFBOARD:
                    seen_offboard = True
                elif seen_offboard and streaming:
                    ended_by = "vehicle_left_offboard"
                    message = f"vehicle left OFFBOARD for {proto.mode_name(mode)} at t = {t:.2f} s"
                    streaming = False
                    break
                x_hat, w_hat = tel.state(), tel.wind()
                if t >= next_sync:
                    self._send_timesync()
                    next_sync = t + TIMESYNC_EVERY_S
                rtt = tel.round_trip_s
                x_solve, ahead = None, 0.0
                if cfg.latency_compensation and u_last is not None:
                    recent = [v for v in rows["solve_time_s"][-20:] if math.isfinite(v)]
                    ahead = min(age + (rtt if math.isfinite(rtt) else 0.0) + (float(np.median(recent)) if recent
                                                                               else 0.0), MAX_PREDICTION_S)
                    x_solve = predictor.predict(x_hat, u_last, w_hat, ahead)
                # the reference advances by the time to the next period, plus any periods skipped
                self.controller.control_period_s = T * (k - k_last)
                k_last = k
                cmd = self.controller.step(t, x_hat, w_hat, predicted=x_solve, ahead_s=ahead)
                res = cmd.result
                u_last = res.u
                omega_sp = self.controller.lead_rate_setpoint(res)
                thrust = float(res.u[INPUT.index("delta_t")])
                sent = math.nan
                if streaming:
                    self._send_setpoint(omega_sp, thrust)
                    self.link.flush()
                    sent = clock.now()
                send_time = sent - due
                missed = (not math.isfinite(send_time) and streaming) or send_time > T
                self._record(recorder, t, x_hat, w_hat, omega_sp, thrust, cmd)
                recorder.record_realtime(t, {
                    "state_age_s": age, "lateness_s": wake - due, "solve_time_s": res.solve_time_s,
                    "send_time_s": send_time, "state_to_setpoint_s": sent - tel.newest_rx,
                    "missed_deadline": float(missed), "streaming": float(streaming),
                    "offboard": float(mode == proto.OFFBOARD), "round_trip_s": rtt, "prediction_s": ahead})
                for f, v in (("state_age_s", age), ("solve_time_s", res.solve_time_s), ("send_time_s", send_time),
                             ("state_to_setpoint_s", sent - tel.newest_rx), ("missed_deadline", float(missed))):
                    rows[f].append(v)
                stats.add(cmd)
                if cmd.note is not None:
                    recorder.log(t, cmd.note)
                fallbacks_in_row = fallbacks_in_row + 1 if res.fallback else 0
                if fallbacks_in_row >= cfg.max_fallbacks:
                    ended_by, message = "fallbacks", f"{fallbacks_in_row} solver fallbacks in a row at t = {t:.2f} s"
                    break
                deviation = 0.0
                if k % CORRIDOR_EVERY == 0:  # the corridor at 10 Hz: a projection costs ~ a solve
                    p = STATE.get(x_hat, "p")
                    s_proj = float(self.plan.path.project(p, s_proj, iterations=4))
                    deviation = float(np.linalg.norm(p - self.plan.path.position(s_proj)))
                if deviation > cfg.max_deviation_m and streaming:
                    ended_by = "deviation"
                    message = (f"aircraft {deviation:.1f} m from the plan (> --max-deviation "
                               f"{cfg.max_deviation_m:g} m) at t = {t:.2f} s")
                    break
                if streaming and not seen_offboard:
                    if offboard_requested_at is None and t >= cfg.prestream_s:
                        previous_mode = tel.mode
                        offboard_requested_at = t
                    if offboard_requested_at is not None:
                        if t - offboard_requested_at > cfg.offboard_timeout_s:
                            ended_by = "offboard_refused"
                            message = (f"vehicle did not enter OFFBOARD within {cfg.offboard_timeout_s:g} s of "
                                       f"asking (still {proto.mode_name(tel.mode)})")
                            break
                        if t - last_request >= 0.5:
                            self._request_mode(proto.OFFBOARD)
                            last_request = t
                            recorder.log(t, "OFFBOARD requested", "INFO")
                            self._event(f"t = {t:.2f} s: OFFBOARD requested (was {proto.mode_name(previous_mode)})")
                k += 1
        except KeyboardInterrupt:
            ended_by, message = "interrupted", f"interrupted at t = {t:.2f} s"
        decided_at = clock.now()
        handback = self._hand_back(streaming and ended_by != "vehicle_left_offboard", previous_mode, decided_at,
                                   offboard_requested_at is not None or seen_offboard)
        recorder.log(t, f"flight ended ({ended_by}): {message}; {handback['text']}", "INFO" if ended_by == "duration"
                     else "WARNING")
        for rx, text in tel.texts:
            recorder.log(t, f"vehicle: {text}", "INFO")
        if handback["mode"]:
            message = f"{message}; {handback['text']}" if message else handback["text"]
        summary = realtime_summary(rows, T)
        if tel.round_trips:
            summary["round_trip_median_ms"] = 1e3 * tel.round_trip_s
        summary["latency_compensation"] = cfg.latency_compensation
        solver = solver_summary(stats.solve_times_s, stats.sqp_iterations)
        solver.update(fallbacks=stats.fallbacks, not_converged=stats.not_converged,
                      interrupted=ended_by == "interrupted")
        return FlyOutcome(path=None, stats=stats, ended_by=ended_by, message=message, handback=handback,
                          realtime=summary, solver=solver,
                          vehicle={"system": self.sys, "texts": [text for _, text in tel.texts]})

    def _hand_back(self, stop_streaming: bool, previous_mode, decided_at: float, took_over: bool) -> dict:
        """Stop streaming (the loop has already stopped) and, when we took the vehicle over and
        it has not left OFFBOARD by itself, ask for ``previous_mode`` at once; then wait up to
        ``handback_confirm_s`` for a heartbeat out of OFFBOARD, asking again every 0.25 s."""
        cfg, tel = self.cfg, self.tel
        out = {"requested": False, "requested_s": None, "mode": None, "text": ""}
        if not self.cfg.takeover or not took_over:
            out["text"] = "shadow mode: nothing to hand back" if not cfg.takeover else "never took over"
            out["mode"] = proto.mode_name(tel.mode) if tel.mode else None
            return out
        if stop_streaming:
            try:
                self._request_mode(previous_mode)
                self.link.flush()
            except OSError:
                pass
            out["requested"] = True
            out["requested_s"] = self.clock.now() - decided_at
        end = self.clock.now() + cfg.handback_confirm_s
        last = self.clock.now()
        n_texts = len(tel.texts)
        try:
            while self.clock.now() < end:
                _heartbeat(self.link)
                self._poll()
                if tel.mode is not None and tel.mode != proto.OFFBOARD and self.clock.now() - tel.heartbeat_rx < 1.5:
                    break
                if stop_streaming and self.clock.now() - last >= 0.25:
                    self._request_mode(previous_mode)
                    last = self.clock.now()
                time.sleep(0.01)
        except KeyboardInterrupt:
            pass
        out["mode"] = proto.mode_name(tel.mode) if tel.mode else None
        texts = [text for _, text in tel.texts[n_texts:]]
        if tel.mode == proto.OFFBOARD:
            out["text"] = "vehicle still reports OFFBOARD: take it back by hand"
        else:
            out["text"] = f"vehicle now in {out['mode']}" + (f" ({texts[-1]})" if texts else "")
        return out

    def _record(self, recorder: FlyRecorder, t: float, x: np.ndarray, wind_est: np.ndarray, omega_sp: np.ndarray,
                thrust: float, cmd) -> None:
        tel = self.tel
        R = rotation_from_state(x)
        _, alpha, beta = air_data_from_kinematics(STATE.get(x, "v")[None], wind_est[None], R[None])
        meas = Measurements(tel.specific_force.copy(), np.full(3, math.nan), tel.airspeed_m_s, float(alpha[0]),
                            float(beta[0]))
        unknown = np.full(len(INPUT.element_names), math.nan)
        u_applied, u_cmd = unknown.copy(), unknown.copy()
        u_applied[INPUT.index("delta_t")] = tel.throttle
        u_cmd[INPUT.index("delta_t")] = thrust
        recorder.record(t=t, x=x, x_hat=x, u_applied=u_applied, u_cmd=u_cmd, omega_sp=omega_sp,
                        wind=np.full(3, math.nan), wind_est=wind_est, sampled=cmd.sampled, result=cmd.result,
                        meas=meas, sensors=None)
