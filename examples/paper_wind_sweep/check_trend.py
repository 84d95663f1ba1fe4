"""Check a scored sweep against the reproduction targets of the seed's wind table.

Usage: python check_trend.py SCORE.json [--aircraft aerosonde] [--margin-deg 3]

SCORE.json is the output of ``fwctl score sweep.json --format json``. For every wind speed in
its pivot (rows = wind_m_s, columns = sampling):

- wind-triangle: mean |V_a - V_a,ref| below 0.5 m/s;
- wind-aware (the paper's sampling): mean airspeed error below 1.5 m/s;
- both: max angle of attack at least ``--margin-deg`` below the aircraft's alpha_stall_deg;
- time (no sampling): mean airspeed error and max alpha grow with the wind speed (each at
  the strongest wind above its value at the weakest);
- px4 (the PX4-style baseline, when the sweep flew it): max angle of attack at least
  ``--margin-deg`` below stall and mean airspeed error below 1.5 m/s (TECS holds the airspeed
  whatever the wind; NPFG holds the track).

Prints one line per check and exits 1 if any fails (0 if all pass).
"""

from __future__ import annotations

import argparse
import json
import sys

from fwctl.aircraft import load_aircraft

ERR = "airspeed_error_mean_m_s"
ALPHA = "alpha_max_deg"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("score_json")
    parser.add_argument("--aircraft", default="aerosonde")
    parser.add_argument("--margin-deg", type=float, default=3.0)
    args = parser.parse_args()
    with open(args.score_json, encoding="utf-8") as fh:
        pivot = json.load(fh)["pivot"]
    cells = {(str(c[pivot["row_key"]]), c[pivot["col_key"]], c["metric"]): c["mean"]
             for c in pivot["cells"]}
    winds = sorted({r for r, _, _ in cells}, key=float)
    alpha_limit = load_aircraft(args.aircraft).envelope.alpha_stall_deg - args.margin_deg

    failures = 0

    def check(ok: bool, text: str) -> None:
        nonlocal failures
        failures += not ok
        print(f"{'PASS' if ok else 'FAIL'}  {text}")

    def f(x: float | None) -> str:
        return "-" if x is None else f"{x:.3f}"

    for w in winds:
        e_tri, e_aw = cells.get((w, "wind-triangle", ERR)), cells.get((w, "wind-aware", ERR))
        check(e_tri is not None and e_tri < 0.5, f"wind {w} m/s: wind-triangle mean V_a error {f(e_tri)} m/s < 0.5 m/s")
        check(e_aw is not None and e_aw < 1.5, f"wind {w} m/s: wind-aware mean V_a error {f(e_aw)} m/s < 1.5 m/s")
        for s in ("wind-triangle", "wind-aware"):
            a = cells.get((w, s, ALPHA))
            check(a is not None and a <= alpha_limit,
                  f"wind {w} m/s: {s} max alpha {f(a)} deg <= {alpha_limit:g} deg (stall - {args.margin_deg:g})")
        a, e = cells.get((w, "px4", ALPHA)), cells.get((w, "px4", ERR))
        if a is not None or e is not None:
            check(a is not None and a <= alpha_limit,
                  f"wind {w} m/s: px4 max alpha {f(a)} deg <= {alpha_limit:g} deg (stall - {args.margin_deg:g})")
            check(e is not None and e < 1.5, f"wind {w} m/s: px4 mean V_a error {f(e)} m/s < 1.5 m/s")
    lo, hi = winds[0], winds[-1]
    for metric in (ERR, ALPHA):
        a, b = cells.get((lo, "time", metric)), cells.get((hi, "time", metric))
        check(a is not None and b is not None and b > a,
              f"time sampling: {metric} grows with the wind ({f(a)} at {lo} m/s -> {f(b)} at {hi} m/s)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
