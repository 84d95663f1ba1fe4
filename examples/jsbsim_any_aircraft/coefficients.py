"""The identified primary derivatives against a reference aircraft file, per coefficient.

Usage: python coefficients.py REFERENCE.toml SYSID.json [SYSID.json ...]

REFERENCE.toml is the converted file (``fwctl aircraft from-jsbsim``: JSBSim's own aerodynamics
linearised about trim, about the CG); each SYSID.json is ``fwctl sysid ... --format json``. Prints
one row per primary derivative (estimate, error, whether the reference lies inside the 2σ interval,
the verdict) and, per run, how many are within 10 % and inside 2σ; the last line compares the first
two runs (e.g. ULog and tlog of one flight).
"""

from __future__ import annotations

import json
import sys

from fwctl.aircraft import load_aircraft

PRIMARY = ("C_L_0", "C_L_alpha", "C_L_delta_e", "C_D_0", "C_Y_beta", "C_l_beta", "C_l_p", "C_l_r", "C_l_delta_a",
           "C_m_0", "C_m_alpha", "C_m_q", "C_m_delta_e", "C_n_beta", "C_n_r", "C_n_delta_a", "C_n_delta_r")


def main() -> None:
    if len(sys.argv) < 3:
        sys.exit(__doc__.strip())
    reference = load_aircraft(sys.argv[1]).aero
    runs = []
    for path in sys.argv[2:]:
        with open(path, encoding="utf-8") as fh:
            runs.append((path, {c["name"]: c for c in json.load(fh)["coefficients"]}))
    print(f"{'coefficient':13s} {'reference':>10s}" + "".join(f"  {p.rsplit('/', 1)[-1][:30]:>30s}" for p, _ in runs))
    counts = [[0, 0] for _ in runs]
    for name in PRIMARY:
        ref = getattr(reference, name)
        row = f"{name:13s} {ref:10.4f}"
        for k, (_, coeffs) in enumerate(runs):
            c = coeffs[name]
            err = (c["estimate"] - ref) / abs(ref)
            inside = c["low_2sigma"] <= ref <= c["high_2sigma"]
            counts[k][0] += abs(err) <= 0.10
            counts[k][1] += inside
            row += f"  {c['estimate']:10.4f} {100 * err:+6.1f}% {'2σ' if inside else '--'} {c['verdict']:>7s}"
        print(row)
    for (path, _), (within, inside) in zip(runs, counts):
        print(f"{path}: {within} of {len(PRIMARY)} within 10 %, {inside} of {len(PRIMARY)} inside 2σ")
    if len(runs) >= 2:
        a, b = runs[0][1], runs[1][1]
        diff = [abs(a[n]["estimate"] - b[n]["estimate"]) / max(abs(a[n]["estimate"]), 1e-12) for n in PRIMARY]
        close = sum(d <= 0.02 for d in diff)
        print(f"first two runs: {close} of {len(PRIMARY)} within 2 % of each other (largest {100 * max(diff):.1f} %)")


if __name__ == "__main__":
    main()
