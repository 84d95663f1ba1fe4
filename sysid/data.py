"""Flight data for identification: a flight log or a sim MCAP → aligned, resampled arrays.

:func:`load_identification_data` reads either a :class:`fwctl.io.log_types.FlightLog` (PX4 ULog,
MAVLink tlog, DataFlash — through :func:`fwctl.io.logs.read_log`) or an fwctl sim MCAP (the
:data:`fwctl.io.topics.SENSORS` topic) and returns :class:`IdentificationData`:

* one uniform time base (the attitude-rate median sampling rate, at most ``max_rate_hz``) over
  the in-flight fixed-wing segments: a segment is kept where every required series is present,
  the vehicle is in fixed-wing flight (VTOL/QuadPlane: ``FlightLog.fixed_wing_segments``) and
  the true airspeed is above ``min_airspeed_m_s`` (default: 0.8 × the base aircraft's
  ``envelope.airspeed_min_m_s``), optionally cut to ``[t_from_s, t_to_s]``;
* data compatibility (flight-path reconstruction): the accelerometer bias is estimated as a
  piecewise-linear function of time from the kinematics v̇ = R (f − b) + g against the logged
  NED velocity (wind-free, exact kinematics), and a constant gyro bias per segment from the
  logged attitude, unless disabled;
* V_a = the logged true airspeed (m/s); α = atan2(w_r, u_r), β = asin(v_r/|v_a|) from the
  air-relative velocity v_a = Rᵀ (v − w) with w the log's WIND ESTIMATE (NED, "towards"; PX4
  and ArduPilot estimate it horizontally only); the velocity v is the logged one below
  ``fusion_hz`` (0.1 Hz) and the integrated, bias-corrected accelerometer above (a complementary
  filter, for segments of at least 20 s at 20 Hz or more), which removes most of the GNSS/EKF
  velocity noise from α and β at the excitation frequencies;
* zero-phase smoothing (4th-order Butterworth run forwards and backwards) of every signal with
  the same cutoff, so that measured coefficients and regressors see the same filter; ω̇ by
  central differences of the smoothed rates;
* the accelerometer moved to the CG when an IMU lever arm r (body FRD, m) is given:
  f_CG = f_IMU − ω̇ × r − ω × (ω × r);
* surface deflections (rad, Beard & McLain signs) from the aircraft's ``actuator_map``: PX4
  normalised actuator_controls (roll, pitch, yaw, throttle) or actuator_servos with the
  CA_SV_CS{i}_TYPE surface types, PX4 servo PWM (a tlog's SERVO_OUTPUT_RAW) through the log's
  PWM_MAIN_FUNCn output functions, ranges, PWM_MAIN_REV and CA_SV_CS{i}_TRQ_* torques
  (:func:`fwctl.io.px4_outputs.controls_from_pwm`), ArduPilot SERVOn PWM with SERVOn_FUNCTION (4 aileron,
  19 elevator, 21 rudder, 70 throttle, 77/78 elevon left/right), SERVOn_REVERSED and
  SERVOn_TRIM/MIN/MAX (falling back on the aircraft file's channels and PWM range);
* air density from the log (``rho``) or, with a warning, the base aircraft's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.signal import butter, sosfiltfilt

from fwctl.aircraft import Aircraft
from fwctl.errors import ArtifactError, LogError
from fwctl.io import topics
from fwctl.io.px4_outputs import controls_from_pwm
from fwctl.model.airdata import air_data_from_kinematics
from fwctl.model.rotation import R_to_rotvec, quat_interp, quat_to_R

MIN_SEGMENT_S = 5.0
DEFAULT_MAX_RATE_HZ = 100.0
DEFAULT_CUTOFF_HZ = 5.0
# complementary velocity filter: inertial increments above, logged velocity below this (Hz)
DEFAULT_FUSION_HZ = 0.1
MIN_FUSION_RATE_HZ = 20.0

# ArduPilot SERVOn_FUNCTION values
AP_AILERON, AP_ELEVATOR, AP_RUDDER, AP_THROTTLE, AP_ELEVON_LEFT, AP_ELEVON_RIGHT = 4, 19, 21, 70, 77, 78
# PX4 CA_SV_CS{i}_TYPE values
PX4_LEFT_AILERON, PX4_RIGHT_AILERON, PX4_ELEVATOR, PX4_RUDDER = 1, 2, 3, 4
PX4_LEFT_ELEVON, PX4_RIGHT_ELEVON, PX4_SINGLE_AILERON = 5, 6, 15


@dataclass
class IdentificationData:
    """Aligned flight data on one uniform time base (only in-flight samples).

    Arrays (n samples): ``t_s`` s; ``airspeed`` V_a m/s; ``alpha``, ``beta`` rad; ``rates``
    (n, 3) body p, q, r rad/s; ``omega_dot`` (n, 3) rad/s²; ``specific_force`` (n, 3) body FRD
    m/s² at the CG (bias-corrected); ``inputs`` (n, 4) δt, δe, δa, δr (rad, B&M signs);
    ``rho`` kg/m³; ``segment`` (n,) index into ``segments_s`` ((t0, t1) s).
    """

    t_s: np.ndarray
    airspeed: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    rates: np.ndarray
    omega_dot: np.ndarray
    specific_force: np.ndarray
    inputs: np.ndarray
    rho: np.ndarray
    segment: np.ndarray
    segments_s: list[tuple[float, float]]
    rate_hz: float
    source: str = ""
    source_format: str = ""
    has_rudder_data: bool = True
    accel_bias: np.ndarray = field(default_factory=lambda: np.zeros(3))
    gyro_bias: np.ndarray = field(default_factory=lambda: np.zeros(3))
    warnings: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.t_s)

    def select(self, mask: np.ndarray) -> IdentificationData:
        """A copy with only the samples where ``mask`` is true."""
        m = np.asarray(mask, dtype=bool)
        kw = {k: getattr(self, k)[m] for k in ("t_s", "airspeed", "alpha", "beta", "rates", "omega_dot",
                                              "specific_force", "inputs", "rho", "segment")}
        return IdentificationData(**kw, segments_s=list(self.segments_s), rate_hz=self.rate_hz,
                                  source=self.source, source_format=self.source_format,
                                  has_rudder_data=self.has_rudder_data, accel_bias=self.accel_bias,
                                  gyro_bias=self.gyro_bias, warnings=list(self.warnings))


@dataclass
class RawFlight:
    """Raw, unaligned series in fwctl conventions (each (t_s, values))."""

    attitude: tuple[np.ndarray, np.ndarray]  # quaternion w-first, body FRD -> NED
    rates: tuple[np.ndarray, np.ndarray]
    specific_force: tuple[np.ndarray, np.ndarray]
    velocity_ned: tuple[np.ndarray, np.ndarray]
    airspeed: tuple[np.ndarray, np.ndarray]  # true airspeed
    wind: tuple[np.ndarray, np.ndarray] | None
    rho: tuple[np.ndarray, np.ndarray] | None
    inputs: tuple[np.ndarray, np.ndarray]  # deflections (n, 4)
    segments: list[tuple[float, float]]
    path: str
    fmt: str
    has_rudder_data: bool = True
    warnings: list[str] = field(default_factory=list)


# ------------------------------------------------------------------------------------------------
# Sources
# ------------------------------------------------------------------------------------------------
def raw_from_sim_mcap(path: str | Path) -> RawFlight:
    """Raw series from an fwctl sim MCAP's SENSORS topic (inputs already internal deflections)."""
    from fwctl.io.mcap import read_artifact

    art = read_artifact(path)
    if not art.has(topics.SENSORS):
        raise ArtifactError(f"no {topics.SENSORS} topic (a sim MCAP with sensor records is needed)",
                            path=path)
    tab = art.table(topics.SENSORS)
    t = tab["t_s"]
    if len(t) < 10:
        raise ArtifactError(f"{topics.SENSORS} has only {len(t)} samples", path=path)

    def cols(*names):
        return np.column_stack([tab[n] for n in names])

    return RawFlight(
        attitude=(t, cols("qw", "qx", "qy", "qz")),
        rates=(t, cols("gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s")),
        specific_force=(t, cols("accel_x_m_s2", "accel_y_m_s2", "accel_z_m_s2")),
        velocity_ned=(t, cols("vn_m_s", "ve_m_s", "vd_m_s")),
        airspeed=(t, tab["airspeed_m_s"][:, None]),
        wind=(t, cols("wind_n_m_s", "wind_e_m_s", "wind_d_m_s")),
        rho=(t, tab["rho_kg_m3"][:, None]),
        inputs=(t, cols("delta_t", "delta_e_rad", "delta_a_rad", "delta_r_rad")),
        segments=[(float(t[0]), float(t[-1]))], path=str(path), fmt="mcap")


