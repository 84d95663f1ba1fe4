"""Sensor and state-estimate models of ``fwctl sim``.

:class:`SensorModel` turns the simulated truth into the noisy view a real flight log would hold
(the fields of :data:`fwctl.io.topics.SENSORS_FIELDS`, which ``fwctl sysid`` reads).
:class:`StateEstimate` corrupts the state the controller sees.

Frames and units (docs/conventions.md): positions/velocities NED (m, m/s), quaternions
body(FRD)-to-NED w-first, body rates and specific force in body FRD (rad/s, m/s²), wind NED "towards" (m/s).

Default noise levels, standard deviations per sample at ``sample_rate_hz`` = 100 Hz:

================  =============  =========================================================
quantity          default        source / reasoning
================  =============  =========================================================
gyro white        3.4e-3 rad/s   PX4 SITL Gazebo IMU plugin default noise density
                                 3.39e-4 rad/s/√Hz (ADIS16448 datasheet ×2) × √100 Hz
gyro bias         8.7e-3 rad/s   same plugin: turn-on bias σ 0.5 °/s (constant per run)
gyro bias walk    3.9e-5         same plugin: random walk 3.88e-5 rad/s²/√Hz
accel white       4.0e-2 m/s²    same plugin: 4e-3 m/s²/√Hz × √100 Hz
accel bias        0.196 m/s²     same plugin: turn-on bias σ 20 mg
accel bias walk   6.0e-3         same plugin: random walk 6e-3 m/s³/√Hz
airspeed          0.3 m/s        differential-pressure sensor (MS4525DO class) at cruise
                                 after PX4's filtering; EKF2_EAS_NOISE (1.4 m/s) is a
                                 deliberately conservative filter tuning, not sensor noise
attitude          3.5e-3 rad     0.2° per axis, a typical EKF attitude error in steady flight
position          0.5 m          PX4 EKF2_GPS_P_NOISE default
velocity          0.3 m/s        PX4 EKF2_GPS_V_NOISE default
================  =============  =========================================================

A noise *density* N (per √Hz) becomes a per-sample σ = N·√f at sample rate f. All noise is
white per call except the biases; position/velocity noise is white although a real GNSS/EKF error
is correlated over seconds (documented simplification). Wind estimate, air density and inputs
are passed through unchanged: the wind estimate's own errors are modelled by
:class:`fwctl.sim.environment.WindEstimator`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from fwctl.errors import ConfigError
from fwctl.io.topics import SENSORS_FIELDS
from fwctl.model.geodesy import DEFAULT_HOME, ned_to_geodetic
from fwctl.model.rotation import quat_multiply, quat_times_rotvec, quat_to_R, rotvec_to_quat, rotvec_to_R
from fwctl.sim.environment import as_generator

__all__ = [
    "AuxiliarySensors",
    "DEFAULT_HOME",
    "SensorModel",
    "StateEstimate",
    "DEFAULT_SAMPLE_RATE_HZ",
]

DEFAULT_SAMPLE_RATE_HZ = 100.0


def _floats(x) -> list[float]:
    return x.tolist() if isinstance(x, np.ndarray) else [float(y) for y in x]


def _sigma3(value, what: str) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy() if np.ndim(value) == 0 \
        else np.asarray(value, dtype=float).copy()
    if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.any(arr < 0.0):
        raise ConfigError(f"{what} must be one or three finite numbers >= 0, got {value!r}")
    return arr


def _sigma1(value, what: str) -> float:
    v = float(value)
    if not (math.isfinite(v) and v >= 0.0):
        raise ConfigError(f"{what} must be a finite number >= 0, got {value!r}")
    return v


class SensorModel:
    """Noisy sensor readings from the simulated truth.

    Parameters (σ per sample at ``sample_rate_hz``; one value for all axes or three):

    seed : int or numpy.random.Generator (reproducible).
    gyro_noise : rad/s.  accel_noise : m/s².  airspeed_noise : m/s.
    attitude_noise : rad per axis, applied as a small random rotation in body axes
        (q_meas = q ⊗ exp(δθ/2), δθ ~ N(0, σ²I)), so the quaternion stays unit norm.
    position_noise : m.  velocity_noise : m/s (NED, per axis).
    gyro_bias : σ of the constant turn-on gyro bias drawn once per model (rad/s), or
        ``gyro_bias_value`` to set it exactly. gyro_bias_walk : rad/s²/√Hz random walk.
    accel_bias, accel_bias_value, accel_bias_walk : the same for the accelerometer (m/s², m/s³/√Hz).
    sample_rate_hz : rate at which :meth:`measure` is called (the bias walks advance 1/rate
        per call).
    aux : also model the barometer, airspeed sensor, magnetometer and GNSS
        (:class:`AuxiliarySensors`, attribute ``aux``; its own random stream, spawned from this
        one's, so the draws of :meth:`measure` do not change).

    ``measure(truth)`` reads truth keys ``q_wxyz`` (4,), ``omega_body`` (3,),
    ``specific_force_body`` (3,), ``p_ned``, ``v_ned``, ``airspeed``, ``wind_est_ned``, ``rho``,
    ``inputs`` (4,: delta_t, delta_e, delta_a, delta_r) and returns a dict with exactly the keys
    of :data:`fwctl.io.topics.SENSORS_FIELDS` (Python floats). The measured airspeed is
    clipped at 0 (a pitot cannot read negative).
    """

    def __init__(self, seed: int | np.random.Generator | None = 0, *,
                 gyro_noise=3.4e-3, accel_noise=4.0e-2, airspeed_noise=0.3,
                 attitude_noise=3.5e-3, position_noise=0.5, velocity_noise=0.3,
                 gyro_bias=8.7e-3, gyro_bias_walk=3.9e-5, gyro_bias_value=None,
                 accel_bias=0.196, accel_bias_walk=6.0e-3, accel_bias_value=None,
                 sample_rate_hz: float = DEFAULT_SAMPLE_RATE_HZ, aux: bool = True):
        if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0.0):
            raise ConfigError(f"sensor sample rate must be > 0 Hz, got {sample_rate_hz!r}")
        self._rng = as_generator(seed)
        self.sample_rate_hz = float(sample_rate_hz)
        self.gyro_noise = _sigma3(gyro_noise, "gyro noise (rad/s)")
        self.accel_noise = _sigma3(accel_noise, "accel noise (m/s^2)")
        self.airspeed_noise = _sigma1(airspeed_noise, "airspeed noise (m/s)")
        self.attitude_noise = _sigma3(attitude_noise, "attitude noise (rad)")
        self.position_noise = _sigma3(position_noise, "position noise (m)")
        self.velocity_noise = _sigma3(velocity_noise, "velocity noise (m/s)")
        gyro_walk = _sigma3(gyro_bias_walk, "gyro bias random walk (rad/s^2/sqrt(Hz))")
        accel_walk = _sigma3(accel_bias_walk, "accel bias random walk (m/s^3/sqrt(Hz))")
        # per-call bias increments: density * sqrt(dt)
        sqdt = math.sqrt(1.0 / self.sample_rate_hz)
        self._walk = np.concatenate([gyro_walk, accel_walk]) * sqdt
        if gyro_bias_value is None:
            gb = _sigma3(gyro_bias, "gyro bias (rad/s)") * self._rng.standard_normal(3)
        else:
            gb = np.asarray(gyro_bias_value, dtype=float)
        if accel_bias_value is None:
            ab = _sigma3(accel_bias, "accel bias (m/s^2)") * self._rng.standard_normal(3)
        else:
            ab = np.asarray(accel_bias_value, dtype=float)
        if gb.shape != (3,) or ab.shape != (3,) or not (np.all(np.isfinite(gb)) and np.all(np.isfinite(ab))):
            raise ConfigError("sensor bias values must be three finite numbers each")
        self._bias = np.concatenate([gb, ab])  # gyro x,y,z, accel x,y,z
        self._has_walk = bool(np.any(self._walk > 0.0))
        # white-noise scale vector, in the order the normals are consumed below
        self._scale = np.concatenate([
            self.gyro_noise, self.accel_noise, self.position_noise, self.velocity_noise,
            self.attitude_noise, [self.airspeed_noise]])
        self._n_white = self._scale.size
        self._zero_attitude = not np.any(self.attitude_noise > 0.0)
        # barometer, airspeed sensor, magnetometer and GNSS: their own stream (a child of this
        # one's seed sequence, so the IMU/estimate stream above keeps its realisation)
        self.aux = AuxiliarySensors(self._rng.spawn(1)[0]) if aux else None

    @property
    def gyro_bias(self) -> np.ndarray:
        """Current gyro bias, body FRD (rad/s)."""
        return self._bias[:3].copy()

    @property
    def accel_bias(self) -> np.ndarray:
        """Current accelerometer bias, body FRD (m/s²)."""
        return self._bias[3:].copy()

    def measure(self, truth: Mapping[str, object]) -> dict[str, float]:
        """One noisy sample (see class docstring); advances the bias random walks."""
        try:
            q = truth["q_wxyz"]
            omega = truth["omega_body"]
            f = truth["specific_force_body"]
            p = truth["p_ned"]
            v = truth["v_ned"]
            va = float(truth["airspeed"])
            w = truth["wind_est_ned"]
            rho = float(truth["rho"])
            u = truth["inputs"]
        except KeyError as exc:
            raise KeyError(f"sensor truth lacks key {exc.args[0]!r}") from None
        if self._has_walk:
            n = self._rng.standard_normal(self._n_white + 6)
            self._bias += self._walk * n[self._n_white:]
            e = (self._scale * n[:self._n_white]).tolist()
        else:
            e = (self._scale * self._rng.standard_normal(self._n_white)).tolist()
        # unpack in the order of self._scale: gyro, accel, position, velocity, attitude, airspeed
        (egx, egy, egz, eax, eay, eaz, epn, epe, epd, evn, eve, evd,
         etx, ety, etz, eva) = e
        bgx, bgy, bgz, bax, bay, baz = self._bias.tolist()
        om, fb, pn, vn, wn = _floats(omega), _floats(f), _floats(p), _floats(v), _floats(w)
        qw, qx, qy, qz = _floats(q)
        if not self._zero_attitude:
            qw, qx, qy, qz = quat_times_rotvec(qw, qx, qy, qz, etx, ety, etz)
        nq = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        ut, ue, ua, ur = _floats(u)
        values = (
            qw * nq, qx * nq, qy * nq, qz * nq,
            om[0] + bgx + egx, om[1] + bgy + egy, om[2] + bgz + egz,
            fb[0] + bax + eax, fb[1] + bay + eay, fb[2] + baz + eaz,
            pn[0] + epn, pn[1] + epe, pn[2] + epd,
            vn[0] + evn, vn[1] + eve, vn[2] + evd,
            max(va + eva, 0.0),
            wn[0], wn[1], wn[2], rho,
            ut, ue, ua, ur,
        )
        return dict(zip(SENSORS_FIELDS, values, strict=True))


_EST_POS, _EST_VEL, _EST_ATT, _EST_RATE = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)


class StateEstimate:
    """The state the controller sees: the truth (``kind="truth"``) or the truth plus white noise
    (``kind="noisy"``) on position (m), velocity (m/s), attitude (rad, small rotation in body
    axes) and body rates (rad/s).

    Defaults for ``noisy`` follow :class:`SensorModel` (0.5 m, 0.3 m/s, 3.5e-3 rad) and a rate
    error of 3.4e-3 rad/s (filtered gyro). ``kind="truth"`` ignores the noise arguments.

    ``estimate(p_ned, v_ned, attitude, omega_body)`` returns new arrays ``(p, v, attitude,
    omega)``; ``attitude`` is a w-first quaternion (4,) or a body-to-NED rotation matrix (3, 3),
    returned in the same form (still unit / orthonormal).
    """

    KINDS = ("truth", "noisy")

    def __init__(self, kind: str = "truth", seed: int | np.random.Generator | None = 0, *,
                 position_noise=0.5, velocity_noise=0.3, attitude_noise=3.5e-3, rate_noise=3.4e-3):
        if kind not in self.KINDS:
            raise ConfigError(f"unknown state estimate kind {kind!r} (expected one of {', '.join(self.KINDS)})")
        self.kind = kind
        self._rng = as_generator(seed)
        self.position_noise = _sigma3(position_noise, "position noise (m)")
        self.velocity_noise = _sigma3(velocity_noise, "velocity noise (m/s)")
        self.attitude_noise = _sigma3(attitude_noise, "attitude noise (rad)")
        self.rate_noise = _sigma3(rate_noise, "rate noise (rad/s)")
        self._scale = np.concatenate([self.position_noise, self.velocity_noise,
                                      self.attitude_noise, self.rate_noise])

    def estimate(self, p_ned, v_ned, attitude, omega_body):
        p = np.array(p_ned, dtype=float)
        v = np.array(v_ned, dtype=float)
        att = np.array(attitude, dtype=float)
        om = np.array(omega_body, dtype=float)
        if att.shape not in ((4,), (3, 3)):
            raise ConfigError(f"attitude must be a quaternion (4,) or rotation matrix (3, 3), got shape {att.shape}")
        if self.kind == "truth":
            return p, v, att, om
        e = self._scale * self._rng.standard_normal(12)
        p += e[_EST_POS]
        v += e[_EST_VEL]
        om += e[_EST_RATE]
        if att.shape == (4,):
            att = quat_multiply(att, rotvec_to_quat(e[_EST_ATT]))
            att /= np.linalg.norm(att)
        else:
            att = att @ rotvec_to_R(e[_EST_ATT])
        return p, v, att, om


# --- air data, magnetometer and GNSS -----------------------------------------------------------

ISA_T0_K, ISA_P0_PA, ISA_LAPSE_K_M, R_AIR, G0 = 288.15, 101325.0, 0.0065, 287.05287, 9.80665
EARTH_FIELD_NED_GAUSS = (0.2152, 0.0113, 0.4244)
"""Earth's field at the default home (WMM2020 at 47.4° N 8.5° E: 48 µT, inclination 63°,
declination +3°), NED, Gauss."""


def isa_pressure_altitude_of_density(rho_kg_m3: float) -> float:
    """The ISA troposphere altitude (m) whose density is ``rho_kg_m3``."""
    expo = G0 / (R_AIR * ISA_LAPSE_K_M) - 1.0
    rho0 = ISA_P0_PA / (R_AIR * ISA_T0_K)
    return ISA_T0_K / ISA_LAPSE_K_M * (1.0 - (rho_kg_m3 / rho0) ** (1.0 / expo))


def isa_pressure_temperature(h_m: float) -> tuple[float, float]:
    """ISA static pressure (Pa) and temperature (K) at pressure altitude ``h_m``."""
    t = ISA_T0_K - ISA_LAPSE_K_M * h_m
    return ISA_P0_PA * (t / ISA_T0_K) ** (G0 / (R_AIR * ISA_LAPSE_K_M)), t


class AuxiliarySensors:
    """Barometer, differential-pressure (airspeed) sensor, magnetometer and GNSS receiver.

    ``measure(t_s, truth)`` (once per control step, in time order) returns the row of
    :data:`fwctl.io.topics.SENSORS_AUX_FIELDS` and, when a fix is due, the GNSS row of
    :data:`fwctl.io.topics.GNSS_FIELDS` (else None). ``truth`` holds ``p_ned``, ``v_ned``,
    ``q_wxyz``, ``rho`` (kg/m³) and ``airspeed_meas`` (the airspeed sensor's reading, m/s).

    The atmosphere is ISA shifted so that its density at the first sample's altitude is the
    flight's ρ (the plant flies constant ρ): pressure altitude = h_ρ + (altitude − first
    altitude), h_ρ the ISA altitude of ρ. So the static pressure and the air temperature a log
    carries give back the flight's density (ρ = p / (R T)).

    Defaults (σ per sample; sources):

    ====================  ==========  ==========================================================
    baro white            3.0 Pa      MS5611 datasheet: 0.012 mbar RMS at OSR 4096, ×2.5 for
                                      airflow pressure noise in flight (≈ 0.25 m)
    baro offset           30 Pa       MS5611 absolute accuracy ±1.5 mbar (2.5σ), drawn per run
    baro temperature      +5 K        the barometer sits on the autopilot board, which self-heats
                                      (PX4 logs this board temperature); noise 0.1 K
    differential press.   from the    dp = ½ ρ V_meas², the airspeed sensor's reading of
                          airspeed    :class:`SensorModel` (0.3 m/s ≈ 8 Pa at 22 m/s: MS4525DO
                                      noise plus PX4 filtering)
    air temperature       0.3 K       MS4525DO / SDP3x temperature output (±0.5 K accuracy)
    magnetometer white    2 mG        IST8310 / RM3100 class noise with motor interference
    magnetometer bias     10 mG       uncalibrated hard iron left after calibration, per run
    GNSS rate, latency    10 Hz, 110  u-blox M8/M9 navigation rate PX4 configures; EKF2_GPS_DELAY
                          ms          default (110 ms)
    GNSS position         0.8 m h,    u-blox M8N datasheet CEP 2.5 m (SBAS ~1 m): first-order
                          1.5 m v     Gauss–Markov, τ 30 s (slowly wandering, not white)
    GNSS velocity         0.05 m/s h  u-blox M8N datasheet velocity accuracy 0.05 m/s
                          0.08 m/s v
    ====================  ==========  ==========================================================
    """

    def __init__(self, seed: int | np.random.Generator | None = 0, *, home=DEFAULT_HOME,
                 baro_noise_pa=3.0, baro_offset_pa=30.0, baro_board_offset_k=5.0, baro_temperature_noise_k=0.1,
                 air_temperature_noise_k=0.3, mag_noise_gauss=0.002, mag_bias_gauss=0.01,
                 gnss_rate_hz=10.0, gnss_latency_s=0.11, gnss_position_sigma=(0.8, 0.8, 1.5),
                 gnss_position_tau_s=30.0, gnss_velocity_noise=(0.05, 0.05, 0.08),
                 earth_field_ned_gauss=EARTH_FIELD_NED_GAUSS):
        self._rng = as_generator(seed)
        self.home = tuple(float(x) for x in home)
        if not (math.isfinite(gnss_rate_hz) and gnss_rate_hz > 0):
            raise ConfigError(f"GNSS rate must be > 0 Hz, got {gnss_rate_hz!r}")
        self.gnss_period_s = 1.0 / float(gnss_rate_hz)
        self.gnss_latency_s = _sigma1(gnss_latency_s, "GNSS latency (s)")
        self.baro_noise = _sigma1(baro_noise_pa, "baro noise (Pa)")
        self.baro_board_offset_k = float(baro_board_offset_k)
        self.baro_temperature_noise = _sigma1(baro_temperature_noise_k, "baro temperature noise (K)")
        self.air_temperature_noise = _sigma1(air_temperature_noise_k, "air temperature noise (K)")
        self.mag_noise = _sigma3(mag_noise_gauss, "magnetometer noise (Gauss)")
        self.gnss_sigma = _sigma3(gnss_position_sigma, "GNSS position sigma (m)")
        self.gnss_tau_s = float(gnss_position_tau_s)
        self.gnss_velocity_noise = _sigma3(gnss_velocity_noise, "GNSS velocity noise (m/s)")
        self.earth_field = np.asarray(earth_field_ned_gauss, dtype=float)
        self.baro_offset = _sigma1(baro_offset_pa, "baro offset (Pa)") * float(self._rng.standard_normal())
        self.mag_bias = _sigma3(mag_bias_gauss, "magnetometer bias (Gauss)") * self._rng.standard_normal(3)
        self._gnss_error = self.gnss_sigma * self._rng.standard_normal(3)
        self._history: list[tuple[float, np.ndarray, np.ndarray]] = []
        self._next_fix_s = 0.0
        self._last_fix_s: float | None = None
        self._h_ref: float | None = None
        self._h_rho = 0.0

    def setup(self, home=None) -> dict:
        """The set-up the flight record keeps (home, rates, latency); ``home`` (lat_deg, lon_deg,
        alt_m AMSL), when given, becomes the origin the GNSS fixes are given about (the flight's
        home, :class:`fwctl.io.flight_artifact.FlightRun`)."""
        if home is not None:
            self.home = tuple(float(x) for x in home)
        return {"home_lat_deg": self.home[0], "home_lon_deg": self.home[1], "home_alt_m": self.home[2],
                "gnss_rate_hz": 1.0 / self.gnss_period_s, "gnss_latency_s": self.gnss_latency_s}

    def measure(self, t_s: float, truth: Mapping[str, object]) -> tuple[dict[str, float], dict[str, float] | None]:
        p = np.asarray(truth["p_ned"], dtype=float)
        v = np.asarray(truth["v_ned"], dtype=float)
        rho = float(truth["rho"])
        rng = self._rng
        h = -float(p[2])
        if self._h_ref is None:
            self._h_ref, self._h_rho = h, isa_pressure_altitude_of_density(rho)
        press, temp_k = isa_pressure_temperature(self._h_rho + h - self._h_ref)
        e = rng.standard_normal(9)
        va = max(float(truth["airspeed_meas"]), 0.0)
        R = quat_to_R(np.asarray(truth["q_wxyz"], dtype=float))
        mag = R.T @ self.earth_field + self.mag_bias + self.mag_noise * e[3:6]
        aux = {
            "baro_pressure_pa": press + self.baro_offset + self.baro_noise * e[0],
            "baro_temperature_c": temp_k - 273.15 + self.baro_board_offset_k + self.baro_temperature_noise * e[1],
            "baro_altitude_m": 0.0,
            "diff_pressure_pa": 0.5 * rho * va * va,
            "air_temperature_c": temp_k - 273.15 + self.air_temperature_noise * e[2],
            "mag_x_gauss": float(mag[0]), "mag_y_gauss": float(mag[1]), "mag_z_gauss": float(mag[2]),
        }
        p_meas = aux["baro_pressure_pa"]
        aux["baro_altitude_m"] = ISA_T0_K / ISA_LAPSE_K_M * (1.0 - (p_meas / ISA_P0_PA) ** (R_AIR * ISA_LAPSE_K_M / G0))
        # GNSS: truth kept for the latency; Gauss-Markov position error advanced per call
        self._history.append((float(t_s), p.copy(), v.copy()))
        while len(self._history) > 2 and self._history[1][0] <= t_s - self.gnss_latency_s - 1.0:
            self._history.pop(0)
        fix = None
        if t_s + 1e-9 >= self._next_fix_s and t_s - self.gnss_latency_s >= self._history[0][0] - 1e-9:
            dt = self.gnss_period_s if self._last_fix_s is None else t_s - self._last_fix_s
            phi = math.exp(-dt / self.gnss_tau_s) if self.gnss_tau_s > 0 else 0.0
            self._gnss_error = phi * self._gnss_error + self.gnss_sigma * math.sqrt(max(1 - phi * phi, 0.0)) * e[6:9]
            ts = t_s - self.gnss_latency_s
            tt = np.array([x[0] for x in self._history])
            pp = np.array([x[1] for x in self._history])
            vv = np.array([x[2] for x in self._history])
            p_fix = np.array([np.interp(ts, tt, pp[:, i]) for i in range(3)]) + self._gnss_error
            v_fix = np.array([np.interp(ts, tt, vv[:, i]) for i in range(3)]) \
                + self.gnss_velocity_noise * rng.standard_normal(3)
            lat, lon, alt = ned_to_geodetic(p_fix[None, :], self.home)
            fix = {"lat_deg": float(np.ravel(lat)[0]), "lon_deg": float(np.ravel(lon)[0]),
                   "alt_m": float(np.ravel(alt)[0]), "vn_m_s": float(v_fix[0]), "ve_m_s": float(v_fix[1]),
                   "vd_m_s": float(v_fix[2]), "eph_m": float(self.gnss_sigma[0]), "epv_m": float(self.gnss_sigma[2]),
                   "satellites": 14.0, "fix_type": 3.0, "sample_t_s": ts}
            self._last_fix_s = t_s
            self._next_fix_s = self._next_fix_s + self.gnss_period_s * max(1, math.floor((t_s - self._next_fix_s)
                                                                                           / self.gnss_period_s) + 1)
        return aux, fix
