"""Wind for ``fwctl sim``: constant wind, Dryden turbulence, discrete 1-cos gusts, and the wind
estimate the controller is given.

Conventions (docs/conventions.md): wind is the velocity of the air mass in the NED frame, in m/s, pointing
the way the air moves ("towards", as PX4's wind estimate), never the meteorological "from"
direction. R is the body(FRD)-to-NED rotation matrix. Times in s.

Every wind model offers the same two calls, made by the closed loop at the plant rate:

``wind_ned(t_s, p_ned, airspeed_m_s, R=None) -> ndarray (3,)``
    the wind at time ``t_s`` (s) and NED position ``p_ned`` (m) seen by an aircraft flying at
    ``airspeed_m_s`` with attitude ``R``. A new array is returned on every call.
``step(dt_s)``
    advance internal random state by ``dt_s`` seconds (a no-op for deterministic models).

A plant step at time t therefore reads ``wind_ned(t, ...)`` (possibly several times, e.g. at the
RK4 stages: stochastic models hold their value over the step) and then calls ``step(dt)``.
Random models take ``seed``: an int or a :class:`numpy.random.Generator`; the same seed gives the
same wind sequence for the same sequence of calls.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from fwctl.errors import ConfigError

__all__ = [
    "WindModel",
    "ConstantWind",
    "wind_from_speed_direction",
    "DrydenTurbulence",
    "DRYDEN_LOW_ALTITUDE",
    "OneMinusCosineGust",
    "CompositeWind",
    "WindEstimator",
    "as_generator",
    "fill_wind",
    "RANDOM_STREAMS",
    "random_stream",
]


class WindModel(Protocol):
    """What the closed loop needs from a wind model (NED "towards", m/s)."""

    def wind_ned(self, t_s: float, p_ned: np.ndarray, airspeed_m_s: float,
                 R: np.ndarray | None = None) -> np.ndarray: ...

    def step(self, dt_s: float) -> None: ...


def fill_wind(model: WindModel, t0_s: float, p_ned: np.ndarray, airspeed_m_s: float, R: np.ndarray | None,
              dt_s: float, out: np.ndarray) -> np.ndarray:
    """The wind of ``out.shape[1]`` consecutive steps of ``dt_s`` from ``t0_s`` into ``out`` (3, n)
    (NED, m/s; column i at ``t0_s + i·dt_s``), the model advanced by one step after each: what
    ``wind_ned`` then ``step(dt_s)``, n times over, give. Models with a ``fill`` method of their own
    (every model here) do it in one call; any other :class:`WindModel` is sampled step by step."""
    fill = getattr(model, "fill", None)
    if fill is not None:
        return fill(t0_s, p_ned, airspeed_m_s, R, dt_s, out)
    for i in range(out.shape[1]):
        out[:, i] = model.wind_ned(t0_s + i * dt_s, p_ned, airspeed_m_s, R)
        model.step(dt_s)
    return out


def as_generator(seed: int | np.random.Generator | None) -> np.random.Generator:
    """A :class:`numpy.random.Generator` from a seed int, an existing generator (used as is, so
    its stream is shared with the caller) or ``None`` (fresh OS entropy: not reproducible)."""
    if isinstance(seed, np.random.Generator):
        return seed
    if seed is None or isinstance(seed, (int, np.integer)):
        return np.random.default_rng(seed)
    raise ConfigError(f"random seed must be an int or numpy.random.Generator, got {type(seed).__name__}")


#: The independent random streams of one simulated flight, all derived from its one seed: the
#: i-th name is the i-th child of ``numpy.random.SeedSequence(seed)`` (append new names at the
#: end, so that the existing streams keep their realisations).
RANDOM_STREAMS = ("turbulence", "wind_estimate", "state_estimate", "sensors", "perturbation", "sensors_aux")


def random_stream(seed: int | np.random.SeedSequence, name: str) -> np.random.Generator:
    """The generator of stream ``name`` (one of :data:`RANDOM_STREAMS`) of a flight seeded with
    ``seed``: the child ``SeedSequence(seed).spawn(...)[i]`` for the stream's index i. Streams of
    one seed are statistically independent of each other and of every other seed's streams
    (unlike ``seed + 1``, ``seed + 2``, … which share them between neighbouring seeds). A
    ``SeedSequence`` (e.g. one flight's child of a campaign's sequence) spawns the same way."""
    if name not in RANDOM_STREAMS:
        raise ConfigError(f"unknown random stream {name!r} (streams are {', '.join(RANDOM_STREAMS)})")
    seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(int(seed))
    child = np.random.SeedSequence(seq.entropy, spawn_key=tuple(seq.spawn_key) + (RANDOM_STREAMS.index(name),),
                                   pool_size=seq.pool_size)
    return np.random.default_rng(child)


def _vector3(value, what: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{what} must be 3 finite numbers, got {value!r}")
    return arr


# --------------------------------------------------------------------------------------------
# Constant wind
# --------------------------------------------------------------------------------------------

def wind_from_speed_direction(speed_m_s: float, towards_deg: float, down: float = 0.0) -> np.ndarray:
    """Wind vector in NED (m/s) from a horizontal speed and the direction it blows TOWARDS.

    ``towards_deg`` is measured clockwise from north, seen from above: 0° = air moving north
    (+N), 90° = air moving east (+E), 180° = south, 270° = west. This is the "towards"
    convention of PX4's wind estimate; a meteorological wind "from 270°" (westerly) is
    ``towards_deg=90``. ``down`` (m/s) is the vertical component, positive for a downdraft.
    """
    if not (math.isfinite(speed_m_s) and math.isfinite(towards_deg) and math.isfinite(down)):
        raise ConfigError(f"wind speed/direction must be finite, got {speed_m_s!r}, {towards_deg!r}, {down!r}")
    if speed_m_s < 0.0:
        raise ConfigError(f"wind speed must be >= 0 m/s, got {speed_m_s!r}")
    chi = math.radians(towards_deg)
    return np.array([speed_m_s * math.cos(chi), speed_m_s * math.sin(chi), float(down)])


class ConstantWind:
    """A steady, uniform wind ``vector_ned`` (m/s, NED, "towards")."""

    def __init__(self, vector_ned: Sequence[float] | np.ndarray):
        self.vector_ned = _vector3(vector_ned, "constant wind vector_ned")
        self.vector_ned.setflags(write=False)

    def wind_ned(self, t_s: float, p_ned: np.ndarray, airspeed_m_s: float,
                 R: np.ndarray | None = None) -> np.ndarray:
        return self.vector_ned.copy()

    def step(self, dt_s: float) -> None:
        return None

    def fill(self, t0_s: float, p_ned: np.ndarray, airspeed_m_s: float, R: np.ndarray | None, dt_s: float,
             out: np.ndarray) -> np.ndarray:
        """:func:`fill_wind` in one call."""
        out[...] = self.vector_ned[:, None]
        return out

    def __repr__(self) -> str:
        return f"ConstantWind({self.vector_ned.tolist()})"


# --------------------------------------------------------------------------------------------
# Dryden turbulence
# --------------------------------------------------------------------------------------------

#: MIL-F-8785C low-altitude Dryden parameters at 50 m as tabulated by Beard & McLain
#: (Small Unmanned Aircraft, 2nd ed., Table 4.1): name -> (sigma_u, sigma_v, sigma_w) m/s,
#: (L_u, L_v, L_w) m.
DRYDEN_LOW_ALTITUDE: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "light": ((1.06, 1.06, 0.7), (200.0, 200.0, 50.0)),
    "moderate": ((2.12, 2.12, 1.4), (200.0, 200.0, 50.0)),
}

_SQRT3 = math.sqrt(3.0)
_C2 = 1.0 / _SQRT3 - 1.0  # weight of the second cascade state in the transverse output
_NOISE_BLOCK = 2048  # normal draws fetched at once (5 per step)


def _poisson_tail(n: int, c: float) -> float:
    """``1 - exp(-c) * sum_{k=0..n} c^k/k!`` (regularised lower incomplete gamma P(n+1, c)),
    computed without cancellation for small ``c``."""
    if c > 0.5:
        s, term = 1.0, 1.0
        for k in range(1, n + 1):
            term *= c / k
            s += term
        return 1.0 - math.exp(-c) * s
    # exp(-c) * sum_{k>n} c^k/k!
    term = 1.0
    for k in range(1, n + 2):
        term *= c / k
    s = term
    k = n + 1
    while term > 1e-17 * s:
        k += 1
        term *= c / k
        s += term
    return math.exp(-c) * s


class DrydenTurbulence:
    """Dryden turbulence per MIL-F-8785C, low-altitude form as in Beard & McLain (2nd ed., §4.4).

    Gust components are in the BODY frame (u along body x, v along y, w along z, FRD), produced
    by the shaping filters

    * H_u(s) = σ_u √(2V_a/(πL_u)) · 1/(s + V_a/L_u)
    * H_v(s) = σ_v √(3V_a/(πL_v)) · (s + V_a/(√3 L_v)) / (s + V_a/L_v)²
    * H_w(s) = σ_w √(3V_a/(πL_w)) · (s + V_a/(√3 L_w)) / (s + V_a/L_w)²

    Scaling: these filters reproduce the MIL-F-8785C spectra Φ(ω), which are normalised so that
    ∫₀^∞ Φ dω = σ². Driven by white noise of two-sided intensity π they give output variance
    exactly σ²; that is what is implemented (many codes drive them with unit-intensity noise and
    get σ/√π). Choices, all documented here:

    * **Exact discretisation, in distance.** The filters depend on time only through the
      distance flown through the frozen turbulence field (Taylor's hypothesis), Δη = V_a·dt/L.
      Each channel is a first-order (u) or a repeated-pole second-order cascade (v, w) whose
      transition matrix and integrated noise covariance over Δη are computed in closed form, so
      the output variance is σ² for any dt and any airspeed, and a changing V_a just changes the
      distance per step. V_a → 0 freezes the gusts (no blow-up); |V_a| is used.
    * **Stationary start.** The filter states are drawn from their stationary distribution, so
      the statistics hold from t = 0 (``stationary_start=False`` starts from calm air).
    * **Frames.** ``wind_ned(t, p, V_a, R)`` returns R @ [u_g, v_g, w_g]. With ``R=None`` the
      gust axes are taken aligned with NED (u north, v east, w down); pass R whenever attitude
      is known. Angular gust rates (p_g, q_g, r_g) are not modelled (Beard & McLain omit them).
    * **Constant scales.** σ and L are those at 50 m altitude (B&M Table 4.1); the altitude
      dependence of the MIL-F-8785C low-altitude formulas is not modelled. Custom values may be
      given.
    * The gust is held over a plant step: read ``wind_ned`` at time t, then call ``step(dt)``.
      ``t_s`` and ``p_ned`` are not used (the field is sampled along the flown distance).

    Parameters
    ----------
    intensity : "light", "moderate", or (σ_u, σ_v, σ_w) in m/s.
    lengths : (L_u, L_v, L_w) in m; default that of the named intensity (200, 200, 50).
    seed : int or numpy.random.Generator (reproducible); default 0.
    airspeed_m_s : airspeed used by ``step`` before ``wind_ned`` has been called, or always if
        the caller never passes one (m/s). After a ``wind_ned`` call, ``step`` uses the last
        airspeed seen, unless ``step(dt, airspeed_m_s=...)`` gives one.
    stationary_start : draw the initial filter state from the stationary distribution.
    """

    def __init__(self, intensity: str | Sequence[float] = "light",
                 lengths: Sequence[float] | None = None,
                 seed: int | np.random.Generator | None = 0,
                 airspeed_m_s: float | None = None,
                 stationary_start: bool = True):
        if isinstance(intensity, str):
            key = intensity.strip().lower()
            if key not in DRYDEN_LOW_ALTITUDE:
                raise ConfigError(
                    f"unknown Dryden intensity {intensity!r} (expected one of "
                    f"{', '.join(DRYDEN_LOW_ALTITUDE)} or three sigmas in m/s)")
            sigmas, default_lengths = DRYDEN_LOW_ALTITUDE[key]
            self.intensity = key
        else:
            sigmas, default_lengths = tuple(intensity), DRYDEN_LOW_ALTITUDE["light"][1]
            self.intensity = "custom"
        sig = _vector3(sigmas, "Dryden sigmas (sigma_u, sigma_v, sigma_w)")
        lens = _vector3(default_lengths if lengths is None else lengths,
                        "Dryden lengths (L_u, L_v, L_w)")
        if np.any(sig < 0.0):
            raise ConfigError(f"Dryden sigmas must be >= 0 m/s, got {sig.tolist()}")
        if np.any(lens <= 0.0):
            raise ConfigError(f"Dryden lengths must be > 0 m, got {lens.tolist()}")
        if airspeed_m_s is not None and not math.isfinite(airspeed_m_s):
            raise ConfigError(f"Dryden airspeed must be finite, got {airspeed_m_s!r}")
        self.sigmas_m_s = tuple(float(s) for s in sig)
        self.lengths_m = tuple(float(x) for x in lens)
        self._rng = as_generator(seed)
        self._airspeed = None if airspeed_m_s is None else abs(float(airspeed_m_s))
        self._noise: list[float] = []
        self._k = 0
        # filter states: longitudinal u (m/s); transverse cascades (z1, z2), dimensionless
        self._u = 0.0
        self._v1 = self._v2 = 0.0
        self._w1 = self._w2 = 0.0
        # cache of the discretisation for the last (distance, L) pairs
        self._cache_u: tuple[float, float, float] = (-1.0, 1.0, 0.0)
        self._cache_v: tuple[float, float, float, float, float, float] = (-1.0, 1.0, 0.0, 0.0, 0.0, 0.0)
        self._cache_w: tuple[float, float, float, float, float, float] = (-1.0, 1.0, 0.0, 0.0, 0.0, 0.0)
        if stationary_start:
            n = self._rng.standard_normal(5)
            self._u = self.sigmas_m_s[0] * float(n[0])
            # stationary covariance of the cascade: [[1/2, 1/4], [1/4, 1/4]]
            a11, a21, a22 = math.sqrt(0.5), 0.25 / math.sqrt(0.5), math.sqrt(0.125)
            self._v1, self._v2 = a11 * float(n[1]), a21 * float(n[1]) + a22 * float(n[2])
            self._w1, self._w2 = a11 * float(n[3]), a21 * float(n[3]) + a22 * float(n[4])
        self._body = np.empty(3)

    # -- random numbers, fetched in blocks of _NOISE_BLOCK steps --
    def _normals(self) -> tuple[float, float, float, float, float]:
        k = self._k
        if k + 5 > len(self._noise):
            self._noise = self._rng.standard_normal(_NOISE_BLOCK * 5).tolist()
            k = 0
        nz = self._noise
        self._k = k + 5
        return nz[k], nz[k + 1], nz[k + 2], nz[k + 3], nz[k + 4]

    @staticmethod
    def _second_order(h: float) -> tuple[float, float, float, float, float, float]:
        """Exact discretisation of dz1/dη = -z1 + n, dz2/dη = -z2 + z1 over Δη = h (unit white
        noise n in η): transition e^{-h}[[1, 0], [h, 1]], and the Cholesky factor of
        Q = [[I0, I1], [I1, I2]], I_k = ∫₀^h τ^k e^{-2τ} dτ."""
        c = 2.0 * h
        i0 = 0.5 * _poisson_tail(0, c)
        i1 = 0.25 * _poisson_tail(1, c)
        i2 = 0.25 * _poisson_tail(2, c)
        l11 = math.sqrt(i0)
        l21 = i1 / l11
        l22 = math.sqrt(max(i2 - l21 * l21, 0.0))
        return h, math.exp(-h), h, l11, l21, l22

    def step(self, dt_s: float, airspeed_m_s: float | None = None) -> None:
        """Advance the turbulence by ``dt_s`` seconds flown at ``airspeed_m_s`` (m/s; default
        the last airspeed given to :meth:`wind_ned`, else the constructor's)."""
        va = self._airspeed if airspeed_m_s is None else abs(float(airspeed_m_s))
        if va is None:
            raise ConfigError("Dryden turbulence needs an airspeed: pass airspeed_m_s to the "
                              "constructor, to wind_ned() or to step()")
        dist = va * dt_s
        if not dist > 0.0:
            if dist == 0.0:
                return  # frozen field: no distance flown
            raise ConfigError(f"Dryden step needs dt_s >= 0, got {dt_s!r}")
        self._advance(1, *self._discretise(dist))

    def _discretise(self, dist: float) -> tuple[tuple, tuple, tuple]:
        """The exact discretisation of the three channels over ``dist`` m flown (cached for the
        last distance): (u: (h, e^-h, √(1 − e^-2h))), (v and w: :meth:`_second_order`)."""
        lu, lv, lw = self.lengths_m
        # longitudinal: AR(1) with exact stationary variance sigma_u^2
        hu = dist / lu
        cu = self._cache_u
        if cu[0] != hu:
            cu = self._cache_u = (hu, math.exp(-hu), math.sqrt(-math.expm1(-2.0 * hu)))
        hv = dist / lv
        cv = self._cache_v
        if cv[0] != hv:
            cv = self._cache_v = self._second_order(hv)
        hw = dist / lw
        cw = self._cache_w
        if cw[0] != hw:
            cw = self._cache_w = cv if hw == hv else self._second_order(hw)
        return cu, cv, cw

    def _advance(self, n: int, cu: tuple, cv: tuple, cw: tuple, out: np.ndarray | None = None) -> None:
        """n steps of the filters with one discretisation; ``out[:, i]`` (when given) is the body
        gust before step i."""
        eu, gu = cu[1], self.sigmas_m_s[0] * cu[2]  # the transverse sigmas scale gust_body, not the state
        sv3, sw3 = _SQRT3 * self.sigmas_m_s[1], _SQRT3 * self.sigmas_m_s[2]
        u, v1, v2, w1, w2 = self._u, self._v1, self._v2, self._w1, self._w2
        for i in range(n):
            if out is not None:
                out[0, i] = u
                out[1, i] = sv3 * (v1 + _C2 * v2)
                out[2, i] = sw3 * (w1 + _C2 * w2)
            n0, n1, n2, n3, n4 = self._normals()
            u = eu * u + gu * n0
            v1, v2 = cv[1] * v1 + cv[3] * n1, cv[1] * (cv[2] * v1 + v2) + cv[4] * n1 + cv[5] * n2
            w1, w2 = cw[1] * w1 + cw[3] * n3, cw[1] * (cw[2] * w1 + w2) + cw[4] * n3 + cw[5] * n4
        self._u, self._v1, self._v2, self._w1, self._w2 = u, v1, v2, w1, w2

    def gust_body(self) -> tuple[float, float, float]:
        """Current gust (u_g, v_g, w_g) in body axes FRD, m/s."""
        sv3 = _SQRT3 * self.sigmas_m_s[1]
        sw3 = _SQRT3 * self.sigmas_m_s[2]
        return (self._u,
                sv3 * (self._v1 + _C2 * self._v2),
                sw3 * (self._w1 + _C2 * self._w2))

    def wind_ned(self, t_s: float, p_ned: np.ndarray, airspeed_m_s: float,
                 R: np.ndarray | None = None) -> np.ndarray:
        """Gust velocity in NED (m/s): R @ body gust, or the body gust itself if ``R`` is None
        (gust axes aligned with NED). Records ``airspeed_m_s`` for the next :meth:`step`."""
        if airspeed_m_s is not None:
            self._airspeed = abs(float(airspeed_m_s))
        g = self.gust_body()
        if R is None:
            return np.array(g)
        b = self._body
        b[0], b[1], b[2] = g
        return R @ b

    def fill(self, t0_s: float, p_ned: np.ndarray, airspeed_m_s: float, R: np.ndarray | None, dt_s: float,
             out: np.ndarray) -> np.ndarray:
        """:func:`fill_wind` in one call: the body gusts of the n steps flown at ``airspeed_m_s``
        (held), rotated to NED by ``R`` (held) at once."""
        if airspeed_m_s is not None:
            self._airspeed = abs(float(airspeed_m_s))
        n = out.shape[1]
        va = self._airspeed
        if va is None or not va * dt_s > 0.0:  # no airspeed yet, or a frozen field: step's checks
            for i in range(n):
                out[:, i] = self.gust_body()
                self.step(dt_s)
        else:  # step() n times with its discretisation computed once (the airspeed is held)
            self._advance(n, *self._discretise(va * dt_s), out)
        if R is not None:
            out[...] = R @ out
        return out

    def __repr__(self) -> str:
        return (f"DrydenTurbulence(intensity={self.intensity!r}, sigmas_m_s={self.sigmas_m_s}, "
                f"lengths_m={self.lengths_m})")


# --------------------------------------------------------------------------------------------
# Discrete gust
# --------------------------------------------------------------------------------------------

class OneMinusCosineGust:
    """Discrete "1 − cos" gust: w(t) = A/2 · (1 − cos(2π (t − t₀)/T)) for t₀ ≤ t ≤ t₀ + T, zero
    otherwise (the full-wave shape that returns to calm, as in CS-25 / MIL-F-8785C discrete gust
    analysis). Peak A (``amplitude_ned``, m/s NED "towards") is reached at t₀ + T/2 exactly.

    Parameters: ``start_s`` t₀ (s), ``duration_s`` T (s, > 0), ``amplitude_ned`` A (3,).
    """

    def __init__(self, start_s: float, duration_s: float, amplitude_ned: Sequence[float] | np.ndarray):
        if not (math.isfinite(start_s) and math.isfinite(duration_s)) or duration_s <= 0.0:
            raise ConfigError(f"1-cos gust needs finite start and duration > 0 s, got "
                              f"start={start_s!r}, duration={duration_s!r}")
        self.start_s = float(start_s)
        self.duration_s = float(duration_s)
        self.amplitude_ned = _vector3(amplitude_ned, "1-cos gust amplitude_ned")
        self.amplitude_ned.setflags(write=False)
        self._omega = 2.0 * math.pi / self.duration_s

    def shape(self, t_s: float) -> float:
        """Dimensionless gust profile in [0, 1] at time ``t_s`` (s)."""
        tau = t_s - self.start_s
        if tau <= 0.0 or tau >= self.duration_s:
            return 0.0
        return 0.5 * (1.0 - math.cos(self._omega * tau))

    def wind_ned(self, t_s: float, p_ned: np.ndarray, airspeed_m_s: float,
                 R: np.ndarray | None = None) -> np.ndarray:
        return self.shape(t_s) * self.amplitude_ned

    def step(self, dt_s: float) -> None:
        return None

    def fill(self, t0_s: float, p_ned: np.ndarray, airspeed_m_s: float, R: np.ndarray | None, dt_s: float,
             out: np.ndarray) -> np.ndarray:
        """:func:`fill_wind` in one call."""
        for i in range(out.shape[1]):
            out[:, i] = self.shape(t0_s + i * dt_s) * self.amplitude_ned
        return out

    def __repr__(self) -> str:
        return (f"OneMinusCosineGust(start_s={self.start_s}, duration_s={self.duration_s}, "
                f"amplitude_ned={self.amplitude_ned.tolist()})")


# --------------------------------------------------------------------------------------------
# Sum of models
# --------------------------------------------------------------------------------------------

class CompositeWind:
    """Sum of wind models (e.g. constant + Dryden + gusts); ``step`` advances each of them."""

    def __init__(self, models: Sequence[WindModel]):
        self.models = tuple(models)
        for m in self.models:
            if not (callable(getattr(m, "wind_ned", None)) and callable(getattr(m, "step", None))):
                raise ConfigError(f"not a wind model (needs wind_ned and step): {m!r}")

    def wind_ned(self, t_s: float, p_ned: np.ndarray, airspeed_m_s: float,
                 R: np.ndarray | None = None) -> np.ndarray:
        total = np.zeros(3)
        for m in self.models:
            total += m.wind_ned(t_s, p_ned, airspeed_m_s, R)
        return total

    def step(self, dt_s: float) -> None:
        for m in self.models:
            m.step(dt_s)

    def fill(self, t0_s: float, p_ned: np.ndarray, airspeed_m_s: float, R: np.ndarray | None, dt_s: float,
             out: np.ndarray) -> np.ndarray:
        """:func:`fill_wind` in one call per model (the models are independent of each other, so
        filling them one after the other gives what stepping them together does)."""
        out[...] = 0.0
        part = np.empty_like(out)
        for m in self.models:
            out += fill_wind(m, t0_s, p_ned, airspeed_m_s, R, dt_s, part)
        return out

    def __repr__(self) -> str:
        return f"CompositeWind({list(self.models)!r})"


# --------------------------------------------------------------------------------------------
# Wind estimate given to the controller
# --------------------------------------------------------------------------------------------

class _Horizontal:
    kind = "horizontal"

    def reset(self) -> None:
        return None

    def apply(self, w: np.ndarray, dt_s: float) -> np.ndarray:
        w[2] = 0.0
        return w

    def describe(self) -> str:
        return "horizontal"


class _Lagged:
    kind = "lagged"

    def __init__(self, tau_s: float, initial_ned: np.ndarray | None):
        if not (math.isfinite(tau_s) and tau_s >= 0.0):
            raise ConfigError(f"wind estimate lag tau_s must be >= 0 s, got {tau_s!r}")
        self.tau_s = float(tau_s)
        self._initial = None if initial_ned is None else _vector3(initial_ned, "wind estimate initial_ned")
        self._y: np.ndarray | None = None
        self._dt = -1.0
        self._alpha = 1.0
        self.reset()

    def reset(self) -> None:
        self._y = None if self._initial is None else self._initial.copy()

    def apply(self, w: np.ndarray, dt_s: float) -> np.ndarray:
        y = self._y
        if y is None:  # first call: the estimate starts converged on its input
            self._y = w.copy()
            return w
        if self.tau_s == 0.0:
            y[:] = w
        else:
            if dt_s != self._dt:
                self._dt = dt_s
                self._alpha = -math.expm1(-max(dt_s, 0.0) / self.tau_s)
            y += self._alpha * (w - y)
        w[:] = y
        return w

    def describe(self) -> str:
        return f"lagged({self.tau_s:g})"


class _Noisy:
    kind = "noisy"

    def __init__(self, sigma_m_s, seed, tau_s: float):
        sig = np.broadcast_to(np.asarray(sigma_m_s, dtype=float), (3,)).copy()
        if not np.all(np.isfinite(sig)) or np.any(sig < 0.0):
            raise ConfigError(f"wind estimate noise sigma must be >= 0 m/s, got {sigma_m_s!r}")
        if not (math.isfinite(tau_s) and tau_s >= 0.0):
            raise ConfigError(f"wind estimate noise correlation time must be >= 0 s, got {tau_s!r}")
        self.sigma_m_s = sig
        self.tau_s = float(tau_s)
        self._rng = as_generator(seed)
        self._e = np.zeros(3)
        self._started = False
        self._dt = -1.0
        self._phi = 0.0
        self._gain = 1.0

    def reset(self) -> None:
        self._started = False
        self._e[:] = 0.0

    def apply(self, w: np.ndarray, dt_s: float) -> np.ndarray:
        n = self._rng.standard_normal(3)
        if self.tau_s == 0.0:
            self._e = self.sigma_m_s * n
        elif not self._started:
            self._e = self.sigma_m_s * n  # stationary start
        else:
            if dt_s != self._dt:
                self._dt = dt_s
                self._phi = math.exp(-max(dt_s, 0.0) / self.tau_s)
                self._gain = math.sqrt(1.0 - self._phi * self._phi)
            self._e = self._phi * self._e + self._gain * self.sigma_m_s * n
        self._started = True
        w += self._e
        return w

    def describe(self) -> str:
        s = self.sigma_m_s
        sig = f"{s[0]:g}" if s[0] == s[1] == s[2] else "[" + ",".join(f"{x:g}" for x in s) + "]"
        return f"noisy({sig})" if self.tau_s == 0.0 else f"noisy({sig},{self.tau_s:g})"


class WindEstimator:
    """Wind estimate fed to the controller, built from the true wind by a chain of stages.

    Kinds (class methods), chained with ``+`` in the order written (``a + b`` applies a, then b):

    * :meth:`truth` — the true wind, unchanged.
    * :meth:`lagged` ``(tau_s)`` — first-order filter with time constant ``tau_s`` (s), exact
      discretisation for the ``dt`` of each call; starts converged on its first input unless
      ``initial_ned`` is given.
    * :meth:`noisy` ``(sigma_m_s, seed, tau_s=0)`` — additive Gaussian error, σ per axis (m/s);
      white per call, or first-order Gauss–Markov with correlation time ``tau_s`` (s).
    * :meth:`horizontal` — down component set to 0 (PX4 estimates only horizontal wind).

    Example: ``WindEstimator.horizontal() + WindEstimator.lagged(2.0)``, or
    ``WindEstimator.parse("horizontal+lagged(2)")``.

    ``estimate(t_s, true_wind_ned, dt_s) -> ndarray (3,)`` (NED "towards", m/s), where ``dt_s``
    is the time since the previous call (s). Stages hold state: use one estimator per run, or
    call :meth:`reset`.
    """

    def __init__(self, stages: Sequence[object] = ()):
        self._stages = tuple(stages)

    # -- kinds --
    @classmethod
    def truth(cls) -> WindEstimator:
        return cls(())

    @classmethod
    def lagged(cls, tau_s: float, initial_ned: Sequence[float] | None = None) -> WindEstimator:
        return cls((_Lagged(tau_s, None if initial_ned is None else np.asarray(initial_ned, float)),))

    @classmethod
    def noisy(cls, sigma_m_s: float | Sequence[float], seed: int | np.random.Generator | None = 0,
              tau_s: float = 0.0) -> WindEstimator:
        return cls((_Noisy(sigma_m_s, seed, tau_s),))

    @classmethod
    def horizontal(cls) -> WindEstimator:
        return cls((_Horizontal(),))

    def __add__(self, other: WindEstimator) -> WindEstimator:
        if not isinstance(other, WindEstimator):
            return NotImplemented
        return WindEstimator(self._stages + other._stages)

    @classmethod
    def parse(cls, spec: str, seed: int | np.random.Generator | None = 0) -> WindEstimator:
        """Build from text such as ``"truth"``, ``"lagged(2.0)"``, ``"noisy(0.5)"``,
        ``"noisy(0.5,10)"`` (σ m/s, correlation time s), ``"horizontal+lagged(2)"``.
        ``seed`` seeds the noisy stages."""
        text = spec.replace(" ", "").lower()
        rng = as_generator(seed)  # one stream shared by all noisy stages
        if not text:
            raise ConfigError("empty wind estimate specification")
        est = cls.truth()
        for part in text.split("+"):
            name, _, rest = part.partition("(")
            args: list[float] = []
            if rest:
                if not rest.endswith(")"):
                    raise ConfigError(f"wind estimate {spec!r}: unbalanced parenthesis in {part!r}")
                try:
                    args = [float(a) for a in rest[:-1].split(",") if a]
                except ValueError as exc:
                    raise ConfigError(f"wind estimate {spec!r}: bad number in {part!r}") from exc
            if name == "truth" and not args:
                continue
            if name == "horizontal" and not args:
                est = est + cls.horizontal()
            elif name == "lagged" and len(args) == 1:
                est = est + cls.lagged(args[0])
            elif name == "noisy" and len(args) in (1, 2):
                est = est + cls.noisy(args[0], rng, args[1] if len(args) == 2 else 0.0)
            else:
                raise ConfigError(
                    f"wind estimate {spec!r}: cannot read {part!r} (expected truth, horizontal, "
                    f"lagged(tau_s), noisy(sigma_m_s[,tau_s]) joined by '+')")
        return est

    @property
    def kinds(self) -> tuple[str, ...]:
        """Stage kinds in application order (empty for truth)."""
        return tuple(s.kind for s in self._stages)

    def reset(self) -> None:
        for s in self._stages:
            s.reset()

    def estimate(self, t_s: float, true_wind_ned: np.ndarray, dt_s: float) -> np.ndarray:
        w = np.array(true_wind_ned, dtype=float)
        for s in self._stages:
            w = s.apply(w, dt_s)
        return w

    def __repr__(self) -> str:
        body = "+".join(s.describe() for s in self._stages) or "truth"
        return f"WindEstimator({body!r})"