def _series(log, name):
    s = log.series.get(name)
    if s is None or len(s) == 0:
        return None
    return s.t_s, s.values


def deflections_from_log(log, aircraft: Aircraft, warn) -> tuple[np.ndarray, np.ndarray, bool]:
    """(t_s, (n, 4) δt, δe, δa, δr in rad with B&M signs, rudder-present) from a FlightLog."""
    px4 = aircraft.actuator_map.px4
    s = _series(log, "servos")
    if log.format == "ulog" and s is not None and any(f"CA_SV_CS{i}_TYPE" in log.params for i in range(8)):
        t, v = s
        roll = np.zeros(len(t)); pitch = np.zeros(len(t)); yaw = np.zeros(len(t))
        n_roll = n_pitch = n_yaw = 0
        rudder = False
        for i in range(8):
            typ = int(log.params.get(f"CA_SV_CS{i}_TYPE", 0))
            c = np.nan_to_num(v[:, i])
            if typ == PX4_LEFT_AILERON:
                roll -= c; n_roll += 1
            elif typ in (PX4_RIGHT_AILERON, PX4_SINGLE_AILERON):
                roll += c; n_roll += 1
            elif typ == PX4_ELEVATOR:
                pitch += c; n_pitch += 1
            elif typ == PX4_RUDDER:
                yaw += c; n_yaw += 1; rudder = True
            elif typ == PX4_LEFT_ELEVON:
                roll -= c; pitch += c; n_roll += 1; n_pitch += 1
            elif typ == PX4_RIGHT_ELEVON:
                roll += c; pitch += c; n_roll += 1; n_pitch += 1
        roll /= max(n_roll, 1); pitch /= max(n_pitch, 1); yaw /= max(n_yaw, 1)
        thr = np.zeros(len(t))
        m = _series(log, "motors")
        if m is not None:
            forward = [i for i in range(8) if abs(log.params.get(f"CA_ROTOR{i}_AX", 0.0)) > 0.5]
            idx = forward[0] if forward else 0
            thr = np.interp(t, m[0], np.nan_to_num(m[1][:, idx]))
            if not forward and log.vehicle_type == "vtol":
                warn("VTOL: no forward motor found in CA_ROTOR*_AX; motor 0 taken as the throttle")
        return t, px4.from_controls(np.column_stack([roll, pitch, yaw, thr]), aircraft.actuators), rudder
    s = _series(log, "actuator_controls")
    if s is not None:
        t, v = s
        v = np.nan_to_num(v)
        rudder = aircraft.has_rudder and bool(np.ptp(v[:, 2]) > 1e-6)
        return t, px4.from_controls(v, aircraft.actuators), rudder
    s = _series(log, "servo_pwm")
    if s is not None and any(f"PWM_MAIN_FUNC{n}" in log.params for n in range(1, 17)):
        # a PX4 log: the output functions (PWM_MAIN_FUNCn, ranges, PWM_MAIN_REV) and the surfaces'
        # torques (CA_SV_CS{i}_TRQ_*) map the outputs back to normalised controls
        t, pwm = s
        controls = controls_from_pwm(pwm, log.params)
        yaw_surfaces = any(abs(log.params.get(f"CA_SV_CS{i}_TRQ_Y", 0.0)) > 0.0
                           for i in range(int(log.params.get("CA_SV_CS_COUNT", 0))))
        rudder = aircraft.has_rudder and yaw_surfaces and bool(np.ptp(controls[:, 2]) > 1e-6)
        return t, px4.from_controls(controls, aircraft.actuators), rudder
    if s is not None:
        t, pwm = s
        return (t, *_ardupilot_deflections(pwm, log.params, aircraft, warn))
    raise LogError("no actuator outputs (actuator_controls, actuator_servos or servo PWM)", path=log.path)


