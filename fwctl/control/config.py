"""NMPC options and weights, read from a TOML file; the defaults live here and only here.

Weights are addressed by name (units in brackets are those of the weighted error):

========================  =======  ==========================================================
key                       default  meaning
========================  =======  ==========================================================
``position``              2.0      per m² of NED position error
``velocity``              1.0      per (m/s)² of NED velocity error
``attitude``              20.0     per unit² of each rotation-matrix column difference
                                   (r_i − r_ref,i): a proper attitude error, ≈ angle² for
                                   small angles
``body_rates``            1.0      per (rad/s)² of body-rate error
``throttle``              10.0     per unit² of δt − δt_ref
``elevator``/``aileron``  20.0     per rad² of deflection error
``rudder``                20.0
``terminal_factor``       5.0      Q_N = terminal_factor · Q
``airspeed_penalty``      1000.0   per (m/s)² of airspeed outside the envelope (soft bound)
========================  =======  ==========================================================

These are the weights of the paper's benchmark problem (Q = diag(2 I3, I3, 20 I9, I3),
R = diag(10, 20, 20, 20), Q_N = 5 Q). Options: ``horizon_steps`` N = 10, ``horizon_s`` T = 2 s,
``rk4_substeps`` ("auto": from the aircraft's fastest linear mode between cruise and 90 % of
the maximum airspeed, so that |λ|·h ≤ 2.5, inside RK4's real-axis stability limit 2.79; at
least 2), ``mode`` "sqp" (to convergence) or "rti",
``hessian`` "secant" (the Gauss–Newton Hessian plus a structured secant correction for the
curvature of the dynamics it leaves out, learnt from full steps between nearly feasible
iterates and dropped whenever the line search has to shorten a step) or "gauss-newton",
``max_sqp_iterations`` 50, ``tol_primal`` 1e-6, ``tol_stationarity`` 1e-4 (absolute, on the
Lagrangian gradient of the cost Σ‖·‖²), ``max_solve_time_s`` inf (a wall-time budget of one
step: no SQP iteration starts after it, the step returns its latest iterate with status
"time_limit"; ``fwctl fly`` sets it from the control period, a simulation solves to convergence),
``u_ref`` "reference" (the plan's nominal inputs) or "trim" (the paper's level-flight trim for all
nodes).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fwctl.control.choices import DEFAULT_U_REF, U_REFS
from fwctl.errors import ConfigError
from fwctl.model.layout import INPUT, STATE


@dataclass(frozen=True)
class Weights:
    position: float = 2.0
    velocity: float = 1.0
    attitude: float = 20.0
    body_rates: float = 1.0
    throttle: float = 10.0
    elevator: float = 20.0
    aileron: float = 20.0
    rudder: float = 20.0
    terminal_factor: float = 5.0
    airspeed_penalty: float = 1000.0

    def state_diag(self) -> np.ndarray:
        q = np.zeros(STATE.size)
        q[STATE.slice("p")] = self.position
        q[STATE.slice("v")] = self.velocity
        q[STATE.slice("R")] = self.attitude
        q[STATE.slice("omega")] = self.body_rates
        return q

    def input_diag(self) -> np.ndarray:
        return INPUT.vector(delta_t=self.throttle, delta_e=self.elevator, delta_a=self.aileron, delta_r=self.rudder)


HESSIANS = ("secant", "gauss-newton")


@dataclass(frozen=True)
class NMPCConfig:
    horizon_steps: int = 10
    horizon_s: float = 2.0
    rk4_substeps: int | str = "auto"
    mode: str = "sqp"
    hessian: str = "secant"
    max_sqp_iterations: int = 50
    tol_primal: float = 1e-6
    tol_stationarity: float = 1e-4
    qp_max_iterations: int = 1000
    max_solve_time_s: float = math.inf
    u_ref: str = DEFAULT_U_REF
    weights: Weights = field(default_factory=Weights)

    @property
    def dt_s(self) -> float:
        return self.horizon_s / self.horizon_steps


def substeps_for(rate_max_1_s: float, dt_s: float, *, lam_h_max: float = 2.5, minimum: int = 2) -> int:
    """RK4 sub-steps per shooting interval so that |λ|·h ≤ lam_h_max."""
    return max(minimum, int(math.ceil(rate_max_1_s * dt_s / lam_h_max)))


MAX_HORIZON_STEPS = 200
"""The longest horizon a config may ask for (the NMPC's problem grows with it; 10 is the default)."""


def load_config(path: str | Path | None = None) -> NMPCConfig:
    """Defaults, overridden by a TOML file (top-level options and a ``[weights]`` table; a
    ``[px4]`` table belongs to the PX4-style baseline and is read by
    :func:`fwctl.control.px4.params.load_toml_overrides`)."""
    if path is None:
        return NMPCConfig()
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError("no such NMPC config file", path=p) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"not valid TOML: {exc}", path=p) from None
    top = {f.name: f for f in dataclasses.fields(NMPCConfig)}
    kwargs = {}
    for k, v in data.items():
        if k == "px4":  # the PX4-style baseline's parameters (fwctl.control.px4.params)
            continue
        if k not in top:
            raise ConfigError(f"unknown key '{k}' (known: {', '.join(sorted(top))})", path=p)
        if k == "weights":
            if not isinstance(v, dict):
                raise ConfigError("'weights' must be a table", path=p)
            wf = {f.name for f in dataclasses.fields(Weights)}
            for wk, wv in v.items():
                if wk not in wf:
                    raise ConfigError(f"unknown key 'weights.{wk}' (known: {', '.join(sorted(wf))})", path=p)
                if isinstance(wv, bool) or not isinstance(wv, (int, float)) or not math.isfinite(wv) or wv < 0:
                    raise ConfigError(f"'weights.{wk}' must be a non-negative number", path=p)
            kwargs["weights"] = Weights(**{wk: float(wv) for wk, wv in v.items()})
        else:
            kwargs[k] = v
    try:
        cfg = NMPCConfig(**kwargs)
    except TypeError as exc:
        raise ConfigError(str(exc), path=p) from None
    if cfg.mode not in ("sqp", "rti"):
        raise ConfigError(f"'mode' must be \"sqp\" or \"rti\", got {cfg.mode!r}", path=p)
    if cfg.hessian not in HESSIANS:
        raise ConfigError(f"'hessian' must be one of {', '.join(map(repr, HESSIANS))}, got {cfg.hessian!r}", path=p)
    if cfg.u_ref not in U_REFS:
        raise ConfigError(f"'u_ref' must be \"reference\" or \"trim\", got {cfg.u_ref!r}", path=p)
    if not (isinstance(cfg.horizon_steps, int) and 2 <= cfg.horizon_steps <= MAX_HORIZON_STEPS):
        raise ConfigError(f"'horizon_steps' must be an integer from 2 to {MAX_HORIZON_STEPS}", path=p)
    for key in ("max_sqp_iterations", "qp_max_iterations"):
        value = getattr(cfg, key)
        if not (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
            raise ConfigError(f"'{key}' must be a positive integer, got {value!r}", path=p)
    for key in ("horizon_s", "tol_primal", "tol_stationarity", "max_solve_time_s"):
        value = getattr(cfg, key)
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        unbounded = key == "max_solve_time_s" and value == math.inf  # no time limit
        if not (number and value > 0 and (math.isfinite(value) or unbounded)):
            raise ConfigError(f"'{key}' must be a positive number, got {value!r}", path=p)
    if not (cfg.rk4_substeps == "auto" or (isinstance(cfg.rk4_substeps, int) and cfg.rk4_substeps >= 1)):
        raise ConfigError("'rk4_substeps' must be \"auto\" or a positive integer", path=p)
    return cfg
