"""Manoeuvre signals for system identification: doublet, 3-2-1-1 and Schroeder-phased multisines.

Every signal is a callable ``signal(t_s) -> (4,)`` array of input OFFSETS in the input layout of
:mod:`fwctl.model.layout` (δt dimensionless, δe/δa/δr in rad, Beard & McLain signs) that is added
to a trim input. Signals compose with ``+`` (sum) and are zero outside their time window.

* :class:`Doublet` — +A for ``pulse_s`` then −A for ``pulse_s``.
* :class:`Maneuver3211` — +A, −A, +A, −A for 3, 2, 1, 1 units of ``unit_s`` (the classic 3-2-1-1).
* :class:`Multisine` — Σ_k A_k cos(2π f_k (t − t0) + φ_k) with Schroeder phases
  φ_k = −π k (k − 1) / K (low peak factor for a flat power spectrum).
* :func:`orthogonal_multisines` — one multisine per channel on interleaved harmonics of
  1/period (mutually orthogonal over a period: every channel can be excited at the same time
  and the regressors stay uncorrelated), as in Morelli's multi-axis designs.
* :func:`default_excitation` — the identification manoeuvre of ``fwctl sim --excite multisine``
  and of the synthetic identification flights, sized from the aircraft's control power;
  :func:`campaign_airspeeds` — the trim airspeeds an identification campaign flies it at.
* :class:`SampledExcitation` — a signal evaluated once on the control grid and looked up per
  step (what a closed loop of many thousand steps wants from a sum of dozens of manoeuvres).
* :class:`ThrottleSteps` — throttle up, back to trim, down, back to trim (speed and drag response).

The library of named manoeuvres (``fwctl sim --excite NAME[+NAME...]``, :data:`MANOEUVRES`):
:func:`identification_program` lays the named manoeuvres out one after the other, each axis in
turn, sized from the aircraft's control power and its modes at the trim airspeed, and returns
an :class:`ExcitationProgram`: the summed signal and the :class:`ManoeuvreWindow` of every
manoeuvre (name, channel, start, end, trim airspeed), which the flight records so that
identification can pick segments; :func:`schedule_program` flies a program at several trim
airspeeds in one flight (one segment per airspeed, a settling time after each change).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from fwctl.aircraft import Aircraft
from fwctl.errors import ConfigError
from fwctl.model.layout import INPUT

CHANNELS = INPUT.element_names  # ("delta_t", "delta_e", "delta_a", "delta_r")


def _channel_index(channel: str) -> int:
    if channel not in CHANNELS:
        raise ConfigError(f"unknown excitation channel {channel!r} (expected one of {', '.join(CHANNELS)})")
    return INPUT.index(channel)


class Excitation(ABC):
    """A manoeuvre signal: ``signal(t_s) -> (4,)`` input offsets; ``a + b`` sums two signals."""

    @property
    @abstractmethod
    def end_s(self) -> float:
        """Time (s) after which the signal is zero."""

    @abstractmethod
    def __call__(self, t_s: float) -> np.ndarray:
        """Offsets (4,) in the input layout at ``t_s`` (s)."""

    def sample(self, t_s: np.ndarray) -> np.ndarray:
        """Offsets at many times, shape (n, 4)."""
        return np.array([self(t) for t in np.asarray(t_s, dtype=float).ravel()]).reshape(-1, INPUT.size)

    def __add__(self, other: Excitation) -> Excitation:
        return SumExcitation((self, other))

    def on_grid(self, dt_s: float, n: int) -> SampledExcitation:
        """This signal evaluated once at t_k = k·``dt_s`` (s), k = 0 … n − 1 (:class:`SampledExcitation`)."""
        return SampledExcitation(dt_s, self.sample(np.arange(n) * dt_s), self.end_s)


class ChannelSignal(Excitation):
    """A signal on one input channel (its ``channel`` attribute): subclasses give ``value``."""

    channel: str

    @abstractmethod
    def value(self, t_s: float) -> float:
        """The scalar signal on ``channel`` at ``t_s`` (s)."""

    def __call__(self, t_s: float) -> np.ndarray:
        out = np.zeros(INPUT.size)
        out[_channel_index(self.channel)] = self.value(float(t_s))
        return out

    def values(self, t_s: np.ndarray) -> np.ndarray:
        """The scalar signal at many times (n,); subclasses may vectorise it."""
        return np.array([self.value(float(t)) for t in np.asarray(t_s, dtype=float).ravel()])

    def sample(self, t_s: np.ndarray) -> np.ndarray:
        t = np.asarray(t_s, dtype=float).ravel()
        out = np.zeros((len(t), INPUT.size))
        out[:, _channel_index(self.channel)] = self.values(t)
        return out


class SumExcitation(Excitation):
    """The sum of several signals (any channels)."""

    def __init__(self, parts: Sequence[Excitation]):
        flat: list[Excitation] = []
        for p in parts:
            flat.extend(p.parts if isinstance(p, SumExcitation) else [p])
        self.parts = tuple(flat)

    @property
    def end_s(self) -> float:
        return max((p.end_s for p in self.parts), default=0.0)

    def __call__(self, t_s: float) -> np.ndarray:
        out = np.zeros(INPUT.size)
        for p in self.parts:
            out += p(t_s)
        return out

    def sample(self, t_s: np.ndarray) -> np.ndarray:
        out = np.zeros((np.asarray(t_s).size, INPUT.size))
        for p in self.parts:
            out += p.sample(t_s)
        return out


@dataclass(frozen=True, eq=False)
class Doublet(ChannelSignal):
    """+amplitude for ``pulse_s`` seconds from ``start_s``, then −amplitude for ``pulse_s``."""

    channel: str
    amplitude: float
    start_s: float
    pulse_s: float

    def __post_init__(self) -> None:
        _channel_index(self.channel)
        if self.pulse_s <= 0:
            raise ConfigError(f"doublet pulse must be > 0 s, got {self.pulse_s}")

    @property
    def end_s(self) -> float:
        return self.start_s + 2 * self.pulse_s

    def value(self, t_s: float) -> float:
        tau = t_s - self.start_s
        if tau < 0 or tau >= 2 * self.pulse_s:
            return 0.0
        return self.amplitude if tau < self.pulse_s else -self.amplitude

    def values(self, t_s: np.ndarray) -> np.ndarray:
        tau = np.asarray(t_s, dtype=float) - self.start_s
        return np.where((tau < 0) | (tau >= 2 * self.pulse_s), 0.0,
                        np.where(tau < self.pulse_s, self.amplitude, -self.amplitude))


@dataclass(frozen=True, eq=False)
class Maneuver3211(ChannelSignal):
    """3-2-1-1: +A for 3 units, −A for 2, +A for 1, −A for 1 (unit ``unit_s`` seconds)."""

    channel: str
    amplitude: float
    start_s: float
    unit_s: float

    def __post_init__(self) -> None:
        _channel_index(self.channel)
        if self.unit_s <= 0:
            raise ConfigError(f"3-2-1-1 unit must be > 0 s, got {self.unit_s}")

    @property
    def end_s(self) -> float:
        return self.start_s + 7 * self.unit_s

    def value(self, t_s: float) -> float:
        k = (t_s - self.start_s) / self.unit_s
        if k < 0 or k >= 7:
            return 0.0
        if k < 3:
            return self.amplitude
        if k < 5:
            return -self.amplitude
        if k < 6:
            return self.amplitude
        return -self.amplitude

    def values(self, t_s: np.ndarray) -> np.ndarray:
        k = (np.asarray(t_s, dtype=float) - self.start_s) / self.unit_s
        a = self.amplitude
        return np.select([k < 0, k < 3, k < 5, k < 6, k < 7], [0.0, a, -a, a, -a], 0.0)


@dataclass(frozen=True, eq=False)
class Multisine(ChannelSignal):
    """Σ_k A_k cos(2π f_k (t − start) + φ_k) on one channel over [start, start + duration).

    ``phases`` default to Schroeder's φ_k = −π k (k − 1) / K. With frequencies that are
    harmonics of 1/duration the signal is periodic and has zero mean over the window.
    """

    channel: str
    frequencies_hz: tuple[float, ...]
    amplitudes: tuple[float, ...]
    start_s: float
    duration_s: float
    phases: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        _channel_index(self.channel)
        if len(self.frequencies_hz) == 0 or len(self.amplitudes) != len(self.frequencies_hz):
            raise ConfigError("multisine needs as many amplitudes as frequencies (at least one)")
        if self.duration_s <= 0:
            raise ConfigError(f"multisine duration must be > 0 s, got {self.duration_s}")
        if self.phases and len(self.phases) != len(self.frequencies_hz):
            raise ConfigError("multisine phases must match the frequencies")
        if not self.phases:
            k = np.arange(1, len(self.frequencies_hz) + 1)
            object.__setattr__(self, "phases", tuple((-math.pi * k * (k - 1) / len(k)).tolist()))
        object.__setattr__(self, "_f", 2 * math.pi * np.asarray(self.frequencies_hz, dtype=float))
        object.__setattr__(self, "_a", np.asarray(self.amplitudes, dtype=float))
        object.__setattr__(self, "_p", np.asarray(self.phases, dtype=float))

    @property
    def end_s(self) -> float:
        return self.start_s + self.duration_s

    def value(self, t_s: float) -> float:
        tau = t_s - self.start_s
        if tau < 0 or tau >= self.duration_s:
            return 0.0
        return float(np.dot(self._a, np.cos(self._f * tau + self._p)))

    def values(self, t_s: np.ndarray) -> np.ndarray:
        tau = np.asarray(t_s, dtype=float) - self.start_s
        out = np.zeros(len(tau))
        on = (tau >= 0) & (tau < self.duration_s)
        out[on] = np.cos(np.outer(tau[on], self._f) + self._p) @ self._a
        return out

    @property
    def peak_factor(self) -> float:
        """max|x| / (√2 rms) over one window (1 for a single sine)."""
        t = np.linspace(0.0, self.duration_s, 4000, endpoint=False)
        x = np.array([self.value(self.start_s + s) for s in t])
        return float(np.max(np.abs(x)) / (math.sqrt(2.0) * np.sqrt(np.mean(x**2))))


def orthogonal_multisines(channels: dict[str, float], *, start_s: float, period_s: float,
                          repeats: int = 1, f_min_hz: float = 0.1, f_max_hz: float = 1.5) -> Excitation:
    """One Schroeder multisine per channel on interleaved harmonics k/period_s in [f_min, f_max].

    ``channels`` maps a channel name to its peak amplitude (rad, or throttle fraction); each
    channel gets every n-th harmonic (n = number of channels), so the signals are mutually
    orthogonal over a period. Amplitudes are scaled so that the peak of each channel's sum is
    about the given value. The window is ``repeats`` periods long.
    """
    names = list(channels)
    if not names:
        raise ConfigError("orthogonal_multisines needs at least one channel")
    k_lo = max(1, math.ceil(f_min_hz * period_s))
    k_hi = math.floor(f_max_hz * period_s)
    harmonics = list(range(k_lo, k_hi + 1))
    if len(harmonics) < len(names):
        raise ConfigError(f"band {f_min_hz}..{f_max_hz} Hz over a {period_s} s period has only "
                          f"{len(harmonics)} harmonics for {len(names)} channels")
    parts: list[Excitation] = []
    for j, name in enumerate(names):
        ks = harmonics[j::len(names)]
        freqs = tuple(k / period_s for k in ks)
        unit = Multisine(name, freqs, tuple([1.0] * len(ks)), start_s, period_s * repeats)
        t = np.linspace(0.0, period_s, 2000, endpoint=False)
        peak = max(abs(unit.value(start_s + s)) for s in t)
        amp = channels[name] / peak
        parts.append(Multisine(name, freqs, tuple([amp] * len(ks)), start_s, period_s * repeats))
    return SumExcitation(parts)


class SampledExcitation(Excitation):
    """A signal tabulated on a uniform grid t_k = k·``dt_s`` (s): ``values`` (n, 4) offsets in the
    input layout. A call at time t returns the row of the nearest grid time (zero beyond the
    table), so it reproduces the signal exactly on the grid it was sampled on (a closed loop's
    control instants) and holds it between grid points."""

    def __init__(self, dt_s: float, values: np.ndarray, end_s: float):
        if not dt_s > 0:
            raise ConfigError(f"sampled excitation needs a grid step > 0 s, got {dt_s!r}")
        self.dt_s = float(dt_s)
        self.values = np.asarray(values, dtype=float).reshape(-1, INPUT.size)
        self._end_s = float(end_s)
        self._zero = np.zeros(INPUT.size)

    @property
    def end_s(self) -> float:
        return self._end_s

    def __call__(self, t_s: float) -> np.ndarray:
        k = int(round(t_s / self.dt_s))
        if 0 <= k < len(self.values):
            return self.values[k].copy()
        return self._zero.copy()


def default_excitation(aircraft: Aircraft, duration_s: float, *, amplitude_scale: float = 1.0,
                       start_s: float = 2.0, high_band_ratio: float = 0.8,
                       high_band_max_hz: float = 3.2, high_band_step: int = 3) -> Excitation:
    """Multi-axis excitation for ``duration_s`` seconds: orthogonal Schroeder multisines on
    elevator, aileron, rudder (if present) and throttle in 0.15–1.6 Hz (30 s period, repeated),
    an elevator-only multisine on every third harmonic from 1.6 to ``high_band_max_hz`` (3.2 Hz;
    peak ``high_band_ratio`` × the elevator's; the identification uses the lines up to 2.5 Hz),
    plus 3-2-1-1 manoeuvres on every surface every 10 s for broadband content.

    Peak amplitudes scale with the aircraft's control power so that α/β swing by a few degrees.
    """
    a = aircraft.aero
    # peak deflection that moves the trim alpha by ~2.5 deg (elevator) and gives ~40 deg/s roll rate
    # (at least 3 deg: with weak static stability the pitch feedback, not C_m_alpha, sets the α swing)
    de = min(max(math.radians(4.0) * abs(a.C_m_alpha) / max(abs(a.C_m_delta_e), 1e-6), math.radians(3.0)),
             math.radians(8.0))
    da = min(math.radians(3.5) * abs(a.C_l_p) / max(abs(a.C_l_delta_a), 1e-6), math.radians(10.0))
    dr = min(math.radians(5.0) * abs(a.C_n_beta) / max(abs(a.C_n_delta_r), 1e-6), math.radians(12.0)) \
        if aircraft.has_rudder and a.C_n_delta_r != 0 else 0.0
    chans = {"delta_e": de, "delta_a": da, "delta_t": 0.12}
    if dr > 0:
        chans["delta_r"] = dr
    chans = {k: v * amplitude_scale for k, v in chans.items()}
    period = 30.0
    reps = max(1, int((duration_s - start_s) // period))
    f_max = 1.6
    sig = orthogonal_multisines(chans, start_s=start_s, period_s=period, repeats=reps,
                                f_min_hz=0.15, f_max_hz=f_max)
    # elevator alone on every third harmonic above the shared band (up to 3.2 Hz): there the α
    # response rolls off while q̂ and δe do not, which separates C_L_delta_e, C_m_q and C_m_delta_e
    # from the α terms; still orthogonal to the other channels (no shared harmonic)
    ks = tuple(range(math.floor(f_max * period) + 2, math.floor(high_band_max_hz * period) + 1, high_band_step))
    hi = Multisine("delta_e", tuple(k / period for k in ks), tuple([1.0] * len(ks)), start_s, period * reps)
    grid = np.linspace(0.0, period, 6000, endpoint=False)
    peak = max(abs(hi.value(start_s + s)) for s in grid)
    amp = high_band_ratio * chans["delta_e"] / peak
    sig = sig + Multisine("delta_e", hi.frequencies_hz, tuple([amp] * len(ks)), start_s, period * reps)
    t = start_s + 1.0
    k = 0
    surfaces = [c for c in ("delta_e", "delta_a", "delta_r") if c in chans]
    while t + 3.0 < duration_s:
        c = surfaces[k % len(surfaces)]
        sig = sig + Maneuver3211(c, 0.6 * chans[c], t, 0.25 if c == "delta_e" else 0.4)
        t += 10.0
        k += 1
    return sig


def campaign_airspeeds(aircraft: Aircraft, n: int = 3) -> tuple[float, ...]:
    """``n`` trim airspeeds for an identification campaign (m/s, rounded to 0.5), evenly spaced
    from halfway between the minimum and cruise to 60 % of the way from cruise to the maximum
    (cruise among them when ``n`` is odd)."""
    env = aircraft.envelope
    vc = env.cruise_airspeed_m_s or 0.5 * (env.airspeed_min_m_s + env.airspeed_max_m_s)
    lo = vc - 0.5 * (vc - env.airspeed_min_m_s)
    hi = vc + 0.6 * (env.airspeed_max_m_s - vc)
    if n <= 1:
        return (vc,)
    half = (n - 1) / 2
    speeds = [vc + (lo - vc) * (half - i) / half if i < half else vc + (hi - vc) * (i - half) / half
              for i in range(n)]
    return tuple(round(2 * v) / 2 for v in speeds)


@dataclass(frozen=True, eq=False)
class ThrottleSteps(ChannelSignal):
    """Throttle steps about trim: +``amplitude`` for ``step_s`` from ``start_s``, 0 for
    ``step_s``, −``amplitude`` for ``step_s``, 0 after (the speed/drag and thrust response;
    PX4's and the flight-test literature's throttle steps). Channel ``delta_t``."""

    amplitude: float
    start_s: float
    step_s: float
    channel: str = "delta_t"

    def __post_init__(self) -> None:
        _channel_index(self.channel)
        if self.step_s <= 0:
            raise ConfigError(f"throttle step must be > 0 s, got {self.step_s}")

    @property
    def end_s(self) -> float:
        return self.start_s + 4 * self.step_s

    def value(self, t_s: float) -> float:
        k = (t_s - self.start_s) / self.step_s
        if 0 <= k < 1:
            return self.amplitude
        if 2 <= k < 3:
            return -self.amplitude
        return 0.0

    def values(self, t_s: np.ndarray) -> np.ndarray:
        k = (np.asarray(t_s, dtype=float) - self.start_s) / self.step_s
        return np.select([(k >= 0) & (k < 1), (k >= 2) & (k < 3)], [self.amplitude, -self.amplitude], 0.0)


# --- the library of named manoeuvres ----------------------------------------------------------

MANOEUVRES = ("doublet", "3211", "multisine", "throttle-steps", "sequence")
"""Names ``fwctl sim --excite`` accepts (joined by ``+`` to fly several in turn; ``none``: no
excitation). ``doublet``, ``3211``: one per surface axis in turn (elevator, aileron, rudder);
``multisine``: the multi-axis orthogonal multisines of :func:`default_excitation` over the whole
flight (alone) or, inside a program of several names, one Schroeder multisine per axis in turn;
``throttle-steps``: :class:`ThrottleSteps`; ``sequence``: the standard identification sequence,
each axis in turn doublet, 3-2-1-1, multisine, then the throttle steps."""

SURFACE_AXES = ("delta_e", "delta_a", "delta_r")
"""The order in which the surface axes are excited (pitch, roll, yaw)."""


@dataclass(frozen=True)
class ManoeuvreWindow:
    """One manoeuvre of a program: ``name`` (a :data:`MANOEUVRES` element), ``channel`` (input
    layout name), ``start_s``/``end_s`` (s, flight time), ``amplitude`` (rad, or throttle
    fraction) and the trim airspeed it is flown at (m/s, None when not scheduled)."""

    name: str
    channel: str
    start_s: float
    end_s: float
    amplitude: float
    airspeed_m_s: float | None = None

    def as_dict(self) -> dict:
        return {"name": self.name, "channel": self.channel, "start_s": round(self.start_s, 4),
                "end_s": round(self.end_s, 4), "amplitude": self.amplitude, "airspeed_m_s": self.airspeed_m_s}

    def text(self) -> str:
        """The flight-log line of this window (``excite: NAME CHANNEL t0-t1 s ...``)."""
        at = f" at {self.airspeed_m_s:g} m/s" if self.airspeed_m_s is not None else ""
        return (f"excite: {self.name} {self.channel} {self.start_s:.2f}-{self.end_s:.2f} s "
                f"amplitude {self.amplitude:.4g}{at}")


@dataclass(frozen=True)
class ExcitationProgram:
    """A composed excitation: the summed ``signal`` (an :class:`Excitation`), its manoeuvre
    ``windows`` in time order, and the trim-airspeed ``segments`` [(start_s, airspeed_m_s)]
    (empty when the flight keeps one airspeed); ``spans_flight``: the signal fills the whole
    flight it was made for (the multi-axis multisine) instead of ending at ``end_s``."""

    signal: Excitation
    windows: tuple[ManoeuvreWindow, ...]
    segments: tuple[tuple[float, float], ...] = ()
    spans_flight: bool = False

    @property
    def end_s(self) -> float:
        return max([self.signal.end_s] + [w.end_s for w in self.windows])


def parse_excitation(spec: str | None) -> tuple[str, ...]:
    """The manoeuvre names of ``--excite`` (``none`` or names of :data:`MANOEUVRES` joined by
    ``+``); ConfigError naming the unknown one."""
    if spec is None or spec.strip().lower() in ("", "none"):
        return ()
    names = tuple(n.strip().lower() for n in spec.split("+"))
    for n in names:
        if n not in MANOEUVRES:
            raise ConfigError(f"unknown manoeuvre {n!r} in --excite {spec!r} (known: none, {', '.join(MANOEUVRES)}; "
                              "join names with '+')")
    return names


def surface_amplitudes(aircraft: Aircraft, amplitude_scale: float = 1.0) -> dict[str, float]:
    """Peak deflections (rad) per surface axis, sized from the control power as
    :func:`default_excitation` sizes them: an elevator that moves α by a few degrees, an aileron
    giving ~40 °/s of roll rate, a rudder giving a few degrees of sideslip (absent rudder: not
    listed), times ``amplitude_scale``."""
    a = aircraft.aero
    de = min(max(math.radians(4.0) * abs(a.C_m_alpha) / max(abs(a.C_m_delta_e), 1e-6), math.radians(3.0)),
             math.radians(8.0))
    da = min(math.radians(3.5) * abs(a.C_l_p) / max(abs(a.C_l_delta_a), 1e-6), math.radians(10.0))
    out = {"delta_e": de, "delta_a": da}
    if aircraft.has_rudder and a.C_n_delta_r != 0:
        out["delta_r"] = min(math.radians(5.0) * abs(a.C_n_beta) / max(abs(a.C_n_delta_r), 1e-6), math.radians(12.0))
    return {k: v * amplitude_scale for k, v in out.items()}


def mode_pulse_widths(aircraft: Aircraft, airspeed_m_s: float) -> dict[str, float]:
    """Doublet pulse width (s) per surface axis, placing the doublet's spectral peak
    (ω ≈ 2.3/Δt, Jategaonkar, *Flight Vehicle System Identification*, 2nd ed., §2.5) on the mode
    the axis excites at ``airspeed_m_s``: the short period ω ≈ √(−C_mα q̄ S c / J_y), the roll
    subsidence λ = −C_lp q̄ S b² / (2 V J_x) and the Dutch roll ω ≈ √(C_nβ q̄ S b / J_z); clipped
    to 0.3–2 s (elevator), 0.5–2 s (aileron) and 0.5–2.5 s (rudder)."""
    a, g, m = aircraft.aero, aircraft.geometry, aircraft.mass
    V = max(float(airspeed_m_s), 1.0)
    qbar = 0.5 * aircraft.environment.rho_kg_m3 * V * V
    S, b, c = g.wing_area_m2, g.span_m, g.chord_m
    w_sp = math.sqrt(max(-a.C_m_alpha * qbar * S * c / m.Jy_kg_m2, 1e-6))
    lam_r = max(-a.C_l_p * qbar * S * b * b / (2 * V * m.Jx_kg_m2), 1e-6)
    w_dr = math.sqrt(max(a.C_n_beta * qbar * S * b / m.Jz_kg_m2, 1e-6))
    return {"delta_e": min(max(2.3 / w_sp, 0.3), 2.0), "delta_a": min(max(2.3 / lam_r, 0.5), 2.0),
            "delta_r": min(max(2.3 / w_dr, 0.5), 2.5)}


def _axis_multisine(channel: str, amplitude: float, start_s: float, period_s: float, repeats: int,
                    f_min_hz: float, f_max_hz: float) -> Multisine:
    """A Schroeder multisine on one channel over harmonics k/period in [f_min, f_max], scaled to
    the peak ``amplitude``."""
    ks = range(max(1, math.ceil(f_min_hz * period_s)), math.floor(f_max_hz * period_s) + 1)
    freqs = tuple(k / period_s for k in ks)
    if not freqs:
        raise ConfigError(f"no harmonic of 1/{period_s} s between {f_min_hz} and {f_max_hz} Hz")
    unit = Multisine(channel, freqs, tuple([1.0] * len(freqs)), start_s, period_s * repeats)
    grid = np.linspace(0.0, period_s, 4000, endpoint=False)
    peak = float(np.max(np.abs(unit.values(start_s + grid))))
    return Multisine(channel, freqs, tuple([amplitude / peak] * len(freqs)), start_s, period_s * repeats)


def identification_program(names: Sequence[str], aircraft: Aircraft, *, start_s: float = 5.0,
                           airspeed_m_s: float | None = None, amplitude_scale: float = 1.0,
                           gap_s: float = 4.0, multisine_period_s: float = 10.0, multisine_repeats: int = 2,
                           multisine_band_hz: tuple[float, float] = (0.1, 2.0), throttle_step: float = 0.15,
                           throttle_step_s: float = 6.0, duration_s: float | None = None) -> ExcitationProgram:
    """The named manoeuvres (:data:`MANOEUVRES`) flown one after the other from ``start_s`` (s),
    ``gap_s`` of hands-off flight after each (the response decays, the controller re-trims).

    Amplitudes: :func:`surface_amplitudes` (``amplitude_scale``); doublet pulses from the modes
    at the trim airspeed (:func:`mode_pulse_widths`; default cruise), 3-2-1-1 unit = 0.6 × the
    doublet pulse (its wider band reaches the same mode from above and below); per-axis
    multisines of ``multisine_repeats`` periods of ``multisine_period_s`` on the harmonics in
    ``multisine_band_hz``; throttle steps of ±``throttle_step`` (clipped to the throttle range
    left at trim by the actuators, done by the loop) lasting ``throttle_step_s`` each.
    ``multisine`` alone with ``duration_s`` given is :func:`default_excitation` over the flight,
    as ``fwctl sim --excite multisine`` has always flown it (without: per-axis multisines).
    """
    names = tuple(names)
    if not names:
        raise ConfigError("an excitation program needs at least one manoeuvre")
    env = aircraft.envelope
    V = airspeed_m_s or env.cruise_airspeed_m_s or 0.5 * (env.airspeed_min_m_s + env.airspeed_max_m_s)
    amp = surface_amplitudes(aircraft, amplitude_scale)
    if names == ("multisine",) and duration_s is not None:
        sig = default_excitation(aircraft, duration_s, amplitude_scale=amplitude_scale)
        return ExcitationProgram(sig, (ManoeuvreWindow("multisine", "all", 2.0, sig.end_s, amplitude_scale, None),),
                                 spans_flight=True)
    widths = mode_pulse_widths(aircraft, V)
    axes = [c for c in SURFACE_AXES if c in amp]
    expanded: list[tuple[str, str]] = []
    for n in names:
        if n == "sequence":
            for c in axes:
                expanded += [("doublet", c), ("3211", c), ("multisine", c)]
            expanded.append(("throttle-steps", "delta_t"))
        elif n == "throttle-steps":
            expanded.append((n, "delta_t"))
        else:
            expanded += [(n, c) for c in axes]
    parts: list[Excitation] = []
    windows: list[ManoeuvreWindow] = []
    t = float(start_s)
    for name, ch in expanded:
        if name == "doublet":
            sig = Doublet(ch, amp[ch], t, widths[ch])
            a_ch = amp[ch]
        elif name == "3211":
            sig = Maneuver3211(ch, 0.7 * amp[ch], t, 0.6 * widths[ch])
            a_ch = 0.7 * amp[ch]
        elif name == "multisine":
            sig = _axis_multisine(ch, amp[ch], t, multisine_period_s, multisine_repeats, *multisine_band_hz)
            a_ch = amp[ch]
        else:
            sig = ThrottleSteps(throttle_step * amplitude_scale, t, throttle_step_s)
            a_ch = throttle_step * amplitude_scale
        parts.append(sig)
        windows.append(ManoeuvreWindow(name, ch, t, sig.end_s, float(a_ch), float(V) if airspeed_m_s else None))
        t = sig.end_s + gap_s
    return ExcitationProgram(SumExcitation(parts), tuple(windows))


def schedule_program(names: Sequence[str], aircraft: Aircraft, airspeeds_m_s: Sequence[float], *,
                     start_s: float = 5.0, settle_s: float = 15.0, amplitude_scale: float = 1.0,
                     **options) -> ExcitationProgram:
    """The program of :func:`identification_program` flown at each trim airspeed in turn, in one
    flight: segment i starts at the end of segment i − 1 (the first at 0 s), changes the trim
    airspeed to ``airspeeds_m_s[i]``, waits ``settle_s`` (``start_s`` for the first) and flies
    the manoeuvres, sized for that airspeed; the deflections are scaled by min(1, (V_cruise/V)²),
    as :func:`sysid.synthetic.fly_campaign` does, so the load factor above cruise stays that of
    cruise. ``segments`` lists (start_s, airspeed_m_s) of every segment."""
    speeds = [float(v) for v in airspeeds_m_s]
    if not speeds:
        raise ConfigError("--excite-airspeeds needs at least one airspeed")
    env = aircraft.envelope
    for v in speeds:
        if not (math.isfinite(v) and env.airspeed_min_m_s <= v <= env.airspeed_max_m_s):
            raise ConfigError(f"excitation airspeed {v:g} m/s outside the envelope of {aircraft.name} "
                              f"({env.airspeed_min_m_s:g}-{env.airspeed_max_m_s:g} m/s)")
    vc = env.cruise_airspeed_m_s or speeds[len(speeds) // 2]
    parts, windows, segments = [], [], []
    t0 = 0.0
    for i, v in enumerate(speeds):
        scale = amplitude_scale * min(1.0, (vc / v) ** 2)
        prog = identification_program(names, aircraft, start_s=t0 + (start_s if i == 0 else settle_s),
                                      airspeed_m_s=v, amplitude_scale=scale, **options)
        segments.append((t0, v))
        parts.append(prog.signal)
        windows.extend(prog.windows)
        t0 = prog.end_s + options.get("gap_s", 4.0)
    return ExcitationProgram(SumExcitation(parts), tuple(windows), tuple(segments))