def _ardupilot_deflections(pwm: np.ndarray, params: dict, aircraft: Aircraft, warn):
    ap = aircraft.actuator_map.ardupilot
    n = pwm.shape[0]
    functions = {ch: int(params[f"SERVO{ch}_FUNCTION"]) for ch in range(1, 17) if f"SERVO{ch}_FUNCTION" in params}
    if not functions:
        warn("no SERVOn_FUNCTION parameters: using the aircraft file's ArduPilot channel map")
        functions = {ap.aileron_channel: AP_AILERON, ap.elevator_channel: AP_ELEVATOR,
                     ap.throttle_channel: AP_THROTTLE, ap.rudder_channel: AP_RUDDER}
        functions.pop(0, None)

    def norm(ch):
        s = ap.surface_from_pwm(pwm[:, ch - 1], trim_us=params.get(f"SERVO{ch}_TRIM"),
                                min_us=params.get(f"SERVO{ch}_MIN"), max_us=params.get(f"SERVO{ch}_MAX"))
        return -s if params.get(f"SERVO{ch}_REVERSED", 0) >= 0.5 else s

    roll = np.zeros(n); pitch = np.zeros(n); yaw = np.zeros(n); thr = np.zeros(n)
    rudder = False
    elevons = {}
    for ch, fn in functions.items():
        if ch < 1 or ch > pwm.shape[1]:
            continue
        if fn == AP_AILERON:
            roll = norm(ch)
        elif fn == AP_ELEVATOR:
            pitch = norm(ch)
        elif fn == AP_RUDDER:
            yaw = norm(ch); rudder = True
        elif fn == AP_THROTTLE:
            thr = ap.throttle_from_pwm(pwm[:, ch - 1], min_us=params.get(f"SERVO{ch}_MIN"),
                                       max_us=params.get(f"SERVO{ch}_MAX"))
        elif fn in (AP_ELEVON_LEFT, AP_ELEVON_RIGHT):
            elevons[fn] = norm(ch)
    if len(elevons) == 2:
        # ArduPilot elevon mixing: left = pitch + roll, right = pitch - roll (normalised)
        pitch = 0.5 * (elevons[AP_ELEVON_LEFT] + elevons[AP_ELEVON_RIGHT])
        roll = 0.5 * (elevons[AP_ELEVON_LEFT] - elevons[AP_ELEVON_RIGHT])
    u = ap.from_controls(np.column_stack([roll, pitch, yaw, thr]), aircraft.actuators)
    return u, rudder and aircraft.has_rudder


