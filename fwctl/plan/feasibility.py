"""Feasibility of an inverted reference against the aircraft's envelope and actuator limits.

Checked per sample (limits from the aircraft file's ``[envelope]`` and ``[actuators]``):
wind-axis bank |μ|, load factor n = |a − g e3| / g (the non-gravitational specific force over g),
angle of attack |α| against ``alpha_stall_deg``, airspeed within [min, max], throttle within
[min, max], |δe|, |δa|, |δr| (rudder only when the aircraft has one), climb rate −v_d and sink
rate v_d (NED, m/s), path curvature κ against g tan φ_max / V_g² (V_g the ground speed, which a
tailwind raises), max body rate |ω|∞, and the convergence of the inversion itself. Injected
position jumps (the seed's "infeasible reference" experiment) are reported as violations of
position continuity.

A violation is reported exactly where it happens: the quantity, the worst value, the limit, the
excess ("by how much", in the quantity's unit), the arc length s and NED position of the worst
sample, the interval of s over which the limit is exceeded, and the wind of the worst case.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fwctl.aircraft import Aircraft
from fwctl.plan.flatness import CONVERGED_TOL, ReferenceSample

_TOL = 1e-9
_UNIT_SUFFIX = {"deg": "_deg", "m/s": "_m_s", "1/m": "_1_m", "rad/s": "_rad_s", "": "", "m": "_m"}


@dataclass(frozen=True)
class Violation:
    """One limit exceeded over the interval [s_start_m, s_end_m] of arc length (m)."""

    quantity: str
    unit: str
    limit: float
    worst_value: float
    excess: float
    s_m: float
    position_ned_m: tuple[float, float, float]
    s_start_m: float
    s_end_m: float
    wind_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sense: str = "max"

    def describe(self) -> str:
        """One line: what, by how much, where."""
        n, e, d = self.position_ned_m
        u = f" {self.unit}" if self.unit else ""
        rel = "above" if self.sense == "max" else "below"
        w = self.wind_ned_m_s
        wind = "" if not any(w) else f", wind ({w[0]:.1f}, {w[1]:.1f}, {w[2]:.1f}) m/s NED"
        return (f"{self.quantity} {self.worst_value:.4g}{u} is {rel} its limit {self.limit:.4g}{u} by "
                f"{self.excess:.3g}{u} at s = {self.s_m:.1f} m (N {n:.1f}, E {e:.1f}, D {d:.1f} m; "
                f"s {self.s_start_m:.1f}-{self.s_end_m:.1f} m{wind})")

    def to_dict(self) -> dict:
        n, e, d = self.position_ned_m
        wn, we, wd = self.wind_ned_m_s
        return {"quantity": self.quantity, "unit": self.unit, "sense": self.sense, "limit": self.limit,
                "worst_value": self.worst_value, "excess": self.excess, "s_m": self.s_m,
                "north_m": n, "east_m": e, "down_m": d, "s_start_m": self.s_start_m, "s_end_m": self.s_end_m,
                "wind_n_m_s": wn, "wind_e_m_s": we, "wind_d_m_s": wd}

    @classmethod
    def from_dict(cls, d: dict) -> Violation:
        return cls(quantity=d["quantity"], unit=d["unit"], limit=float(d["limit"]),
                   worst_value=float(d["worst_value"]), excess=float(d["excess"]), s_m=float(d["s_m"]),
                   position_ned_m=(float(d["north_m"]), float(d["east_m"]), float(d["down_m"])),
                   s_start_m=float(d["s_start_m"]), s_end_m=float(d["s_end_m"]),
                   wind_ned_m_s=(float(d["wind_n_m_s"]), float(d["wind_e_m_s"]), float(d["wind_d_m_s"])),
                   sense=d.get("sense", "max"))


@dataclass(frozen=True)
class FeasibilityReport:
    """Result of :func:`check_feasibility`. ``maxima`` holds the extreme values over all wind
    cases (``bank_max_deg``, ``load_factor_max``, ``alpha_max_deg``, ...)."""

    feasible: bool
    violations: tuple[Violation, ...]
    maxima: dict = field(default_factory=dict)
    wind_max_m_s: float = 0.0
    wind_directions: int = 0
    replans: int = 0
    spacing_m: float = 0.0

    def summary(self) -> str:
        if self.feasible:
            return "feasible"
        return "infeasible: " + "; ".join(v.describe() for v in self.violations)

    def to_dict(self) -> dict:
        return {"feasible": self.feasible, "violations": [v.to_dict() for v in self.violations],
                "maxima": {k: float(v) for k, v in self.maxima.items()}, "wind_max_m_s": self.wind_max_m_s,
                "wind_directions": self.wind_directions, "replans": self.replans, "spacing_m": self.spacing_m}

    @classmethod
    def from_dict(cls, d: dict) -> FeasibilityReport:
        return cls(feasible=bool(d["feasible"]), violations=tuple(Violation.from_dict(v) for v in d["violations"]),
                   maxima={k: (math.nan if v is None else float(v)) for k, v in d["maxima"].items()},
                   wind_max_m_s=float(d["wind_max_m_s"]), wind_directions=int(d["wind_directions"]),
                   replans=int(d["replans"]), spacing_m=float(d["spacing_m"]))


@dataclass(frozen=True)
class WindCase:
    """One inverted pass along the path: samples at arc lengths ``s`` for one constant wind."""

    wind_ned_m_s: np.ndarray
    sample: ReferenceSample
    ground_speed_m_s: np.ndarray
    curvature_1_m: np.ndarray


def _checks(aircraft: Aircraft, case: WindCase) -> list[tuple[str, str, np.ndarray, float, str]]:
    """(quantity, unit, values, limit, sense) for every limit; angles in degrees."""
    env, act = aircraft.envelope, aircraft.actuators
    ref = case.sample
    g = aircraft.environment.gravity_m_s2
    f = ref.a - np.array([0.0, 0.0, g])
    out = [
        ("bank", "deg", np.degrees(np.abs(ref.bank)), env.bank_max_deg, "max"),
        ("load_factor", "", np.linalg.norm(f, axis=1) / g, env.load_factor_max, "max"),
        ("alpha", "deg", np.degrees(np.abs(ref.alpha)), env.alpha_stall_deg, "max"),
        ("airspeed", "m/s", ref.airspeed, env.airspeed_max_m_s, "max"),
        ("airspeed", "m/s", ref.airspeed, env.airspeed_min_m_s, "min"),
        ("throttle", "", ref.u[:, 0], act.throttle_max, "max"),
        ("throttle", "", ref.u[:, 0], act.throttle_min, "min"),
        ("elevator", "deg", np.degrees(np.abs(ref.u[:, 1])), act.elevator_max_deg, "max"),
        ("aileron", "deg", np.degrees(np.abs(ref.u[:, 2])), act.aileron_max_deg, "max"),
        ("climb_rate", "m/s", -ref.v[:, 2], env.climb_rate_max_m_s, "max"),
        ("sink_rate", "m/s", ref.v[:, 2], env.sink_rate_max_m_s, "max"),
        ("body_rate", "rad/s", np.max(np.abs(ref.omega), axis=1), env.body_rate_max_rad_s, "max"),
        ("inversion_residual", "", np.where(np.isfinite(ref.residual), ref.residual, np.inf), CONVERGED_TOL, "max"),
    ]
    if aircraft.has_rudder:
        out.insert(9, ("rudder", "deg", np.degrees(np.abs(ref.u[:, 3])), act.rudder_max_deg, "max"))
    # curvature against the bank-limited curvature at the sample's ground speed, as a ratio
    # (limit 1): the limit itself varies along the path when the wind changes the ground speed
    kmax = g * math.tan(math.radians(min(env.bank_max_deg, 89.0))) / np.maximum(case.ground_speed_m_s, 1e-6) ** 2
    out.append(("curvature_ratio", "", case.curvature_1_m / kmax, 1.0, "max"))
    return out


def curvature_with_cusps(s: np.ndarray, position: np.ndarray, curvature: np.ndarray, *,
                         closed: bool = False) -> np.ndarray:
    """The path curvature (1/m) at the samples, raised where the path turns between samples by far
    more than its analytic curvature explains: a cusp (the path stops and reverses, e.g. waypoints
    out and back along one line, where dp/dσ = 0 and the analytic curvature is 0 on both sides)
    is a turn of radius zero, which a grid of the analytic curvature never sees. There the turn
    angle between consecutive chords over the chord length is used (π / Δs for a reversal)."""
    s = np.asarray(s, dtype=float)
    p = np.asarray(position, dtype=float)
    kappa = np.asarray(curvature, dtype=float).copy()
    if s.size < 3:
        return kappa
    chords = np.diff(np.vstack([p, p[:1]]) if closed else p, axis=0)
    lengths = np.linalg.norm(chords, axis=1)
    nxt = np.roll(chords, -1, axis=0) if closed else chords[1:]
    prev = chords if closed else chords[:-1]
    n_prev, n_next = (lengths, np.roll(lengths, -1)) if closed else (lengths[:-1], lengths[1:])
    valid = (n_prev > 0) & (n_next > 0)
    cos = np.einsum("ij,ij->i", prev, nxt) / np.where(valid, n_prev * n_next, 1.0)
    angle = np.where(valid, np.arccos(np.clip(cos, -1.0, 1.0)), 0.0)  # turn at the sample between
    span = 0.5 * (n_prev + n_next)
    idx = (np.arange(angle.size) + 1) % s.size  # the sample each turn angle sits at
    explained = span * np.maximum(kappa[idx], kappa[idx - 1])
    cusp = (angle > 0.2) & (angle > 2.0 * explained + 0.05)
    kappa[idx[cusp]] = np.maximum(kappa[idx[cusp]], angle[cusp] / np.maximum(span[cusp], 1e-9))
    return kappa


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) > 1)
    starts = np.r_[idx[0], idx[breaks + 1]]
    ends = np.r_[idx[breaks], idx[-1]]
    return list(zip(starts.tolist(), ends.tolist()))


def check_feasibility(aircraft: Aircraft, s: np.ndarray, position: np.ndarray, cases: list[WindCase], *,
                      jumps=(), wind_max_m_s: float = 0.0, replans: int = 0, spacing_m: float = 0.0
                      ) -> FeasibilityReport:
    """Check every wind case along the samples ``s`` (m) with NED ``position`` (n, 3); per quantity
    the case with the largest excess is reported (all its intervals)."""
    s = np.asarray(s, dtype=float)
    best: dict[tuple[str, str], tuple[float, list[Violation]]] = {}
    maxima: dict[str, float] = {}
    for case in cases:
        for name, unit, values, limit, sense in _checks(aircraft, case):
            excess = values - limit if sense == "max" else limit - values
            excess = np.where(np.isfinite(excess), excess, np.inf)
            if name != "inversion_residual":
                key = f"{name}_{sense}" + _UNIT_SUFFIX[unit]
                finite = values[np.isfinite(values)]
                ext = (float(np.max(finite) if sense == "max" else np.min(finite)) if finite.size else math.nan)
                maxima[key] = ext if key not in maxima else (max(maxima[key], ext) if sense == "max"
                                                               else min(maxima[key], ext))
            tol = _TOL * max(1.0, abs(limit)) if name != "inversion_residual" else 0.0
            bad = excess > tol
            if not np.any(bad):
                continue
            worst_total = float(np.max(excess[bad]))
            k = (name, sense)
            if k in best and best[k][0] >= worst_total:
                continue
            vios = []
            for a, b in _runs(bad):
                i = a + int(np.argmax(excess[a:b + 1]))
                vios.append(Violation(
                    quantity=name, unit=unit, limit=float(limit), worst_value=float(values[i]),
                    excess=float(excess[i]), s_m=float(s[i]), position_ned_m=tuple(float(x) for x in position[i]),
                    s_start_m=float(s[a]), s_end_m=float(s[b]),
                    wind_ned_m_s=tuple(float(x) for x in case.wind_ned_m_s), sense=sense))
            best[k] = (worst_total, vios)
    violations = [v for _, vs in best.values() for v in vs]
    for s_j, off in jumps:
        mag = float(np.linalg.norm(off))
        i = int(np.argmin(np.abs(s - s_j)))
        violations.append(Violation(quantity="position_jump", unit="m", limit=0.0, worst_value=mag, excess=mag,
                                    s_m=float(s_j), position_ned_m=tuple(float(x) for x in position[i]),
                                    s_start_m=float(s_j), s_end_m=float(s_j)))
    violations.sort(key=lambda v: (v.s_m, v.quantity))
    return FeasibilityReport(feasible=not violations, violations=tuple(violations), maxima=maxima,
                             wind_max_m_s=float(wind_max_m_s), wind_directions=max(0, len(cases) - 1),
                             replans=int(replans), spacing_m=float(spacing_m))


def total_excess(report: FeasibilityReport) -> float:
    """A scalar measure of how infeasible a report is (sum of relative excesses; 0 if feasible)."""
    return float(sum(v.excess / max(abs(v.limit), 1e-9) for v in report.violations
                     if v.quantity != "position_jump"))
