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

With ``--flight F.mcap`` (repeatable; ``--skip S``): for each flown flight, its mean airspeed
error beside the floor of the span it flew (sqrt(V_ref² + w⊥²) − V_ref with w⊥ the recorded
wind across the reference's course, averaged over the same samples).

Usage: python crosswind_floor.py [--airspeed 22] [--radius 150] [--flight F.mcap ... --skip 2]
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


def flight_floor(path: str, skip_s: float) -> tuple[float, float, float]:
    """(measured mean |V_a − V_ref|, the floor of the flown span, scored seconds) of a flight."""
    from fwctl.io.flight_artifact import load_flight

    f = load_flight(path)
    sel = f.t_s >= skip_s
    d = np.gradient(f.ref_position_ned[:, :2], axis=0)
    tangent = d / np.maximum(np.linalg.norm(d, axis=1), 1e-12)[:, None]
    w_perp = tangent[:, 0] * f.wind_ned[:, 1] - tangent[:, 1] * f.wind_ned[:, 0]
    v_ref = f.ref_airspeed_m_s
    floor = np.sqrt(v_ref**2 + w_perp**2) - v_ref
    err = np.abs(f.airspeed_m_s - v_ref)
    return float(err[sel].mean()), float(floor[sel].mean()), float(f.t_s[-1] - skip_s)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--airspeed", type=float, default=22.0)
    ap.add_argument("--radius", type=float, default=150.0)
    ap.add_argument("--flight", action="append", default=[], help="a flight.mcap to compare with its floor")
    ap.add_argument("--skip", type=float, default=0.0, help="seconds of each flight not scored")
    a = ap.parse_args()
    if a.flight:
        print("| flight | mean V_a error [m/s] | floor of the flown span [m/s] | scored [s] |\n|---|---|---|---|")
        for path in a.flight:
            err, floor, span = flight_floor(path, a.skip)
            print(f"| {path} | {err:.3f} | {floor:.3f} | {span:.1f} |")
        return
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