def raw_from_log(log, aircraft: Aircraft) -> RawFlight:
    """Raw series from a :class:`fwctl.io.log_types.FlightLog` (refuses multicopters)."""
    notes: list[str] = []
    if log.vehicle_type == "multicopter":
        raise LogError("multicopter log: fwctl sysid identifies fixed-wing aerodynamics and this "
                       "vehicle never flew as a fixed wing", path=log.path)
    if log.vehicle_type == "vtol" and not log.fixed_wing_segments:
        raise LogError("VTOL log without any fixed-wing segment: nothing to identify", path=log.path)
    log.require("attitude", "rates", "specific_force", "velocity_ned", "airspeed")
    t_u, u, rudder = deflections_from_log(log, aircraft, notes.append)
    wind = _series(log, "wind")
    if wind is None:
        notes.append("no wind estimate in the log: still air assumed (α, β are biased by any wind)")
    rho = _series(log, "rho")
    segments = list(log.fixed_wing_segments) or [(0.0, log.duration_s)]
    if log.vehicle_type == "unknown":
        notes.append("vehicle type unknown: the whole log is treated as fixed-wing flight")
    air = log.series["airspeed"]
    return RawFlight(
        attitude=_series(log, "attitude"), rates=_series(log, "rates"),
        specific_force=_series(log, "specific_force"), velocity_ned=_series(log, "velocity_ned"),
        airspeed=(air.t_s, air.values[:, :1]), wind=wind, rho=rho, inputs=(t_u, u),
        segments=segments, path=log.path, fmt=log.format, has_rudder_data=rudder,
        warnings=list(log.warnings) + notes)


# ------------------------------------------------------------------------------------------------
# Alignment and derived signals
# ------------------------------------------------------------------------------------------------
def _interp(t_new, t, v):
    v = np.asarray(v, dtype=float).reshape(len(t), -1)
    good = np.all(np.isfinite(v), axis=1)
    t, v = t[good], v[good]
    if len(t) < 2:
        return np.full((len(t_new), v.shape[1]), np.nan)
    return np.column_stack([np.interp(t_new, t, v[:, j]) for j in range(v.shape[1])])


