"""Reference sampling for the NMPC horizon (seed "Wind-aware Sampling", DESIGN §8).

The reference advances along the plan's arc length s. ``progress = "integrate"`` (default)
integrates the progress speed (a virtual target moving along the path); ``"project"`` puts s₀ at
the aircraft's nearest path point. Horizon nodes are s_k = s₀ + Σ V_s Δt.

Strategies (V_ref = planned airspeed = ground speed in still air, t = path tangent, w = wind):

* ``time`` — the paper's baseline without sampling: progress V_ref, and the still-air reference.
* ``wind-aware`` — the paper: V_s = V_ref + w·t; only the reference *velocity* changes
  (v_ref = V_s t); the attitude keeps its no-wind value, so a crab is penalised as attitude
  error, faithfully to the paper. Assumes |w| < V_ref.
* ``wind-triangle`` — exact airspeed-preserving ground speed with crab,
  V_g = w·t + sqrt(V_ref² − |w_⊥|²), and the full reference re-inverted with the current wind.

A wind at least as strong as the reference airspeed is refused (:class:`InfeasibleError`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fwctl.control.nmpc import Horizon
from fwctl.errors import ConfigError, InfeasibleError
from fwctl.model.trim import trim

STRATEGIES = ("time", "wind-aware", "wind-triangle")
PROGRESS_MODES = ("integrate", "project")


@dataclass
class SampledHorizon:
    horizon: Horizon
    s_nodes: np.ndarray
    progress_speed_m_s: float
    reference: dict  # REFERENCE_FIELDS columns at the nodes (node 0 is "now")


class ReferenceSampler:
    """Samples a :class:`fwctl.plan.planner.Plan` for the NMPC horizon at each control step."""

    def __init__(self, plan, strategy: str, *, horizon_steps: int, dt_s: float, progress: str = "integrate",
                 u_ref: str = "reference", s0_m: float = 0.0):
        if strategy not in STRATEGIES:
            raise ConfigError(f"unknown sampling strategy {strategy!r} (known: {', '.join(STRATEGIES)})")
        if progress not in PROGRESS_MODES:
            raise ConfigError(f"unknown progress mode {progress!r} (known: {', '.join(PROGRESS_MODES)})")
        self.plan = plan
        self.strategy = strategy
        self.N = horizon_steps
        self.dt = dt_s
        self.progress = progress
        self.s = float(s0_m)
        self.V = plan.airspeed_m_s
        self._guess = None
        self._s_prev = self.s - 1e-9
        self._jumps = sorted(float(j[0]) for j in getattr(plan.path, "jumps", ()))
        self._trim_u = None
        if u_ref == "trim":
            self._trim_u = trim(plan.aircraft, self.V).u
        elif u_ref != "reference":
            raise ConfigError(f"u_ref must be 'reference' or 'trim', got {u_ref!r}")

    def check_wind(self, wind: np.ndarray) -> None:
        w = np.asarray(wind, dtype=float)
        if np.linalg.norm(w[:2]) >= self.V or np.linalg.norm(w) >= self.V:
            raise InfeasibleError(f"wind {np.linalg.norm(w):.1f} m/s is not weaker than the reference airspeed "
                                  f"{self.V:g} m/s: the aircraft cannot make progress along the path")

    def _progress_speed(self, s: np.ndarray, wind: np.ndarray) -> np.ndarray:
        """Progress speed (m/s) at arc lengths s (vectorised)."""
        s = np.atleast_1d(s)
        if self.strategy == "time":
            return np.full(s.shape, self.V)
        t = self.plan.path.tangent(s)
        w_par = t @ wind
        if self.strategy == "wind-aware":
            return self.V + w_par
        w_perp2 = float(wind @ wind) - w_par**2
        q = self.V**2 - w_perp2
        if np.any(q <= 0):
            raise InfeasibleError(f"crosswind {math.sqrt(max(w_perp2.max(), 0.0)):.1f} m/s reaches the airspeed "
                                  f"{self.V:g} m/s: no wind triangle")
        vg = w_par + np.sqrt(q)
        if np.any(vg <= 0):
            raise InfeasibleError(f"headwind leaves no ground speed at airspeed {self.V:g} m/s")
        return vg

    def _nodes(self, s0: float, wind: np.ndarray) -> tuple[np.ndarray, float]:
        """Horizon arc lengths: s_{k+1} = s_k + V_s(s_k) Δt, by two vectorised fixed-point passes."""
        k = np.arange(self.N + 1)
        if self.strategy == "time":
            return s0 + k * self.V * self.dt, self.V
        s = s0 + k * self.V * self.dt
        for _ in range(2):
            v = self._progress_speed(s, wind)
            s = s0 + np.concatenate(([0.0], np.cumsum(v[:-1]) * self.dt))
        return s, float(v[0])

    def horizon(self, t_s: float, x_est: np.ndarray, wind_est: np.ndarray, *, advance_s: float) -> SampledHorizon:
        """The reference for the step at time t_s; afterwards s advances by ``advance_s`` seconds."""
        wind = np.asarray(wind_est, dtype=float)
        if self.progress == "project":
            self.s = float(self.plan.path.project(x_est[0:3], self.s))
        s0 = self.s
        sampling_wind = wind if self.strategy != "time" else np.zeros(3)
        s_nodes, v_s = self._nodes(s0, sampling_wind)
        strategy = "time" if self.strategy == "time" else self.strategy
        ref = self.plan.reference_at(s_nodes, sampling_wind if strategy != "time" else self.plan.wind_ned_m_s,
                                     sampling=strategy, guess=self._guess)
        self._guess = ref.get("sample")
        # the airspeed to track is the planned one (the paper's metric), whatever the sampling
        ref["airspeed_m_s"] = np.full(len(s_nodes), self.V)
        u = ref["u"][: self.N].copy() if self._trim_u is None else np.tile(self._trim_u, (self.N, 1))
        jumped = any(self._s_prev < j <= s0 for j in self._jumps)
        self._s_prev = s0
        if self.progress == "integrate":
            self.s = s0 + v_s * advance_s
        hz = Horizon(np.ascontiguousarray(ref["x"]), u, discontinuity=jumped)
        return SampledHorizon(hz, s_nodes, v_s, ref)
