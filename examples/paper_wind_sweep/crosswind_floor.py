"""The crosswind floor of the paper's wind-aware sampling, and what it takes to get under it.

The paper's sampling advances the reference at V_s = V_ref + w∥ and leaves the crosswind w⊥ in
the reference, so even perfect tracking flies at V_a = sqrt(V_ref² + w⊥²) against the planned
V_ref. This prints, for each wind:

* the floor on a level circle (mean over the time the reference spends at each course; the
  reference's ground speed there is V_ref + w cos χ), beside the first-order w²/(4 V_ref) — it does
  not depend on the radius;
* the airspeed a circle needs for its floor to lie at the paper's wind-aware error;
* a racetrack whose straights lie along the wind (no crosswind there): the straight length
  L ≥ … (for the 150 m radius of the circle) that brings the floor down to the paper's error.

Usage: python crosswind_floor.py [--airspeed 22] [--radius 150]
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from scipy.optimize import brentq

PAPER_WIND_AWARE = {2: 0.874, 4: 0.867, 6: 0.541, 8: 0.379, 10: 0.592}  # the seed's table, m/s
PAPER_VELOCITY_BOUND_M_S = 25.0  # the seed's NMPC bound on the velocity components


def _turn(w: float, V: float, n: int = 20001) -> tuple[float, float]:
    """(time per unit radius of a full turn, ∫ airspeed error dt per unit radius) on a circle."""
    chi = np.linspace(0.0, 2 * math.pi, n)
    dt = 1.0 / (V + w * np.cos(chi))  # dt = R dχ / V_g
    err = np.sqrt(V**2 + (w * np.sin(chi))**2) - V
    return float(np.trapezoid(dt, chi)), float(np.trapezoid(err * dt, chi))


def circle_floor(w: float, V: float) -> float:
    """Mean airspeed error (m/s) of perfect tracking of the wind-aware reference on a circle."""
    t, e = _turn(w, V)
    return e / t


def racetrack_floor(w: float, V: float, radius_m: float, length_m: float) -> float:
    """The same on a racetrack whose straights (``length_m`` each) lie along the wind."""
    t, e = _turn(w, V)
    t_straights = length_m / (V + w) + length_m / (V - w)
    return e * radius_m / (t * radius_m + t_straights)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--airspeed", type=float, default=22.0)
    ap.add_argument("--radius", type=float, default=150.0)
    a = ap.parse_args()
    V, R = a.airspeed, a.radius
    print(f"| wind [m/s] | circle floor at {V:g} m/s | w²/(4V) | paper, wind-aware | circle airspeed for "
          f"the paper's error | racetrack along the wind, R = {R:g} m: straights for the paper's error |")
    print("|---|---|---|---|---|---|")
    for w, paper in PAPER_WIND_AWARE.items():
        floor = circle_floor(w, V)
        lo = w + 0.5
        v_need = ("any" if circle_floor(w, lo) <= paper else
                  f"≥ {brentq(lambda v: circle_floor(w, v) - paper, lo, 500.0):.1f} m/s")
        if floor <= paper:
            leg = "none needed (the circle is already under it)"
        else:
            L = brentq(lambda L: racetrack_floor(w, V, R, L) - paper, 0.0, 1e6)
            leg = f"L ≥ {L:.0f} m ({L / (math.pi * R):.2f} × the half-circle length)"
        print(f"| {w} | {floor:.3f} | {w * w / (4 * V):.3f} | {paper:.3f} | {v_need} | {leg} |")
    print(f"\nfloor independent of the radius: the error is a function of the course only. Within the paper's "
          f"{PAPER_VELOCITY_BOUND_M_S:g} m/s velocity bound the circle's floor at 8 and 10 m/s is at least "
          f"{circle_floor(8, PAPER_VELOCITY_BOUND_M_S):.3f} and {circle_floor(10, PAPER_VELOCITY_BOUND_M_S):.3f} m/s.")


if __name__ == "__main__":
    main()