def _coverage(raw: RawFlight, airspeed_min: float, t_from: float | None, t_to: float | None, warn):
    """In-flight intervals covered by every required series."""
    req = [raw.attitude, raw.rates, raw.specific_force, raw.velocity_ned, raw.airspeed, raw.inputs]
    lo = max(float(s[0][0]) for s in req)
    hi = min(float(s[0][-1]) for s in req)
    if t_from is not None:
        lo = max(lo, t_from)
    if t_to is not None:
        hi = min(hi, t_to)
    segs = []
    for a, b in raw.segments:
        a, b = max(a, lo), min(b, hi)
        if b - a <= 0:
            continue
        ta, va = raw.airspeed
        inside = (ta >= a) & (ta <= b)
        if not inside.any():
            continue
        fast = va[inside, 0] >= airspeed_min
        tt = ta[inside]
        # split on slow samples
        start = None
        for k in range(len(tt)):
            if fast[k] and start is None:
                start = tt[k]
            elif not fast[k] and start is not None:
                segs.append((float(start), float(tt[k - 1])))
                start = None
        if start is not None:
            segs.append((float(start), float(tt[-1])))
    kept = [(a, b) for a, b in segs if b - a >= MIN_SEGMENT_S]
    if len(kept) < len(segs):
        warn(f"dropped {len(segs) - len(kept)} in-flight pieces shorter than {MIN_SEGMENT_S:.0f} s")
    return kept


def _lowpass(x: np.ndarray, cutoff_hz: float, rate_hz: float) -> np.ndarray:
    if cutoff_hz >= 0.45 * rate_hz or len(x) < 30:
        return x
    sos = butter(4, cutoff_hz / (0.5 * rate_hz), output="sos")
    return sosfiltfilt(sos, x, axis=0)


