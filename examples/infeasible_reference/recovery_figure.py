"""Recovery from an infeasible reference: the reference with its injected jumps, the flown path
and the tracking error over time (the seed's figure "Recovery from unfeasible reference").

Usage: python recovery_figure.py FLIGHT.mcap OUT.png [--jump-threshold 5]

Left: top-down view (east right, north up, m) of the reference path, the flown path and the
points where the reference jumps. Right: distance to the reference point and altitude error
(m) over flight time (s), with the jump instants marked. Also prints, for every jump, its size
and how long the aircraft took to come back within 2 m of the reference. Uses only fwctl's
public library.
"""

from __future__ import annotations

import argparse

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from fwctl.io.flight_artifact import load_flight

REJOIN_M = 2.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("flight")
    parser.add_argument("output")
    parser.add_argument("--jump-threshold", type=float, default=5.0,
                        help="a step of the reference point larger than this (m) between two samples is a jump")
    args = parser.parse_args()

    f = load_flight(args.flight)
    if f.ref_position_ned is None:
        parser.error(f"{args.flight}: the flight has no reference positions")
    t, p, r = f.t_s, f.position_ned, f.ref_position_ned
    err = np.linalg.norm(p - r, axis=1)
    steps = np.linalg.norm(np.diff(r, axis=0), axis=1)
    jumps = np.flatnonzero(steps > args.jump_threshold) + 1

    fig = Figure(figsize=(12.0, 5.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax_map, ax_err = fig.subplots(1, 2, width_ratios=(1.0, 1.3))
    path = f.path_points if f.path_points is not None else r
    ax_map.plot(path[:, 1], path[:, 0], "--", color="0.4", lw=1.2, label="reference path (with jumps)")
    ax_map.plot(p[:, 1], p[:, 0], color="tab:blue", lw=1.5, label="flown path")
    ax_map.plot(p[0, 1], p[0, 0], "o", color="tab:blue", label="start")
    for k in jumps:
        ax_map.annotate("", xy=(r[k, 1], r[k, 0]), xytext=(r[k - 1, 1], r[k - 1, 0]),
                        arrowprops={"arrowstyle": "->", "color": "tab:red", "lw": 1.5})
        ax_map.plot(p[k, 1], p[k, 0], "x", color="tab:red", ms=8)
    ax_map.set_xlabel("east [m]")
    ax_map.set_ylabel("north [m]")
    ax_map.set_aspect("equal", adjustable="datalim")
    ax_map.grid(alpha=0.3)
    ax_map.legend(loc="best", fontsize="small")
    ax_map.set_title("reference jumps (red arrows) and the flown path")

    ax_err.plot(t, err, color="tab:blue", label="distance to the reference point [m]")
    ax_err.plot(t, -(p[:, 2] - r[:, 2]), color="tab:green", lw=1.0,
                label="altitude error (flown - reference) [m]")
    for k in jumps:
        ax_err.axvline(t[k], color="tab:red", ls=":", lw=1.2)
    ax_err.axhline(REJOIN_M, color="0.5", ls="--", lw=0.8, label=f"{REJOIN_M:g} m")
    ax_err.set_xlabel("time [s]")
    ax_err.set_ylabel("error [m]")
    ax_err.grid(alpha=0.3)
    ax_err.legend(loc="best", fontsize="small")
    ax_err.set_title("recovery after each jump (red dotted)")
    fig.savefig(args.output, dpi=110)

    for n, k in enumerate(jumps, 1):
        after = np.flatnonzero((t > t[k]) & (err <= REJOIN_M))
        ends = jumps[n] if n < len(jumps) else len(t)
        after = after[after < ends]
        rejoin = (f"back within {REJOIN_M:g} m of the reference after {t[after[0]] - t[k]:.1f} s"
                  if after.size else f"not back within {REJOIN_M:g} m before the next jump or the end")
        peak = err[k:ends].max()
        print(f"jump {n} at t = {t[k]:.1f} s: {steps[k - 1]:.1f} m; peak error {peak:.1f} m; {rejoin}")


if __name__ == "__main__":
    main()
