"""Time laws: arc length s (m) as a function of time t (s) along a path.

:class:`TimeLaw` maps t to s for a reference speed (m/s along the path, i.e. planned ground
speed in still air), constant or blended between speed knots.
"""

from __future__ import annotations

import numpy as np

from fwctl.errors import ConfigError

_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(8)


def _smootherstep(u):
    """h(u) = 6u⁵ − 15u⁴ + 10u³ and its first two derivatives (C² blend from 0 to 1)."""
    return (u**3 * (10 - 15 * u + 6 * u**2), 30 * u**2 * (1 - u) ** 2, 60 * u * (1 - u) * (1 - 2 * u))


class TimeLaw:
    """Arc length as a function of time, s(t) (m), for a reference speed along the path (m/s).

    ``TimeLaw(speed_m_s)`` is the constant-speed law s(t) = s0 + V t. With ``knots_s_m`` and
    one speed per knot, the speed V(s) blends between consecutive knots by a quintic
    smootherstep (so V, dV/ds and d²V/ds² are continuous and the reference acceleration and
    jerk are too); t(s) = ∫ ds / V(s) is tabulated by Gauss–Legendre quadrature and inverted
    by Newton. For a closed path pass ``period_m`` = path length: the speed profile repeats
    and s(t) keeps increasing (not wrapped). Past the last knot of an open profile the last
    speed holds.
    """

    def __init__(self, speed_m_s=None, *, s0_m: float = 0.0, knots_s_m=None, speeds_m_s=None,
                 period_m: float | None = None):
        self.s0_m = float(s0_m)
        if knots_s_m is None:
            v = float(speed_m_s if speed_m_s is not None else np.nan)
            if not (np.isfinite(v) and v > 0):
                raise ConfigError(f"reference speed must be positive and finite, got {speed_m_s!r}")
            self._knots = np.array([0.0])
            self._v = np.array([v])
        else:
            ks = np.asarray(knots_s_m, dtype=float).ravel()
            vs = np.asarray(speeds_m_s, dtype=float).ravel()
            if ks.shape != vs.shape or ks.size < 1:
                raise ConfigError("speed knots and speeds must have the same, non-zero length")
            if not (np.all(np.isfinite(ks)) and np.all(np.isfinite(vs)) and np.all(vs > 0)):
                raise ConfigError("speeds must be positive and finite at finite knots")
            if np.any(np.diff(ks) <= 0):
                raise ConfigError("speed knots must be strictly increasing in s")
            self._knots, self._v = ks, vs
        self.period_m = None if period_m is None else float(period_m)
        if self.period_m is not None:
            if not self.period_m > 0:
                raise ConfigError("period_m must be positive")
            if self._knots[0] < 0 or self._knots[-1] >= self.period_m:
                raise ConfigError("speed knots must lie in [0, period_m)")
            # close the profile: last knot blends into the first one, one period later
            self._knots = np.append(self._knots, self._knots[0] + self.period_m)
            self._v = np.append(self._v, self._v[0])
        self._build()

    @property
    def constant(self) -> bool:
        return self._knots.size == 1

    def _build(self) -> None:
        if self.constant:
            return
        a, b = self._knots[:-1], self._knots[1:]
        half = 0.5 * (b - a)
        nodes = (0.5 * (a + b))[:, None] + half[:, None] * _GL_NODES
        inv = 1.0 / self._speed_profile(nodes.ravel())[0].reshape(nodes.shape)
        self._t_knots = np.concatenate(([0.0], np.cumsum(half * (inv @ _GL_WEIGHTS))))

    def _speed_profile(self, s: np.ndarray):
        """V(s), dV/ds, d²V/ds² at s measured from the first knot's frame (m)."""
        if self.constant:
            v = np.full(s.shape, self._v[0])
            return v, np.zeros_like(v), np.zeros_like(v)
        ks, vs = self._knots, self._v
        if self.period_m is not None:
            s = ks[0] + np.mod(s - ks[0], self.period_m)
        i = np.clip(np.searchsorted(ks, s, side="right") - 1, 0, ks.size - 2)
        h = ks[i + 1] - ks[i]
        u = np.clip((s - ks[i]) / h, 0.0, 1.0)
        inside = (s >= ks[0]) & (s <= ks[-1]) if self.period_m is None else np.ones(s.shape, bool)
        f0, f1, f2 = _smootherstep(u)
        dv = vs[i + 1] - vs[i]
        v = vs[i] + dv * f0
        v1 = np.where(inside, dv * f1 / h, 0.0)
        v2 = np.where(inside, dv * f2 / h**2, 0.0)
        return v, v1, v2

    def _t_of_s(self, s: np.ndarray) -> np.ndarray:
        """Time (s) to reach s from the first knot (the profile's own origin)."""
        ks = self._knots
        laps = np.zeros_like(s)
        if self.period_m is not None:
            laps = np.floor((s - ks[0]) / self.period_m)
            s = s - laps * self.period_m
        before = s < ks[0]
        after = s > ks[-1]
        sc = np.clip(s, ks[0], ks[-1])
        i = np.clip(np.searchsorted(ks, sc, side="right") - 1, 0, ks.size - 2)
        a = ks[i]
        half = 0.5 * (sc - a)
        nodes = (0.5 * (a + sc))[:, None] + half[:, None] * _GL_NODES
        inv = 1.0 / self._speed_profile(nodes.ravel())[0].reshape(nodes.shape)
        t = self._t_knots[i] + half * (inv @ _GL_WEIGHTS)
        t = t + np.where(before, (s - ks[0]) / self._v[0], 0.0) + np.where(after, (s - ks[-1]) / self._v[-1], 0.0)
        if self.period_m is not None:
            t = t + laps * self._t_knots[-1]
        return t

    def _s_of_t_profile(self, tp: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`_t_of_s` (Newton, dt/ds = 1/V)."""
        ks = self._knots
        if self.period_m is not None:
            t_lap = self._t_knots[-1]
            laps = np.floor(tp / t_lap)
            tr = tp - laps * t_lap
        else:
            laps = np.zeros_like(tp)
            tr = tp
        s = np.interp(tr, self._t_knots, ks, left=np.nan, right=np.nan)
        s = np.where(tr < 0, ks[0] + tr * self._v[0], s)
        s = np.where(tr > self._t_knots[-1], ks[-1] + (tr - self._t_knots[-1]) * self._v[-1], s)
        for _ in range(8):
            err = self._t_of_s(s) - tr
            s = s - err * self._speed_profile(s)[0]
            if np.max(np.abs(err), initial=0.0) < 1e-12 * max(1.0, float(np.max(np.abs(tr), initial=0.0))):
                break
        if self.period_m is not None:
            s = s + laps * self.period_m
        return s

    def lap_time_s(self) -> float | None:
        """Time (s) for one period of a closed profile, None for an open one."""
        if self.period_m is None:
            return None
        return float(self._t_knots[-1]) if not self.constant else self.period_m / self._v[0]

    def t_of_s(self, s) -> np.ndarray:
        """Time (s) at which the reference reaches arc length s (m)."""
        s = np.asarray(s, dtype=float)
        if self.constant:
            return (s - self.s0_m) / self._v[0]
        flat = s.ravel()
        t = self._t_of_s(flat) - self._t_of_s(np.array([self.s0_m]))[0]
        return t.reshape(s.shape)

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(s, ds/dt, d²s/dt², d³s/dt³) at time t (s): m, m/s, m/s², m/s³."""
        t = np.asarray(t, dtype=float)
        if self.constant:
            v = self._v[0]
            return (self.s0_m + v * t, np.full(t.shape, v), np.zeros(t.shape), np.zeros(t.shape))
        flat = t.ravel()
        t_start = self._t_of_s(np.array([self.s0_m]))[0]
        s = self._s_of_t_profile(flat + t_start)
        v, v1, v2 = self._speed_profile(s)
        acc = v * v1
        jerk = v * (v1**2 + v * v2)
        return tuple(x.reshape(t.shape) for x in (s, v, acc, jerk))

    def s(self, t) -> np.ndarray:
        """Arc length (m) at time t (s)."""
        return self.evaluate(t)[0]

    def speed(self, t) -> np.ndarray:
        """Reference speed ds/dt (m/s) at time t (s)."""
        return self.evaluate(t)[1]
