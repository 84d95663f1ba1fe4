"""The plan: geometry, aircraft, airspeed and nominal wind, with its evaluable reference.

Frames and units: NED metres, seconds, radians. Wind is the velocity of the air mass in NED
("towards", as PX4 reports it). A :class:`Plan` is made by :func:`fwctl.plan.planner.make_plan`
and written to / read from an MCAP artifact by :mod:`fwctl.io.plan_artifact`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fwctl.aircraft import Aircraft
from fwctl.errors import ConfigError
from fwctl.plan.budget import sample_count
from fwctl.plan.dense import invert_dense
from fwctl.plan.feasibility import FeasibilityReport
from fwctl.plan.flatness import FlatInversion, ReferenceSample
from fwctl.plan.jets import SigmaFn
from fwctl.plan.path import BernsteinPath
from fwctl.plan.reference import reference_along, sample_columns
from fwctl.plan.time_law import TimeLaw

DEFAULT_SPACING_M = 2.0  # dense reference spacing along s


@dataclass
class Plan:
    """A planned reference: geometry, aircraft, airspeed, time law, nominal wind, feasibility.

    ``path`` — the BernsteinPath (NED m, including injected jumps); ``airspeed_m_s`` — the
    planned airspeed = ground speed in still air; ``time_law`` — s(t) of the nominal reference
    (``"time"`` sampling: constant speed); ``wind_ned_m_s`` — the wind the nominal reference is
    inverted for; ``source`` — how the geometry was made (shape and parameters or waypoints);
    ``feasibility`` — the report of :func:`fwctl.plan.planner.make_plan` (None until assessed);
    ``spacing_m`` — the dense reference's spacing along s; ``jit`` — compile the inversion.
    """

    path: BernsteinPath
    aircraft: Aircraft
    airspeed_m_s: float
    wind_ned_m_s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    feasibility: FeasibilityReport | None = None
    source: dict[str, str | float | bool | int] = field(default_factory=dict)
    spacing_m: float = DEFAULT_SPACING_M
    jit: bool = True
    _inversion: FlatInversion | None = field(default=None, repr=False)
    _dense: tuple[np.ndarray, ReferenceSample] | None = field(default=None, repr=False)
    _sigma_fn: SigmaFn | None = field(default=None, repr=False)

    def __post_init__(self):
        self.airspeed_m_s = float(self.airspeed_m_s)
        if not (math.isfinite(self.airspeed_m_s) and self.airspeed_m_s > 0):
            raise ConfigError(f"airspeed must be positive, got {self.airspeed_m_s!r} m/s")
        self.wind_ned_m_s = np.asarray(self.wind_ned_m_s, dtype=float).reshape(3)
        self.time_law = TimeLaw(self.airspeed_m_s, period_m=None)

    @property
    def length_m(self) -> float:
        return self.path.length_m

    @property
    def duration_s(self) -> float:
        """Flight time of one pass along the path (s) at the planned speed."""
        return self.length_m / self.airspeed_m_s

    @property
    def closed(self) -> bool:
        return self.path.closed

    @property
    def inversion(self) -> FlatInversion:
        if self._inversion is None:
            self._inversion = FlatInversion(self.aircraft, trim_airspeed_m_s=self.airspeed_m_s, jit=self.jit)
        return self._inversion

    def grid(self, ds_m: float | None = None) -> np.ndarray:
        """Uniform arc-length grid (m) of spacing ≤ ds_m; closed paths leave out s = L."""
        ds = self.spacing_m if ds_m is None else float(ds_m)
        if not ds > 0:
            raise ConfigError("sample spacing must be positive")
        L = self.length_m
        n = max(3, sample_count(L, ds, "reference"))
        return np.linspace(0.0, L, n, endpoint=False) if self.closed else np.linspace(0.0, L, n + 1)

    @property
    def sigma_fn(self) -> SigmaFn:
        """The path's fast σ(s) (:meth:`BernsteinPath.sigma_interpolant`, built once): what the
        per-step horizon evaluations use instead of the exact arc-length inversion."""
        if self._sigma_fn is None:
            self._sigma_fn = self.path.sigma_interpolant()
        return self._sigma_fn

    def dense(self, ds_m: float | None = None) -> tuple[np.ndarray, ReferenceSample]:
        """(s, ReferenceSample) of the nominal reference on the uniform grid (cached)."""
        s = self.grid(ds_m)
        if self._dense is not None and self._dense[0].shape == s.shape and np.allclose(self._dense[0], s):
            return self._dense
        ref, _ = invert_dense(self.inversion, self.path, s, airspeed_m_s=self.airspeed_m_s,
                              wind=self.wind_ned_m_s, sampling="time", periodic=self.closed)
        self._dense = (s, ref)
        return self._dense

    def sample(self, ds_m: float | None = None, *, dt_s: float | None = None) -> dict[str, np.ndarray]:
        """Dense nominal reference table: every field of :data:`~fwctl.plan.reference.REFERENCE_FIELDS` plus ``t_s``
        (s), spaced ``ds_m`` in arc length (default :attr:`spacing_m`) or ``dt_s`` in time; also
        ``x`` (n, 18), ``u`` (n, 4), ``omega_dot_rad_s2`` (n, 3), ``a_m_s2`` (n, 3)."""
        if dt_s is not None:
            ds_m = float(dt_s) * self.airspeed_m_s
        s, ref = self.dense(ds_m)
        out = {"t_s": self.time_law.t_of_s(s)}
        out.update(sample_columns(s, ref))
        out.update(x=ref.x, u=ref.u.copy(), omega_dot_rad_s2=ref.omega_dot.copy(), a_m_s2=ref.a.copy())
        return out

    def reference_at(self, s, wind=None, *, sampling: str = "wind-triangle",
                     guess: ReferenceSample | None = None) -> dict:
        """See :func:`reference_at`; ``wind`` defaults to the plan's nominal wind."""
        return reference_at(self, s, self.wind_ned_m_s if wind is None else wind, sampling=sampling, guess=guess)

    def summary(self) -> dict:
        """Length, duration, maxima and feasibility (JSON-safe)."""
        f = self.feasibility
        mx = f.maxima if f is not None else {}
        return {
            "aircraft": self.aircraft.name, "source": self.source, "length_m": self.length_m,
            "duration_s": self.duration_s, "airspeed_m_s": self.airspeed_m_s, "closed": self.closed,
            "wind_ned_m_s": self.wind_ned_m_s.tolist(),
            "wind_max_m_s": f.wind_max_m_s if f else 0.0,
            "max_bank_deg": mx.get("bank_max_deg"), "max_load_factor": mx.get("load_factor_max"),
            "max_alpha_deg": mx.get("alpha_max_deg"), "max_throttle": mx.get("throttle_max"),
            "feasible": bool(f.feasible) if f else None,
            "violations": [v.describe() for v in f.violations] if f else [],
            "replans": f.replans if f else 0,
        }


def reference_at(plan: Plan, s, wind=(0.0, 0.0, 0.0), *, sampling: str = "wind-triangle",
                 guess: ReferenceSample | None = None) -> dict:
    """The reference of ``plan`` at arc lengths ``s`` (m) for a constant ``wind`` (NED m/s),
    at the planned airspeed: see :func:`fwctl.plan.reference.reference_along`."""
    return reference_along(plan.inversion, plan.path, s, plan.airspeed_m_s, wind, sampling=sampling, guess=guess,
                           sigma_fn=plan.sigma_fn)
