"""Identification time for a 10-minute, 100 Hz log (target < 10 s): median/p99 over repeats.

Run: python benchmarks/bench_sysid.py [--repeats N]. The flight is generated once (sysid.synthetic,
aerosonde, light turbulence, default sensor noise) and written as a sim MCAP; the timed part is
identify() from the file (read, align, bias estimation, regression, standard errors)."""

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from fwctl.aircraft import load_aircraft
from sysid.identify import identify
from sysid.synthetic import fly

from _machine import describe_machine  # benchmarks/ is the script directory


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    ac = load_aircraft("aerosonde")
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "flight.mcap"
        t0 = time.perf_counter()
        fly(ac, duration_s=600.0, seed=1).write_mcap(p)
        gen = time.perf_counter() - t0
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            identify(p, ac)
            times.append(time.perf_counter() - t0)
    m = describe_machine()
    print(f"machine: {m['cpu']}, {m['cores']} cpus, Python {m['python']}, {m['platform']}")
    print(f"flight generation (not timed): {gen:.1f} s for 600 s at 100 Hz")
    print(f"identify 10 min @ 100 Hz: median {np.median(times):.2f} s, p99 {np.percentile(times, 99):.2f} s "
          f"over {len(times)} repeats (target < 10 s)")


if __name__ == "__main__":
    main()
