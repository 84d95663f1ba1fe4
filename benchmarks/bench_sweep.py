"""Sweep throughput: cases per minute for 1 and 2 local workers and for a Dask cluster on this machine.

    python benchmarks/bench_sweep.py [--cases 12] [--duration 10] [--repeat 1]

Each case is a flight of the built-in mission (Aerosonde, 150 m circle) of ``--duration`` s,
wind-triangle sampling, in winds of 2–10 m/s; the solver build is cached beforehand. The Dask
cluster is a scheduler and two single-threaded workers started as separate processes on TCP
loopback (``dask scheduler``, ``dask worker``), the way a user starts one. Per configuration: the
median and maximum of the wall time over repeats, and cases per minute from the median; with the
machine described. On a cluster the rate scales with the workers (the cases are independent),
which is what the README's cluster estimate uses.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from fwctl.sim.closed_loop import Scenario
from fwctl.sim.sweep import SweepGrid, run_sweep

from _machine import describe_machine  # benchmarks/ is the script directory


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start_cluster(workdir: Path) -> tuple[str, list[subprocess.Popen]]:
    dask = str(Path(sys.executable).parent / "dask")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)]
    time.sleep(2.0)
    for i in range(2):
        procs.append(subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--no-dashboard",
                                       "--local-directory", str(workdir / f"w{i}")],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True))
    return address, procs


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", type=int, default=12)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=1)
    a = ap.parse_args()
    print("machine:", json.dumps(describe_machine()))
    winds = tuple(np.linspace(2.0, 10.0, a.cases))
    cases = SweepGrid(winds_m_s=winds, samplings=("wind-triangle",), directions=1).cases()
    base = Scenario(duration_s=a.duration)
    print(f"\n{len(cases)} cases of {a.duration:g} s flight each\n")
    print("| executor | wall median s | wall max s | cases per minute |")
    print("|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        run_sweep(Path(tmp) / "warm", cases=cases[:1], base=base, jobs=1)  # the solver build, cached
        address, procs = _start_cluster(Path(tmp))
        try:
            for label, kwargs in (("local, 1 worker", {"jobs": 1}), ("local, 2 workers", {"jobs": 2}),
                                  ("Dask, 2 workers (loopback)", {"scheduler": address})):
                walls = []
                for k in range(a.repeat):
                    t0 = time.perf_counter()
                    out = run_sweep(Path(tmp) / f"{label[:5]}{len(walls)}_{k}_{time.time_ns()}", cases=cases,
                                    base=base, **kwargs)
                    walls.append(time.perf_counter() - t0)
                    assert out.flown == len(cases) and not out.failed, out
                med = float(np.median(walls))
                print(f"| {label} | {med:.1f} | {max(walls):.1f} | {60.0 * len(cases) / med:.1f} |")
        finally:
            _stop(procs)


if __name__ == "__main__":
    main()
