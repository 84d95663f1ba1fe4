"""Reference sampling for the NMPC horizon (seed "Wind-aware Sampling"; docs/nmpc.md).

The reference advances along the plan's arc length s. ``progress = "integrate"`` (default)
integrates the progress speed (a virtual target moving along the path); ``"project"`` puts s₀ at
the aircraft's nearest path point. Horizon nodes are s_k = s₀ + Σ V_s Δt.

Strategies (:data:`fwctl.plan.sampling.SAMPLINGS`; V_ref = planned airspeed = ground speed in still
air, t = path tangent, w = wind):

* ``time`` — the paper's baseline without sampling: progress V_ref, and the still-air reference.
* ``wind-aware`` — the paper: V_s = V_ref + w·t; only the reference *velocity* changes
  (v_ref = V_s t); the attitude keeps its no-wind value, so a crab is penalised as attitude
  error, faithfully to the paper. Assumes |w| < V_ref.
* ``wind-triangle`` — exact airspeed-preserving ground speed with crab,
  V_g = w·t + sqrt(V_ref² − |w_⊥|²), and the full reference re-inverted with the current wind.

A wind at least as strong as the reference airspeed is refused (:class:`InfeasibleError`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from fwctl.control.nmpc import Horizon
from fwctl.errors import ConfigError
from fwctl.model.layout import INPUT, STATE, Layout, rotation_from_state, rotation_to_block
from fwctl.model.rotation import R_to_quat
from fwctl.model.trim import trim
from fwctl.plan.columns import reference_columns
from fwctl.plan.dense import invert_dense
from fwctl.plan.plan import Plan
from fwctl.plan.sampling import PROGRESS_MODES, check_progress_wind, check_sampling, sampling_speed

_STATE_ELEMENTS = dict(STATE.blocks)
# columns of the nominal table: velocity, rotation and body rates (state layout), the inputs,
# and α, β, wind-axis bank (rad)
_NOMINAL = Layout((("v", _STATE_ELEMENTS["v"]), ("R", _STATE_ELEMENTS["R"]), ("omega", _STATE_ELEMENTS["omega"]),
                   ("u", INPUT.element_names), ("angles", ("alpha", "beta", "bank"))))
_NOMINAL_ANGLES = tuple(_NOMINAL.index(a) for a in ("alpha", "beta", "bank"))


@dataclass
class SampledHorizon:
    horizon: Horizon
    s_nodes: np.ndarray
    progress_speed_m_s: float
    reference: dict  # REFERENCE_FIELDS columns at the nodes (row 0 is "now"; with ahead_s, one row more)


class NominalTable:
    """The plan's converged reference as cubic splines in s (a dense inversion of the whole path):
    by default the still-air one (``plan.dense()``), for the strategies whose attitude and inputs
    do not depend on the current wind (``time``, ``wind-aware``); :meth:`for_wind` tabulates the
    ``wind-triangle`` reference of one constant wind. Evaluating it is cheap and exactly
    consistent from step to step. Positions come from the path itself (so injected jumps stay
    sharp); R is re-orthonormalised."""

    def __init__(self, plan: Plan, dense: tuple[np.ndarray, object] | None = None):
        s, ref = plan.dense() if dense is None else dense
        self.path = plan.path
        self.L = plan.length_m
        self.closed = plan.closed
        x = ref.x
        cols = {"v": x[:, STATE.slice("v")], "R": x[:, STATE.slice("R")], "omega": x[:, STATE.slice("omega")],
                "u": ref.u, "angles": np.column_stack([ref.alpha, ref.beta, ref.bank])}
        table = np.column_stack([cols[b] for b in _NOMINAL.block_names])
        if self.closed:
            s = np.append(s, self.L)
            table = np.vstack([table, table[:1]])
            self._spline = CubicSpline(s, table, axis=0, bc_type="periodic")
        else:
            self._spline = CubicSpline(s, table, axis=0)
        self._s_max = s[-1]
        self.sigma_fn = plan.sigma_fn  # fast σ(s) for the path positions

    @classmethod
    def for_wind(cls, plan: Plan, wind_ned: np.ndarray) -> NominalTable | None:
        """The ``wind-triangle`` reference of ``plan`` in the constant wind ``wind_ned`` (NED
        m/s) as a table, or None where the dense inversion does not converge."""
        s = plan.grid()
        ref, _ = invert_dense(plan.inversion, plan.path, s, airspeed_m_s=plan.airspeed_m_s,
                              wind=np.asarray(wind_ned, dtype=float), sampling="wind-triangle", periodic=plan.closed)
        if not np.all(ref.converged) or not np.all(np.isfinite(ref.x)):
            return None
        return cls(plan, (s, ref))

    def evaluate(self, s_nodes: np.ndarray, p: np.ndarray | None = None) -> dict:
        """Reference at s_nodes; ``p`` (n,3) are the path positions there if already known."""
        sq = np.mod(s_nodes, self.L) if self.closed else np.clip(s_nodes, 0.0, self._s_max)
        T = self._spline(sq)
        n = len(s_nodes)
        if p is None:
            p = self.path.eval_s(s_nodes, 0, sigma_fn=self.sigma_fn)[0]
        v, om, u = T[:, _NOMINAL.slice("v")], T[:, _NOMINAL.slice("omega")], T[:, _NOMINAL.slice("u")]
        x_R = np.zeros((n, STATE.size))
        x_R[:, STATE.slice("R")] = T[:, _NOMINAL.slice("R")]
        Rm = rotation_from_state(x_R)
        for _ in range(2):  # polar factor (Newton–Schulz): the interpolated R is nearly orthonormal
            Rm = 1.5 * Rm - 0.5 * Rm @ np.swapaxes(Rm, 1, 2) @ Rm
        x = np.empty((n, STATE.size))
        x[:, STATE.slice("p")] = p
        x[:, STATE.slice("v")] = v
        x[:, STATE.slice("R")] = rotation_to_block(Rm)
        x[:, STATE.slice("omega")] = om
        out = reference_columns(s_nodes, p, v, R_to_quat(Rm), om, np.linalg.norm(v, axis=1),
                                *(T[:, k] for k in _NOMINAL_ANGLES), u, copy=False)
        out["x"] = x
        out["u"] = u
        return out


class ReferenceSampler:
    """Samples a :class:`fwctl.plan.plan.Plan` for the NMPC horizon at each control step."""

    def __init__(self, plan: Plan, strategy: str, *, horizon_steps: int, dt_s: float, progress: str = "integrate",
                 u_ref: str = "reference", s0_m: float = 0.0):
        check_sampling(strategy)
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
        self._s_guess = None
        self._t_guess = None
        self._s_prev = self.s - 1e-9
        self._jumps = sorted(float(j[0]) for j in getattr(plan.path, "jumps", ()))
        self._table = NominalTable(plan) if strategy in ("time", "wind-aware") and not np.any(plan.wind_ned_m_s) \
            else None
        # wind-triangle in a wind that holds still (a constant wind, its truth estimate): the
        # reference of that wind tabulated once (NominalTable.for_wind), used while the sampling
        # wind stays bitwise the same; any other wind is inverted node by node each step
        self._wind_table: tuple[tuple[float, ...], NominalTable | None] | None = None
        self._wind_prev: tuple[float, ...] | None = None
        self._trim_u = None
        if u_ref == "trim":
            self._trim_u = trim(plan.aircraft, self.V).u
        elif u_ref != "reference":
            raise ConfigError(f"u_ref must be 'reference' or 'trim', got {u_ref!r}")

    def check_wind(self, wind: np.ndarray) -> None:
        check_progress_wind(float(np.linalg.norm(wind)), self.V, airspeed_label="reference airspeed")

    def _progress_speed(self, s: np.ndarray, wind: np.ndarray, t: np.ndarray | None = None) -> np.ndarray:
        """Progress speed (m/s) at arc lengths s (vectorised); ``t`` the unit tangents there."""
        s = np.atleast_1d(s)
        if self.strategy == "time":  # needs no tangent
            return np.full(s.shape, self.V)
        if t is None:
            t = self.plan.path.tangent(s)
        return sampling_speed(self.strategy, self.V, t @ wind, float(wind @ wind))

    def _nodes(self, s0: float, wind: np.ndarray) -> tuple[np.ndarray, float]:
        """Horizon arc lengths s_{k+1} = s_k + V_s(s_k) Δt: one vectorised fixed-point pass from the
        previous step's nodes (shifted), whose error is second order in the change of V_s."""
        k = np.arange(self.N + 1)
        if self.strategy == "time":
            return s0 + k * self.V * self.dt, self.V
        guess = self._s_guess
        if guess is None or not np.isfinite(guess).all():
            guess = s0 + k * self.V * self.dt
            t = None
        else:
            guess = guess + (s0 - guess[0])
            t = self._t_guess  # tangents at the previous nodes: the shift is second order
        v = self._progress_speed(guess, wind, t)
        s = s0 + np.concatenate(([0.0], np.cumsum(v[:-1]) * self.dt))
        self._s_guess = s
        return s, float(v[0])

    def _steady_wind_table(self, wind: np.ndarray) -> NominalTable | None:
        """For ``wind-triangle``: the table of ``wind`` once the same wind has been sampled on two
        steps in a row (None before, for other strategies, or where it cannot be tabulated)."""
        if self.strategy != "wind-triangle":
            return None
        key = tuple(float(c) for c in wind)
        steady = key == self._wind_prev
        self._wind_prev = key
        if not steady:
            return None
        if self._wind_table is None or self._wind_table[0] != key:
            self._wind_table = (key, NominalTable.for_wind(self.plan, wind))
        return self._wind_table[1]

    def horizon(self, t_s: float, x_est: np.ndarray, wind_est: np.ndarray, *, advance_s: float,
                ahead_s: float = 0.0) -> SampledHorizon:
        """The reference for the step at time t_s; afterwards s advances by ``advance_s`` seconds.

        ``ahead_s`` > 0 (s): the horizon starts that far ahead of the target's arc length now
        (for a state predicted over a link's dead time); the reference's first row stays the
        target's now (what a flight record compares the measured state with), the horizon is
        the rows after it."""
        wind = np.asarray(wind_est, dtype=float)
        if self.progress == "project":
            self.s = float(self.plan.path.project(x_est[0:3], self.s))
        s0 = self.s
        sampling_wind = wind if self.strategy != "time" else np.zeros(3)
        s_nodes, v_s = self._nodes(s0, sampling_wind)
        now_row = 0
        if ahead_s > 0.0:
            s_nodes = np.concatenate(([s0], s_nodes + v_s * ahead_s))
            now_row = 1
        table = self._table if self._table is not None else self._steady_wind_table(sampling_wind)
        if table is not None:
            p, t = self.plan.path.eval_s(s_nodes, 1, sigma_fn=table.sigma_fn)
            self._t_guess = t[now_row:]
            ref = table.evaluate(s_nodes, p)
            self._guess = None  # a stale inversion is no warm start after a stretch on a table
            if self.strategy == "wind-aware":  # the paper: only the reference velocity changes
                v = self._progress_speed(s_nodes, sampling_wind, t)[:, None] * t
                ref["x"][:, STATE.slice("v")] = v
                ref["vn_m_s"], ref["ve_m_s"], ref["vd_m_s"] = v[:, 0], v[:, 1], v[:, 2]
        else:
            ref = self.plan.reference_at(s_nodes, sampling_wind if self.strategy != "time" else self.plan.wind_ned_m_s,
                                         sampling=self.strategy, guess=self._guess)
            self._guess = ref.get("sample")
            v = ref["x"][now_row:, STATE.slice("v")]
            self._t_guess = v / np.linalg.norm(v, axis=1, keepdims=True)  # ground velocity is along the path
        # the airspeed to track is the planned one (the paper's metric), whatever the sampling
        ref["airspeed_m_s"] = np.full(len(s_nodes), self.V)
        u = ref["u"][now_row:now_row + self.N].copy() if self._trim_u is None else np.tile(self._trim_u, (self.N, 1))
        jumped = any(self._s_prev < j <= s0 for j in self._jumps)
        self._s_prev = s0
        if self.progress == "integrate":
            self.s = s0 + v_s * advance_s
        hz = Horizon(np.ascontiguousarray(ref["x"][now_row:]), u, discontinuity=jumped)
        return SampledHorizon(hz, s_nodes[now_row:], v_s, ref)
