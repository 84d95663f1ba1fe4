"""How fast the reference moves along the path: the sampling strategies.

The reference moves along the arc length s of a :class:`~fwctl.plan.path.BernsteinPath`. How
fast it moves is the *sampling* (docs/planner.md, docs/nmpc.md). Frames and units: NED, m, s;
wind is the velocity of the air mass in NED ("towards", as PX4 reports it); t is the path's unit
tangent and V the planned airspeed (= ground speed in still air).

* ``"time"`` — the planned ground speed V; with a wind w the airspeed vector is v − w. The
  plan's nominal reference uses this, with the plan's nominal wind (default zero).
* ``"wind-aware"`` — the seed paper: V_s = V + w·t along t, the rest of the reference (attitude,
  rates, inputs) keeps its no-wind value.
* ``"wind-triangle"`` — the airspeed stays at V: the ground speed along t is
  V_g = w·t + sqrt(V² − |w|² + (w·t)²), and the full reference is re-inverted with that wind
  (what a controller re-samples at every step; a tailwind raises V_g and the bank a turn needs).
"""

from __future__ import annotations

import math

import numpy as np

from fwctl.errors import ConfigError, InfeasibleError
from fwctl.plan.choices import PROGRESS_MODES, SAMPLINGS  # noqa: F401  (defined where --help reads them)


def _triangle_root(airspeed: float, w_along, wind_sq: float) -> np.ndarray:
    """sqrt(V² − |w_⊥|²) of the wind triangle (m/s), |w_⊥|² = |w|² − (w·t)²; InfeasibleError where
    the crosswind reaches the airspeed."""
    q = airspeed**2 - (wind_sq - w_along * w_along)
    if np.any(q <= 0):
        crosswind = math.sqrt(max(float(np.max(wind_sq - w_along * w_along)), 0.0))
        raise InfeasibleError(f"crosswind {crosswind:.1f} m/s reaches the airspeed {airspeed:g} m/s: "
                              "no wind triangle")
    return np.sqrt(q)


def _check_progress(V: np.ndarray, airspeed: float) -> np.ndarray:
    if np.any(V <= 0):
        raise InfeasibleError(f"headwind leaves no ground speed at airspeed {airspeed:g} m/s")
    return V


def sampling_speed(sampling: str, airspeed: float, w_along, wind_sq: float) -> np.ndarray:
    """Speed (m/s) at which the reference moves along the path under ``sampling`` (module
    docstring), from the wind's component along the path's unit tangent ``w_along`` = w·t (m/s,
    array) and ``wind_sq`` = |w|² (m²/s²), for the planned ``airspeed`` (m/s). Raises
    InfeasibleError where the wind leaves no wind triangle or no progress."""
    w_along = np.asarray(w_along, dtype=float)
    if sampling == "time":
        return np.full(w_along.shape, float(airspeed))
    if sampling == "wind-aware":
        return airspeed + w_along
    return _check_progress(w_along + _triangle_root(airspeed, w_along, wind_sq), airspeed)


def speed_derivatives(d, wind, airspeed: float, sampling: str):
    """Sampling speed V(s) (:func:`sampling_speed`) and dV/ds, d²V/ds², d³V/ds³ (m/s, 1/s,
    1/(m s), 1/(m² s)) of ``sampling`` from the path's s-derivatives ``d``
    (:meth:`BernsteinPath.eval_s`, order ≥ 4), a constant ``wind`` (3,) NED m/s and the planned
    ``airspeed`` (m/s)."""
    n = d[0].shape[0]
    if sampling == "time":
        z = np.zeros(n)
        return np.full(n, airspeed), z, z, z
    w = np.asarray(wind, dtype=float).reshape(3)
    u, u1, u2, u3 = (d[k] @ w for k in (1, 2, 3, 4))
    if sampling == "wind-aware":
        return sampling_speed(sampling, airspeed, u, float(w @ w)), u1, u2, u3
    c = airspeed**2 - float(w @ w)
    Q = _triangle_root(airspeed, u, float(w @ w))
    V = _check_progress(u + Q, airspeed)
    G1, G2, G3 = 1.0 + u / Q, c / Q**3, -3.0 * c * u / Q**5
    return V, G1 * u1, G2 * u1**2 + G1 * u2, G3 * u1**3 + 3 * G2 * u1 * u2 + G1 * u3


def check_progress_wind(speed_m_s: float, airspeed_m_s: float, *, what: str = "wind",
                        airspeed_label: str = "airspeed") -> None:
    """InfeasibleError unless a wind of ``speed_m_s`` (m/s) is weaker than the airspeed (m/s):
    otherwise no sampling can make progress along the path (the one check of plan and sim)."""
    if not speed_m_s < airspeed_m_s:
        raise InfeasibleError(f"{what} {speed_m_s:.1f} m/s is not weaker than the {airspeed_label} "
                              f"{airspeed_m_s:g} m/s: the aircraft cannot make progress along the path")


def check_sampling(name: str) -> str:
    """``name`` if it is one of :data:`SAMPLINGS`; ConfigError naming the known ones otherwise."""
    if name not in SAMPLINGS:
        raise ConfigError(f"unknown sampling strategy {name!r} (known: {', '.join(SAMPLINGS)})")
    return name
