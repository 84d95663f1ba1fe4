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

import numpy as np

from fwctl.errors import ConfigError, InfeasibleError

SAMPLINGS = ("time", "wind-aware", "wind-triangle")
"""Every sampling strategy, in the order the command line lists them."""


def speed_derivatives(d, wind, airspeed: float, sampling: str):
    """Sampling speed V(s) and dV/ds, d²V/ds², d³V/ds³ (m/s, 1/s, 1/(m s), 1/(m² s)) of
    ``sampling`` from the path's s-derivatives ``d`` (:meth:`BernsteinPath.eval_s`, order ≥ 4),
    a constant ``wind`` (3,) NED m/s and the planned ``airspeed`` (m/s)."""
    n = d[0].shape[0]
    if sampling == "time":
        z = np.zeros(n)
        return np.full(n, airspeed), z, z, z
    w = np.asarray(wind, dtype=float).reshape(3)
    u, u1, u2, u3 = (d[k] @ w for k in (1, 2, 3, 4))
    if sampling == "wind-aware":
        return airspeed + u, u1, u2, u3
    c = airspeed**2 - float(w @ w)
    q2 = c + u * u
    if np.any(q2 <= 0):
        raise InfeasibleError(f"crosswind component reaches the airspeed {airspeed:g} m/s: no wind triangle")
    Q = np.sqrt(q2)
    V = u + Q
    if np.any(V <= 0):
        raise InfeasibleError(f"wind {np.linalg.norm(w):.1f} m/s leaves no positive ground speed at "
                              f"airspeed {airspeed:g} m/s")
    G1, G2, G3 = 1.0 + u / Q, c / Q**3, -3.0 * c * u / Q**5
    return V, G1 * u1, G2 * u1**2 + G1 * u2, G3 * u1**3 + 3 * G2 * u1 * u2 + G1 * u3


def check_sampling(name: str) -> str:
    """``name`` if it is one of :data:`SAMPLINGS`; ConfigError naming the known ones otherwise."""
    if name not in SAMPLINGS:
        raise ConfigError(f"unknown sampling strategy {name!r} (known: {', '.join(SAMPLINGS)})")
    return name
