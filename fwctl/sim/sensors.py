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
from fwctl.model.rotation import quat_multiply, quat_times_rotvec, rotvec_to_quat, rotvec_to_R
from fwctl.sim.environment import as_generator

__all__ = [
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
                 sample_rate_hz: float = DEFAULT_SAMPLE_RATE_HZ):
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
