"""Actuator dynamics of ``fwctl sim``: position limits, first-order lag and rate limits.

Channels are the aircraft inputs in the order of the input layout, (delta_t, delta_e, delta_a,
delta_r) by default: throttle in [0, 1], surface deflections in rad (Beard & McLain signs,
docs/conventions.md). They are addressed by name through the ``names`` tuple; per-channel settings may
be given either in ``names`` order or as a mapping name -> value.

One :meth:`ActuatorModel.step` over ``dt`` (s) does, per channel:

1. clamp the command to [lower, upper];
2. move toward the clamped command by the exact discretisation of the first-order lag
   τ·u̇ = u_c − u, i.e. u ← u + (1 − e^{−dt/τ}) (u_c − u) (τ = 0: u ← u_c), holding u_c over dt;
3. limit the change to rate_limit·dt (rate_limit in units per second; inf = no limit);
4. clamp again (a no-op unless ``reset`` was given an out-of-range value).

A channel with lower = upper (e.g. the rudder of a flying wing, 0 = 0) therefore stays there.
:meth:`ActuatorModel.for_aircraft` builds the model of an aircraft file (its limits, surface
and throttle time constants and rate limits): the one actuator model of every simulated flight.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from fwctl.aircraft import Aircraft
from fwctl.errors import ConfigError, SolverError
from fwctl.model.layout import INPUT

__all__ = ["ActuatorModel"]


def _per_channel(value, names: tuple[str, ...], what: str, default: float | None) -> np.ndarray:
    n = len(names)
    if isinstance(value, Mapping):
        unknown = set(value) - set(names)
        if unknown:
            raise ConfigError(f"actuator {what}: unknown channel(s) {sorted(unknown)} "
                              f"(channels are {list(names)})")
        missing = [k for k in names if k not in value]
        if missing and default is None:
            raise ConfigError(f"actuator {what}: no value for channel(s) {missing}")
        return np.array([float(value.get(k, default)) for k in names])
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise ConfigError(f"actuator {what}: expected {n} values for channels {list(names)}, "
                          f"got shape {arr.shape}")
    return arr.copy()


class ActuatorModel:
    """Limits, first-order lag and rate limits of the aircraft's actuators.

    Parameters
    ----------
    lower, upper : position limits per channel (throttle 1, surfaces rad); finite, lower <= upper.
    rate_limit : maximum |du/dt| per channel (units per second, > 0; ``inf`` = none). Default inf.
    time_constant_s : first-order lag τ per channel (s, >= 0; 0 = no lag). Default 0.
    names : channel names in vector order (default: :data:`fwctl.model.layout.INPUT` elements).

    Each argument is a sequence in ``names`` order, a scalar for all channels, or a mapping
    name -> value (for ``rate_limit`` and ``time_constant_s`` missing channels take the default).

    After construction the state is ``reset()``: every channel at 0 clamped to its limits.
    """

    def __init__(self, lower, upper, rate_limit=math.inf, time_constant_s=0.0,
                 names: Sequence[str] = INPUT.element_names):
        names = tuple(names)
        if len(set(names)) != len(names) or not names:
            raise ConfigError(f"actuator channel names must be unique and non-empty, got {names}")
        self.names = names
        self._index = {k: i for i, k in enumerate(names)}
        self.lower = _per_channel(lower, names, "lower limit", None)
        self.upper = _per_channel(upper, names, "upper limit", None)
        self.rate_limit = _per_channel(rate_limit, names, "rate limit", math.inf)
        self.time_constant_s = _per_channel(time_constant_s, names, "time constant", 0.0)
        if not (np.all(np.isfinite(self.lower)) and np.all(np.isfinite(self.upper))):
            raise ConfigError(f"actuator limits must be finite, got lower={self.lower.tolist()}, "
                              f"upper={self.upper.tolist()}")
        bad = [names[i] for i in np.flatnonzero(self.lower > self.upper)]
        if bad:
            raise ConfigError(f"actuator lower limit above upper limit for {bad}")
        bad = [names[i] for i in np.flatnonzero(~(self.rate_limit > 0.0))]
        if bad:
            raise ConfigError(f"actuator rate limit must be > 0 per second (inf for none) for {bad}")
        bad = [names[i] for i in np.flatnonzero(~(np.isfinite(self.time_constant_s)
                                                  & (self.time_constant_s >= 0.0)))]
        if bad:
            raise ConfigError(f"actuator time constant must be finite and >= 0 s for {bad}")
        for arr in (self.lower, self.upper, self.rate_limit, self.time_constant_s):
            arr.setflags(write=False)
        # hot-path state as Python floats (a 4-channel loop beats small-array numpy calls)
        self._n = len(names)
        self._lo = self.lower.tolist()
        self._hi = self.upper.tolist()
        self._rate = self.rate_limit.tolist()
        self._tau = self.time_constant_s.tolist()
        self._ul = [0.0] * self._n
        self._sat = [False] * self._n
        self._rl = [False] * self._n
        self._clamped = [0.0] * self._n  # the last command, clamped to the limits
        self._dt: float | None = None
        self._alpha: list[float] = []
        self._max_step: list[float] = []
        self.reset()

    @classmethod
    def for_aircraft(cls, aircraft: Aircraft) -> ActuatorModel:
        """The actuators of ``aircraft``: its input limits, ``throttle_time_constant_s`` and
        ``surface_time_constant_s`` (s), ``throttle_rate_max_per_s`` (1/s) and
        ``surface_rate_max_deg_s`` (deg/s, the same for every surface)."""
        act = aircraft.actuators
        surf_rate = math.radians(act.surface_rate_max_deg_s)
        return cls(aircraft.input_lower, aircraft.input_upper,
                   rate_limit=[act.throttle_rate_max_per_s, surf_rate, surf_rate, surf_rate],
                   time_constant_s=[act.throttle_time_constant_s] + [act.surface_time_constant_s] * 3)

    # -- naming --
    def index(self, name: str) -> int:
        """Position of channel ``name`` in the vectors."""
        try:
            return self._index[name]
        except KeyError:
            raise ConfigError(f"unknown actuator channel {name!r} (channels are {list(self.names)})") from None

    def vector(self, values: Mapping[str, float], default: float = 0.0) -> np.ndarray:
        """A vector in channel order from a mapping name -> value (missing: ``default``)."""
        return _per_channel(values, self.names, "vector", default)

    def as_dict(self, u: np.ndarray | None = None) -> dict[str, float]:
        """Mapping name -> value of ``u`` (default: the applied inputs)."""
        u = self._ul if u is None else u
        return {k: float(u[i]) for i, k in enumerate(self.names)}

    # -- state --
    def reset(self, u0=None) -> np.ndarray:
        """Set the applied inputs to ``u0`` (sequence or mapping; default 0), clamped to limits.
        Returns a copy of the applied inputs."""
        u = np.zeros(self._n) if u0 is None else _per_channel(u0, self.names, "initial value", 0.0)
        if not np.all(np.isfinite(u)):
            raise ConfigError(f"actuator initial value must be finite, got {u.tolist()}")
        self._ul[:] = np.clip(u, self.lower, self.upper).tolist()
        self._sat[:] = [False] * self._n
        self._rl[:] = [False] * self._n
        return np.array(self._ul)

    @property
    def applied(self) -> np.ndarray:
        """Inputs currently applied to the plant (copy), channel order."""
        return np.array(self._ul)

    @property
    def saturated(self) -> np.ndarray:
        """Per channel: was the last command outside [lower, upper] (so clamped)? (copy)"""
        return np.array(self._sat, dtype=bool)

    @property
    def rate_limited(self) -> np.ndarray:
        """Per channel: did the rate limit bind in the last step? (copy)"""
        return np.array(self._rl, dtype=bool)

    def step(self, u_cmd, dt_s: float) -> np.ndarray:
        """Advance by ``dt_s`` (s) under command ``u_cmd`` (channel order, or a mapping);
        returns the applied inputs (a new array)."""
        if isinstance(u_cmd, Mapping):
            cmd = _per_channel(u_cmd, self.names, "command", None).tolist()
        else:
            cmd = u_cmd.tolist() if isinstance(u_cmd, np.ndarray) else [float(x) for x in u_cmd]
        if len(cmd) != self._n:
            raise ConfigError(f"actuator command: expected {self._n} values for channels "
                              f"{list(self.names)}, got {len(cmd)}")
        if not dt_s >= 0.0:
            raise ConfigError(f"actuator step needs dt_s >= 0, got {dt_s!r}")
        if dt_s != self._dt:
            self._dt = dt_s
            self._alpha = [1.0 if tau == 0.0 else -math.expm1(-dt_s / tau) for tau in self._tau]
            self._max_step = [r * dt_s if dt_s > 0.0 else 0.0 for r in self._rate]
        sat = self._sat
        clamped = self._clamped
        for i, (c, lo, hi) in enumerate(zip(cmd, self._lo, self._hi)):
            if c != c:
                raise SolverError(f"actuator command for {self.names[i]} is NaN")
            if c < lo:
                c, sat[i] = lo, True
            elif c > hi:
                c, sat[i] = hi, True
            else:
                sat[i] = False
            clamped[i] = c
        self._advance(1)
        return np.array(self._ul)

    def fill(self, u_cmd, dt_s: float, out: np.ndarray) -> np.ndarray:
        """``out.shape[1]`` steps of ``dt_s`` (s) under the one command ``u_cmd``: column i of
        ``out`` (channels × steps) is the applied input after step i, as ``step`` called that many
        times gives it."""
        out[:, 0] = self.step(u_cmd, dt_s)  # checks and clamps the command once, sets the constants
        self._advance(out.shape[1] - 1, out[:, 1:])
        return out

    def _advance(self, n: int, out: np.ndarray | None = None) -> None:
        """n steps of the lag and rate limit towards the clamped command (``out[:, k]``: the
        applied inputs after step k)."""
        u, rl = self._ul, self._rl
        chans = tuple(zip(range(self._n), self._clamped, self._lo, self._hi, self._alpha, self._max_step))
        for k in range(n):
            for i, c, lo, hi, a, m in chans:
                d = a * (c - u[i])
                if d > m:
                    d, rl[i] = m, True
                elif d < -m:
                    d, rl[i] = -m, True
                else:
                    rl[i] = False
                v = u[i] + d
                u[i] = lo if v < lo else (hi if v > hi else v)
            if out is not None:
                out[:, k] = u

    def __repr__(self) -> str:
        return (f"ActuatorModel(names={self.names}, lower={self.lower.tolist()}, "
                f"upper={self.upper.tolist()}, rate_limit={self.rate_limit.tolist()}, "
                f"time_constant_s={self.time_constant_s.tolist()})")
