"""``fwctl sitl``: a MAVLink test vehicle made from fwctl's plant, flying in wall-clock time.

It exists so that ``fwctl fly`` can be tested end to end on one machine. It is **not an
autopilot**: no estimator, no arming, no take-off or landing, no mission; its hold mode and
rate loop are PX4-like, not PX4's. What it does, per control period (default 10 ms)::

    messages  = link.poll()                         commands, mode requests, setpoints
    mode      = offboard rules (below)
    ω_sp, T   = offboard setpoint (OFFBOARD) or the hold controller (AUTO.LOITER)
    u         = rate_loop(ω_sp, ω, V_a, T)          fwctl.sim.tracking.RateController
    x         = plant.step(actuators, u, wind)      fwctl.sim.plant.Plant (1 kHz RK4)
    telemetry = the messages due at their intervals (through latency, jitter and loss)

Offboard semantics follow PX4: every body-rate ``SET_ATTITUDE_TARGET`` counts as the offboard
signal, its rates are used only in OFFBOARD; ``MAV_CMD_DO_SET_MODE`` to OFFBOARD is accepted only
while that signal is fresher than the offboard-loss time (PX4's ``COM_OF_LOSS_T``, default 1 s);
in OFFBOARD, a signal older than that is the offboard-loss failsafe, which switches to Hold
(AUTO.LOITER about the current position: PX4's ``COM_OBL_RC_ACT`` = 5). Heartbeats carry PX4's
custom modes; ``MAV_CMD_SET_MESSAGE_INTERVAL`` sets the telemetry rates; a ``TIMESYNC`` request
(``tc1`` = 0) is answered with the vehicle's clock in ``tc1`` and the request's ``ts1``, as PX4's
timesync does. The vehicle starts
airborne and trimmed at the plan's start, in Hold on an orbit tangent to the plan there.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from fwctl.aircraft import Aircraft
from fwctl.errors import ConfigError
from fwctl.link import protocol as proto
from fwctl.link.hold import HoldController, Orbit, orbit_through
from fwctl.model.geodesy import DEFAULT_HOME
from fwctl.model.layout import INPUT, STATE, rotation_from_state
from fwctl.model.rotation import R_to_euler, R_to_quat
from fwctl.model.trim import trim
from fwctl.sim.actuators import ActuatorModel
from fwctl.sim.environment import ConstantWind
from fwctl.sim.plant import Plant, PlantBlock
from fwctl.sim.tracking import RateController

#: Telemetry the vehicle streams unasked, Hz (MAV_CMD_SET_MESSAGE_INTERVAL changes them).
DEFAULT_RATES_HZ = {"HEARTBEAT": 1.0, "SYS_STATUS": 1.0, "EXTENDED_SYS_STATE": 1.0, "HOME_POSITION": 0.5,
                    "GPS_GLOBAL_ORIGIN": 0.2, "ATTITUDE_QUATERNION": 50.0, "LOCAL_POSITION_NED": 30.0,
                    "VFR_HUD": 10.0, "WIND_COV": 5.0, "HIGHRES_IMU": 50.0}

#: Where the plan's NED origin lies (reported in HOME_POSITION and GPS_GLOBAL_ORIGIN): fwctl's default home.
HOME_LAT_LON_ALT = DEFAULT_HOME


@dataclass(frozen=True)
class SitlConfig:
    """The test vehicle's settings: control period and plant step (s), NED wind (m/s, towards),
    rate-loop rate (Hz, as ``fwctl sim --actuation rates``), offboard-loss time (s, PX4's
    ``COM_OF_LOSS_T``), hold radius (m) when the vehicle falls back to Hold, MAVLink ids, and an
    optional link outage ``blackout`` = (start, duration) s counted from the first entry into
    OFFBOARD (tests of the failsafe)."""

    control_period_s: float = 0.01
    plant_dt_s: float = 0.001
    wind_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rate_loop_hz: float = 50.0
    offboard_loss_s: float = 1.0
    hold_radius_m: float = 80.0
    system_id: int = 1
    component_id: int = 1
    blackout: tuple[float, float] | None = None

    def __post_init__(self):
        if self.control_period_s <= 0 or not 0 < self.plant_dt_s <= self.control_period_s:
            raise ConfigError("need 0 < plant step <= control period")
        if self.offboard_loss_s <= 0:
            raise ConfigError("offboard-loss time must be positive")
        if self.blackout is not None and (self.blackout[0] < 0 or self.blackout[1] <= 0):
            raise ConfigError("blackout wants START,DURATION with START >= 0 and DURATION > 0")


@dataclass
class SitlStats:
    """What the vehicle saw: control steps, overruns (periods that started late by more than a
    period), setpoints accepted (used in OFFBOARD) and received, messages rejected by the link
    (signature), the mode changes as (t, mode name, cause), and failsafes."""

    steps: int = 0
    overruns: int = 0
    setpoints_received: int = 0
    setpoints_accepted: int = 0
    rejected: int = 0
    dropped: int = 0
    failsafes: int = 0
    modes: list = field(default_factory=list)

    def as_dict(self) -> dict:
        return {"steps": self.steps, "overruns": self.overruns, "setpoints_received": self.setpoints_received,
                "setpoints_accepted": self.setpoints_accepted, "rejected_messages": self.rejected,
                "dropped_packets": self.dropped, "failsafes": self.failsafes,
                "modes": [{"t_s": round(t, 3), "mode": m, "cause": c} for t, m, c in self.modes]}


def start_orbit(plan, x0: np.ndarray, default_radius_m: float) -> Orbit:
    """The Hold orbit the vehicle starts on: tangent to the plan's start, turning the way the plan
    turns there with its radius (clamped to 60-1000 m), or clockwise at ``default_radius_m`` on a
    straight start."""
    _, d1, d2 = plan.path.eval_s(np.array([0.0]), 2)
    kappa = float(plan.path.curvature(np.array([0.0]))[0])
    v = STATE.get(x0, "v")
    course = math.atan2(v[1], v[0])
    if kappa > 1e-3:
        clockwise = float(np.cross(d1[0], d2[0])[2]) > 0  # NED: z down, a right turn
        radius = float(np.clip(1.0 / kappa, 60.0, 1000.0))
    else:
        clockwise, radius = True, default_radius_m
    return orbit_through(STATE.get(x0, "p"), course, radius, clockwise)


class SitlVehicle:
    """The vehicle of the module docstring on ``link`` (a :class:`fwctl.link.protocol.MavLink`),
    flying ``aircraft`` from the start of ``plan``. :meth:`run` flies in wall-clock time;
    ``on_event(t, text)`` hears mode changes, failsafes and command results."""

    def __init__(self, plan, aircraft: Aircraft, config: SitlConfig, link: proto.MavLink, *,
                 on_event: Callable[[float, str], None] | None = None, plant: PlantBlock | None = None):
        self.cfg = cfg = config
        self.link = link
        self.mav = link.mav
        self.m = proto.mavlink_module()
        self.aircraft = aircraft
        self.on_event = on_event
        self.wind_model = ConstantWind(cfg.wind_ned)
        wind0 = np.asarray(cfg.wind_ned, dtype=float)
        ref = plan.reference_at(np.array([0.0]), wind0, sampling="wind-triangle")
        x0, u0 = ref["x"][0], ref["u"][0]
        # the plant block: fwctl's plant, or another one (JSBSim) behind the closed loop's plant protocol
        self.plant = plant or Plant(aircraft, x0, dt_s=cfg.plant_dt_s, period_s=cfg.control_period_s)
        u_start = self.plant.place(x0, u0, wind0)
        self.actuators = ActuatorModel.for_aircraft(aircraft)
        self.actuators.reset(np.clip(u_start, aircraft.input_lower, aircraft.input_upper))
        tr = trim(aircraft, plan.airspeed_m_s)
        self.rate_loop = RateController(aircraft, cfg.rate_loop_hz, tr.u)
        self.hold = HoldController(plan.airspeed_m_s, float(tr.euler[1]), float(tr.u[INPUT.index("delta_t")]))
        self.hold.orbit = start_orbit(plan, x0, cfg.hold_radius_m)
        self.mode = proto.HOLD
        self.stats = SitlStats()
        self.u_applied = self.actuators.applied.copy()
        self._rates = {name: hz for name, hz in DEFAULT_RATES_HZ.items()}
        self._next_send = dict.fromkeys(self._rates, 0.0)
        self._t = 0.0
        self._last_signal_t = -math.inf  # last body-rate SET_ATTITUDE_TARGET (the offboard signal)
        self._setpoint = (np.zeros(3), float(tr.u[INPUT.index("delta_t")]))
        self._first_offboard_t: float | None = None
        self._in_blackout = False
        self._ids = {name: getattr(self.m, f"MAVLINK_MSG_ID_{name}") for name in DEFAULT_RATES_HZ}
        self._names_of_id = {v: k for k, v in self._ids.items()}

    # --- events ---------------------------------------------------------------------------------
    def _event(self, text: str) -> None:
        if self.on_event is not None:
            self.on_event(self._t, text)

    def _set_mode(self, mode: tuple[int, int], cause: str) -> None:
        if mode == proto.HOLD and self.mode != proto.HOLD:
            # PX4's fixed-wing Hold circles the position where it began
            x = self.plant.x
            p = STATE.get(x, "p")
            self.hold.orbit = Orbit((float(p[0]), float(p[1])), float(-p[2]), self.cfg.hold_radius_m, True)
        if mode == proto.OFFBOARD and self._first_offboard_t is None:
            self._first_offboard_t = self._t
        self.mode = mode
        self.stats.modes.append((self._t, proto.mode_name(mode), cause))
        self._event(f"mode {proto.mode_name(mode)} ({cause})")
        self._next_send["HEARTBEAT"] = 0.0  # announce the new mode at once, as PX4 does

    # --- incoming ---------------------------------------------------------------------------------
    def _handle(self, msg) -> None:
        kind = msg.get_type()
        if kind == "SET_ATTITUDE_TARGET":
            if msg.target_system not in (0, self.cfg.system_id):
                return
            if proto.is_rate_setpoint(msg.type_mask):
                if self.stats.setpoints_received == 0:
                    self._event(f"offboard setpoints arriving from {msg.get_srcSystem()}/{msg.get_srcComponent()}")
                self.stats.setpoints_received += 1
                self._last_signal_t = self._t
                if self.mode == proto.OFFBOARD:
                    thrust = float(np.clip(msg.thrust, 0.0, 1.0)) if proto.thrust_used(msg.type_mask) \
                        else self._setpoint[1]
                    self._setpoint = (np.array([msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate]),
                                      thrust)
                    self.stats.setpoints_accepted += 1
        elif kind == "COMMAND_LONG":
            if msg.target_system not in (0, self.cfg.system_id):
                return
            self._command(msg)
        elif kind == "TIMESYNC" and msg.tc1 == 0:  # a request: answer with our clock, as PX4 does
            self.link.send(self.mav.timesync_encode(time.monotonic_ns(), msg.ts1))

    def _command(self, msg) -> None:
        m = self.m
        result = m.MAV_RESULT_UNSUPPORTED
        if msg.command == m.MAV_CMD_DO_SET_MODE:
            mode = (int(round(msg.param2)), int(round(msg.param3)))
            if not int(msg.param1) & m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                result = m.MAV_RESULT_DENIED
            elif mode == proto.OFFBOARD:
                if self._t - self._last_signal_t <= self.cfg.offboard_loss_s:
                    result = m.MAV_RESULT_ACCEPTED
                    if self.mode != proto.OFFBOARD:
                        self._set_mode(proto.OFFBOARD, f"requested by {msg.get_srcSystem()}/{msg.get_srcComponent()}")
                else:
                    result = m.MAV_RESULT_TEMPORARILY_REJECTED
                    self._event("offboard refused: no setpoint stream")
            elif mode == proto.HOLD:
                result = m.MAV_RESULT_ACCEPTED
                if self.mode != proto.HOLD:
                    self._set_mode(proto.HOLD, f"requested by {msg.get_srcSystem()}/{msg.get_srcComponent()}")
            else:
                result = m.MAV_RESULT_UNSUPPORTED  # a test vehicle: Hold and Offboard only
        elif msg.command == m.MAV_CMD_SET_MESSAGE_INTERVAL:
            name = self._names_of_id.get(int(round(msg.param1)))
            if name is None:
                result = m.MAV_RESULT_UNSUPPORTED
            else:
                interval_us = msg.param2
                if interval_us == 0:
                    self._rates[name] = DEFAULT_RATES_HZ[name]
                elif interval_us < 0:
                    self._rates[name] = 0.0
                else:
                    self._rates[name] = min(1e6 / interval_us, 1.0 / self.cfg.control_period_s)
                result = m.MAV_RESULT_ACCEPTED
        elif msg.command == m.MAV_CMD_COMPONENT_ARM_DISARM:
            result = m.MAV_RESULT_DENIED  # always armed and flying
        self.link.send(self.mav.command_ack_encode(msg.command, result, 0, 0, msg.get_srcSystem(),
                                                   msg.get_srcComponent()))

    # --- one period -------------------------------------------------------------------------------
    def step(self) -> None:
        """One control period at vehicle time ``self._t``."""
        cfg = self.cfg
        self._blackout()
        for msg in self.link.poll():
            self._handle(msg)
        if self.mode == proto.OFFBOARD and self._t - self._last_signal_t > cfg.offboard_loss_s:
            self.stats.failsafes += 1
            self._set_mode(proto.HOLD, f"failsafe: offboard lost for {cfg.offboard_loss_s:g} s")
        x = self.plant.x
        wind = self.plant.wind_seen(self.wind_model.wind_ned(self._t, STATE.get(x, "p"), 0.0))
        va = float(np.linalg.norm(STATE.get(x, "v") - wind))
        if self.mode == proto.OFFBOARD:
            omega_sp, thrust = self._setpoint
        else:
            omega_sp, thrust = self.hold.setpoint(x, va)
        u = self.rate_loop.command(self._t, omega_sp, STATE.get(x, "omega"), va, thrust)
        self._telemetry(x, wind, va)
        self.u_applied = self.plant.step(self.actuators, u, cfg.control_period_s, lambda _dt: wind)
        self.stats.steps += 1
        self._t += cfg.control_period_s

    def _blackout(self) -> None:
        b = self.cfg.blackout
        if b is None or self._first_offboard_t is None:
            return
        t0 = self._first_offboard_t + b[0]
        inside = t0 <= self._t < t0 + b[1]
        if inside != self._in_blackout:
            self._in_blackout = inside
            self.link.set_outage(inside)
            self._event("link outage begins" if inside else "link outage ends")

    def _due(self, name: str) -> bool:
        hz = self._rates[name]
        if hz <= 0 or self._t + 1e-9 < self._next_send[name]:
            return False
        self._next_send[name] = max(self._next_send[name] + 1.0 / hz, self._t + 0.5 / hz)
        return True

    def _telemetry(self, x: np.ndarray, wind: np.ndarray, va: float) -> None:
        mav, m, send = self.mav, self.m, self.link.send
        t_ms = int(self._t * 1e3)
        t_us = int(self._t * 1e6)
        p, v, om = STATE.get(x, "p"), STATE.get(x, "v"), STATE.get(x, "omega")
        R = rotation_from_state(x)
        if self._due("HEARTBEAT"):
            send(mav.heartbeat_encode(m.MAV_TYPE_FIXED_WING, m.MAV_AUTOPILOT_PX4,
                                      m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | m.MAV_MODE_FLAG_SAFETY_ARMED,
                                      proto.px4_custom_mode(self.mode), m.MAV_STATE_ACTIVE))
        if self._due("ATTITUDE_QUATERNION"):
            q = R_to_quat(R)
            send(mav.attitude_quaternion_encode(t_ms, *map(float, q), *map(float, om)))
        if self._due("LOCAL_POSITION_NED"):
            send(mav.local_position_ned_encode(t_ms, *map(float, p), *map(float, v)))
        if self._due("VFR_HUD"):
            heading = int(round(math.degrees(R_to_euler(R)[2]))) % 360
            send(mav.vfr_hud_encode(va, float(np.hypot(v[0], v[1])), heading,
                                    int(round(100 * self.u_applied[INPUT.index("delta_t")])), float(-p[2]),
                                    float(-v[2])))
        if self._due("WIND_COV"):
            send(mav.wind_cov_encode(t_us, *map(float, wind), 0.0, 0.0, float(-p[2]), 0.0, 0.0))
        if self._due("HIGHRES_IMU"):
            meas = self.plant.measure(self.u_applied, wind)
            f, gyro = meas.specific_force_body, om
            send(mav.highres_imu_encode(t_us, *map(float, f), *map(float, gyro), 0.0, 0.0, 0.0, 1013.25,
                                        float(0.5 * self.aircraft.environment.rho_kg_m3 * va * va / 100.0),
                                        float(-p[2]), 15.0, 0b111111 | (1 << 10)))
        if self._due("SYS_STATUS"):
            send(mav.sys_status_encode(0, 0, 0, 100, 12600, 500, 80, 0, 0, 0, 0, 0, 0))
        if self._due("EXTENDED_SYS_STATE"):
            send(mav.extended_sys_state_encode(m.MAV_VTOL_STATE_UNDEFINED, m.MAV_LANDED_STATE_IN_AIR))
        lat, lon, alt = HOME_LAT_LON_ALT
        if self._due("HOME_POSITION"):
            send(mav.home_position_encode(int(lat * 1e7), int(lon * 1e7), int(alt * 1e3), 0.0, 0.0, 0.0,
                                          [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0))
        if self._due("GPS_GLOBAL_ORIGIN"):
            send(mav.gps_global_origin_encode(int(lat * 1e7), int(lon * 1e7), int(alt * 1e3)))

    # --- wall-clock loop ----------------------------------------------------------------------------
    def run(self, duration_s: float | None = None) -> SitlStats:
        """Fly in wall-clock time for ``duration_s`` (None: until KeyboardInterrupt, which ends the
        run and returns the statistics). A period that starts more than one period late counts as
        an overrun; the vehicle then catches up (several plant steps back to back), so its clock stays
        the wall clock."""
        T = self.cfg.control_period_s
        start = time.monotonic()
        k = 0
        try:
            while duration_s is None or self._t < duration_s - 1e-9:
                due = start + k * T
                now = time.monotonic()
                if due > now:
                    time.sleep(due - now)
                elif now - due > T:
                    self.stats.overruns += 1
                self.step()
                self.link.flush()
                k += 1
        except KeyboardInterrupt:
            pass
        self.stats.rejected = self.link.rejected
        self.stats.dropped = self.link.dropped
        return self.stats