def estimate_accel_bias(t: np.ndarray, R: np.ndarray, f: np.ndarray, v: np.ndarray, g: float,
                        knot_spacing_s: float = 30.0) -> np.ndarray:
    """Accelerometer bias b(t) (n, 3, body FRD m/s²), piecewise linear between knots every
    ``knot_spacing_s``, from the kinematics v(t) = v0 + ∫ (R (f − b) + [0, 0, g]) dt fitted by
    least squares to the logged NED velocity (independent of wind and aerodynamics)."""
    n = len(t)
    dt = np.diff(t)
    nk = max(2, int(math.ceil((t[-1] - t[0]) / knot_spacing_s)) + 1)
    knots = np.linspace(t[0], t[-1], nk)
    # hat basis functions at each sample
    idx = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, nk - 2)
    frac = (t - knots[idx]) / (knots[idx + 1] - knots[idx])
    basis = np.zeros((n, nk))
    basis[np.arange(n), idx] = 1 - frac
    basis[np.arange(n), idx + 1] = frac
    acc = np.einsum("nij,nj->ni", R, f) + np.array([0.0, 0.0, g])

    def cumtrapz(y):
        out = np.zeros_like(y)
        out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * dt.reshape((-1,) + (1,) * (y.ndim - 1)), axis=0)
        return out

    v_int = cumtrapz(acc)  # (n, 3)
    # columns: v0 (3), then b_j (3 each): contribution -∫ R φ_j dt
    RB = cumtrapz(R[:, :, :, None] * basis[:, None, None, :])  # (n, 3, 3, nk)
    step = max(1, n // 20000)
    rows = slice(None, None, step)
    A = np.zeros((len(t[rows]), 3, 3 + 3 * nk))
    A[:, :, :3] = np.eye(3)
    A[:, :, 3:] = -RB[rows].transpose(0, 1, 3, 2).reshape(-1, 3, 3 * nk)
    y = (v - v_int)[rows]
    # weak smoothness prior keeps knots without much information tame
    lam = 1e-3 * len(y)
    D = np.zeros((3 * (nk - 1), 3 + 3 * nk))
    for j in range(nk - 1):
        D[3 * j:3 * j + 3, 3 + 3 * j:6 + 3 * j] = -np.eye(3)
        D[3 * j:3 * j + 3, 6 + 3 * j:9 + 3 * j] = np.eye(3)
    AA = np.vstack([A.reshape(-1, 3 + 3 * nk), math.sqrt(lam) * D])
    yy = np.concatenate([y.reshape(-1), np.zeros(D.shape[0])])
    sol, *_ = np.linalg.lstsq(AA, yy, rcond=None)
    b_knots = sol[3:].reshape(nk, 3)
    return basis @ b_knots


def fuse_velocity(t: np.ndarray, R: np.ndarray, f: np.ndarray, v: np.ndarray, g: float,
                  crossover_hz: float) -> np.ndarray:
    """NED velocity from the (bias-corrected) accelerometer and the attitude, v_I = v0 + ∫ (R f +
    [0, 0, g]) dt, held to the logged velocity below ``crossover_hz``: v_I + LP(v − v_I), LP the
    zero-phase Butterworth of the other signals at the crossover (a complementary filter; the
    drift of v_I from any remaining accelerometer bias is slow and goes to the logged side).
    Above the crossover the inertial increments replace the logged velocity's noise (GNSS/EKF
    velocity noise is otherwise the main sensor error of the inertial α and β)."""
    acc = np.einsum("nij,nj->ni", R, f) + np.array([0.0, 0.0, g])
    v_i = np.zeros_like(v)
    v_i[1:] = np.cumsum(0.5 * (acc[1:] + acc[:-1]) * np.diff(t)[:, None], axis=0)
    rate = 1.0 / float(np.median(np.diff(t)))
    return v_i + _lowpass(v - v_i, crossover_hz, rate)


def estimate_gyro_bias(t: np.ndarray, R: np.ndarray, gyro: np.ndarray, window_s: float = 1.0) -> np.ndarray:
    """Constant gyro bias (rad/s, body) from attitude increments over ``window_s`` windows."""
    rate = 1.0 / np.median(np.diff(t))
    m = max(1, int(round(window_s * rate)))
    if len(t) <= m + 1:
        return np.zeros(3)
    i0 = np.arange(0, len(t) - m, m)
    i1 = i0 + m
    dR = np.einsum("nji,njk->nik", R[i0], R[i1])  # R0ᵀ R1 (body increment)
    phi = R_to_rotvec(dR)
    dt = (t[i1] - t[i0])[:, None]
    cum = np.zeros_like(gyro)
    cum[1:] = np.cumsum(0.5 * (gyro[1:] + gyro[:-1]) * np.diff(t)[:, None], axis=0)
    g_int = cum[i1] - cum[i0]
    return np.median((g_int - phi) / dt, axis=0)


def align(raw: RawFlight, aircraft: Aircraft, *, t_from_s: float | None = None, t_to_s: float | None = None,
          max_rate_hz: float = DEFAULT_MAX_RATE_HZ, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
          min_airspeed_m_s: float | None = None, imu_lever_arm_m=(0.0, 0.0, 0.0),
          estimate_biases: bool = True, fusion_hz: float = DEFAULT_FUSION_HZ) -> IdentificationData:
    """Resample, correct and derive (module docstring): every in-flight segment on its own
    (:func:`_align_segment`), then the segments concatenated."""
    notes = list(raw.warnings)
    warn = notes.append
    va_min = 0.8 * aircraft.envelope.airspeed_min_m_s if min_airspeed_m_s is None else min_airspeed_m_s
    segs = _coverage(raw, va_min, t_from_s, t_to_s, warn)
    if not segs:
        raise LogError(f"no in-flight fixed-wing segment of at least {MIN_SEGMENT_S:.0f} s with airspeed "
                       f">= {va_min:.1f} m/s and all required series", path=raw.path)
    t_att = raw.rates[0]
    rate = 1.0 / float(np.median(np.diff(t_att))) if len(t_att) > 1 else 1.0
    rate = min(rate, max_rate_hz)
    parts = []
    accel_bias_all, gyro_bias_all = [], []
    for iseg, (a, b) in enumerate(segs):
        out = _align_segment(raw, aircraft, a, b, rate, warn, cutoff_hz=cutoff_hz, imu_lever_arm_m=imu_lever_arm_m,
                             estimate_biases=estimate_biases, fusion_hz=fusion_hz)
        if out is None:
            continue
        part, accel_bias, gyro_bias = out
        part["segment"] = np.full(len(part["t_s"]), iseg)
        parts.append(part)
        accel_bias_all.append(accel_bias)
        gyro_bias_all.append(gyro_bias)
    if not parts:
        raise LogError("no usable samples in the in-flight segments", path=raw.path)
    cat = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    if raw.rho is None:
        warn(f"no air density in the log: ρ = {aircraft.environment.rho_kg_m3} kg/m³ from the base aircraft")
    return IdentificationData(**cat, segments_s=segs, rate_hz=rate, source=raw.path, source_format=raw.fmt,
                              has_rudder_data=raw.has_rudder_data,
                              accel_bias=np.mean(accel_bias_all, axis=0) if accel_bias_all else np.zeros(3),
                              gyro_bias=np.mean(gyro_bias_all, axis=0) if gyro_bias_all else np.zeros(3),
                              warnings=notes)


def _align_segment(raw: RawFlight, aircraft: Aircraft, a: float, b: float, rate: float, warn, *, cutoff_hz: float,
                   imu_lever_arm_m, estimate_biases: bool, fusion_hz: float):
    """One in-flight segment [a, b] (s) at ``rate`` (Hz): resampled (:func:`_resample`), the
    sensor biases removed and the velocity fused (:func:`_correct`), α and β from the
    air-relative velocity, every signal low-passed, ω̇ differentiated, the accelerometer moved
    to the CG. Returns (columns of :class:`IdentificationData` but ``segment``, mean accelerometer
    bias, gyro bias), or None when no sample is complete."""
    n = int(math.floor((b - a) * rate)) + 1
    t = a + np.arange(n) / rate
    q, R, gyro, f, v, va, w, rho, u = _resample(raw, t)
    bad = ~np.all(np.isfinite(np.column_stack([gyro, f, v, va, u, q])), axis=1)
    if bad.all():
        return None
    if bad.any():
        warn(f"segment {a:.1f}-{b:.1f} s: {int(bad.sum())} samples with missing values dropped")
    g = aircraft.environment.gravity_m_s2
    gyro, f, v, bg, ba = _correct(t, R, gyro, f, v, bad, g, rate, long_enough=(b - a) >= 20.0,
                                  estimate_biases=estimate_biases, fusion_hz=fusion_hz)
    _, alpha, beta = air_data_from_kinematics(v, w, R)
    if not np.isfinite(rho).any():
        rho = np.full(n, aircraft.environment.rho_kg_m3)
    else:
        rho = np.where(np.isfinite(rho), rho, np.nanmedian(rho))
    sig = np.column_stack([gyro, f, va, alpha, beta, u])
    sig[bad] = np.nan
    good = ~bad
    # fill gaps linearly before filtering, then drop them again
    for j in range(sig.shape[1]):
        sig[bad, j] = np.interp(t[bad], t[good], sig[good, j])
    sig = _lowpass(sig, cutoff_hz, rate)
    gyro_f, f_f, va_f, al_f, be_f, u_f = (sig[:, 0:3], sig[:, 3:6], sig[:, 6], sig[:, 7], sig[:, 8], sig[:, 9:13])
    wdot = np.gradient(gyro_f, t, axis=0)
    r_arm = np.asarray(imu_lever_arm_m, dtype=float)
    if np.any(r_arm != 0):
        f_f = f_f - np.cross(wdot, r_arm) - np.cross(gyro_f, np.cross(gyro_f, r_arm))
    part = dict(t_s=t[good], airspeed=va_f[good], alpha=al_f[good], beta=be_f[good], rates=gyro_f[good],
                omega_dot=wdot[good], specific_force=f_f[good], inputs=u_f[good], rho=rho[good])
    return part, ba[good].mean(axis=0), bg


def _resample(raw: RawFlight, t: np.ndarray):
    """Every raw series at the times ``t`` (s): quaternion (n, 4) and its rotations (n, 3, 3),
    gyro, specific force, NED velocity, airspeed (n,), wind (zero where not logged), ρ (NaN
    where not logged), inputs."""
    n = len(t)
    q = quat_interp(*raw.attitude, t)
    R = quat_to_R(q, assume_unit=True)
    gyro = _interp(t, *raw.rates)
    f = _interp(t, *raw.specific_force)
    v = _interp(t, *raw.velocity_ned)
    va = _interp(t, *raw.airspeed)[:, 0]
    w = _interp(t, *raw.wind) if raw.wind is not None else np.zeros((n, 3))
    w = np.nan_to_num(w)
    rho = _interp(t, *raw.rho)[:, 0] if raw.rho is not None else np.full(n, np.nan)
    u = _interp(t, *raw.inputs)
    return q, R, gyro, f, v, va, w, rho, u


def _correct(t, R, gyro, f, v, bad, g: float, rate: float, *, long_enough: bool, estimate_biases: bool,
             fusion_hz: float):
    """Gyro and accelerometer bias removed (segments of at least 20 s, ``long_enough``) and the
    velocity fused with the inertial increments (also at least ``MIN_FUSION_RATE_HZ``), on the
    complete samples (``~bad``). Returns (gyro, f, v, gyro bias (3,), accelerometer bias (n, 3))."""
    n = len(t)
    if estimate_biases and long_enough:
        bg = estimate_gyro_bias(t[~bad], R[~bad], gyro[~bad])
        ba = np.zeros((n, 3))
        ba[~bad] = estimate_accel_bias(t[~bad], R[~bad], f[~bad], v[~bad], g)
    else:
        bg, ba = np.zeros(3), np.zeros((n, 3))
    gyro = gyro - bg
    f = f - ba
    if long_enough and rate >= MIN_FUSION_RATE_HZ and fusion_hz > 0:
        v = v.copy()
        v[~bad] = fuse_velocity(t[~bad], R[~bad], f[~bad], v[~bad], g, fusion_hz)
    return gyro, f, v, bg, ba


def is_sim_mcap(path: str | Path) -> bool:
    """An fwctl MCAP (a ROS 2 bag is an MCAP too, but a flight log read by read_log)."""
    from fwctl.io.mcap import MCAP_MAGIC
    from fwctl.io.ros2bag import is_ros2_bag

    try:
        with open(path, "rb") as fh:
            if fh.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
                return False
    except OSError:
        return False
    return not is_ros2_bag(path)


def load_identification_data(source, aircraft: Aircraft, **options) -> IdentificationData:
    """``source``: a path (log or sim MCAP), a FlightLog, or a RawFlight; ``options`` go to :func:`align`."""
    from fwctl.io.log_types import FlightLog
    from fwctl.io.logs import read_log

    if isinstance(source, IdentificationData):
        return source
    if isinstance(source, RawFlight):
        raw = source
    elif isinstance(source, FlightLog):
        raw = raw_from_log(source, aircraft)
    else:
        p = Path(source)
        if not p.exists():
            raise LogError("file not found", path=p)
        raw = raw_from_sim_mcap(p) if is_sim_mcap(p) else raw_from_log(read_log(p), aircraft)
    return align(raw, aircraft, **options)


def concatenate(parts: list[IdentificationData], gap_s: float = 1.0) -> IdentificationData:
    """Several flights (or logs) as one data set: every segment of every part stays a segment of
    its own, the time bases shifted so that they follow one another ``gap_s`` apart (an
    identification campaign of several manoeuvre blocks, e.g. at several trim airspeeds)."""
    if not parts:
        raise LogError("no data to concatenate")
    if len(parts) == 1:
        return parts[0]
    rates = {round(p.rate_hz, 6) for p in parts}
    if len(rates) != 1:
        raise LogError(f"cannot concatenate data at different rates ({sorted(rates)} Hz)")
    arrays = {k: [] for k in ("t_s", "airspeed", "alpha", "beta", "rates", "omega_dot", "specific_force",
                              "inputs", "rho", "segment")}
    segs: list[tuple[float, float]] = []
    offset = 0.0
    notes: list[str] = []
    for p in parts:
        shift = offset - float(p.t_s[0]) if segs else 0.0
        for k in arrays:
            v = getattr(p, k)
            if k == "t_s":
                v = v + shift
            elif k == "segment":
                v = v + len(segs)
            arrays[k].append(v)
        segs.extend((a + shift, b + shift) for a, b in p.segments_s)
        offset = float(p.t_s[-1]) + shift + gap_s
        notes.extend(f"{Path(p.source).name}: {w}" for w in p.warnings)
    cat = {k: np.concatenate(v) for k, v in arrays.items()}
    n = np.array([len(p) for p in parts], dtype=float)
    return IdentificationData(**cat, segments_s=segs, rate_hz=parts[0].rate_hz,
                              source=" + ".join(str(p.source) for p in parts),
                              source_format=parts[0].source_format,
                              has_rudder_data=all(p.has_rudder_data for p in parts),
                              accel_bias=np.average([p.accel_bias for p in parts], axis=0, weights=n),
                              gyro_bias=np.average([p.gyro_bias for p in parts], axis=0, weights=n),
                              warnings=notes)
