"""Benchmark of the command line's start-up: each command run N times, each in a fresh process.

Run from the repository root::

    python benchmarks/bench_startup.py [--repeats 20] [--flight flight.mcap] [--json]

Times (wall clock, from the start of the process to its exit) ``fwctl --help``, every
subcommand's ``--help``, a tab completion, ``fwctl aircraft list``, ``fwctl aircraft show`` and
``fwctl score`` on a small flight MCAP (``--flight``; without it a 3 s flight is flown once
first, not timed). Reports the median and p99 wall time of each, its median CPU time (user +
system) and the machine with its load average (on a shared machine the wall time grows with the
load, the CPU time much less). Target: every median at most 0.5 s; the
exit code is 1 when a median exceeds it.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from _machine import describe_machine  # benchmarks/ is the script directory

TARGET_MEDIAN_S = 0.5


def fwctl_command() -> list[str]:
    """How a user starts fwctl: the console script beside this interpreter (``python -m`` when it
    is not installed as a script)."""
    script = Path(sys.executable).with_name("fwctl")
    if script.is_file():
        return [str(script)]
    found = shutil.which("fwctl")
    return [found] if found else [sys.executable, "-m", "fwctl.cli.main"]


def cases(flight: Path) -> dict[str, tuple[list[str], dict[str, str]]]:
    """Name -> (arguments, extra environment) of every timed command."""
    helps = ["aircraft", "aircraft list", "aircraft show", "aircraft trim", "aircraft modes",
             "aircraft from-jsbsim", "plan", "sim", "score", "sysid", "sweep", "fly", "sitl"]
    out: dict[str, tuple[list[str], dict[str, str]]] = {"--help": (["--help"], {})}
    out.update({f"{h} --help": ([*h.split(), "--help"], {}) for h in helps})
    out["completion: fwctl sim --sa<TAB>"] = ([], {"_FWCTL_COMPLETE": "bash_complete",
                                                 "COMP_WORDS": "fwctl sim --sa", "COMP_CWORD": "2"})
    out["completion: fwctl <TAB>"] = ([], {"_FWCTL_COMPLETE": "bash_complete", "COMP_WORDS": "fwctl ",
                                         "COMP_CWORD": "1"})
    out["aircraft list"] = (["aircraft", "list"], {})
    out["aircraft show"] = (["aircraft", "show"], {})
    out[f"score {flight.name}"] = (["score", str(flight)], {})
    return out


def _children_cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def time_command(cmd: list[str], env: dict[str, str], repeats: int) -> dict:
    """Wall time (what the user waits) and CPU time (user + system, less sensitive to a shared
    machine's load) of each run."""
    times, cpu = [], []
    for _ in range(repeats):
        c0 = _children_cpu_s()
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        times.append(time.perf_counter() - t0)
        cpu.append(_children_cpu_s() - c0)
        if proc.returncode != 0:
            raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}): {proc.stderr.decode()[-500:]}")
    a = np.asarray(times)
    return {"median_s": float(np.median(a)), "p99_s": float(np.percentile(a, 99)),
            "cpu_median_s": float(np.median(cpu)), "n": repeats}


def small_flight(folder: Path, fwctl: list[str]) -> Path:
    path = folder / "flight_3s.mcap"
    subprocess.run([*fwctl, "-q", "sim", "--duration", "3", "-o", str(path)], check=True,
                   stdout=subprocess.DEVNULL)
    return path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--flight", type=Path, default=None, help="a small flight.mcap for 'fwctl score'")
    ap.add_argument("--fwctl", default=None, metavar="COMMAND",
                    help="how to start fwctl (default: the console script beside this Python), e.g. "
                         "'python -m fwctl.cli.main'")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    fwctl = shlex.split(a.fwctl) if a.fwctl else fwctl_command()
    env = {**os.environ}
    with tempfile.TemporaryDirectory() as tmp:
        flight = a.flight or small_flight(Path(tmp), fwctl)
        subprocess.run([*fwctl, "--help"], env=env, stdout=subprocess.DEVNULL, check=True)  # warm the file cache
        result = {"machine": describe_machine(), "load_average_1_5_15": list(os.getloadavg()),
                  "command": fwctl, "target_median_s": TARGET_MEDIAN_S, "commands": {}}
        for name, (args, extra) in cases(flight).items():
            result["commands"][name] = time_command([*fwctl, *args], {**env, **extra}, a.repeats)
    result["load_average_after"] = list(os.getloadavg())
    slow = [n for n, r in result["commands"].items() if r["median_s"] > TARGET_MEDIAN_S]
    result["target_met"] = not slow
    if a.json:
        print(json.dumps(result, indent=2))
    else:
        m = result["machine"]
        print(f"machine: {m['platform']}, {m['cpu']}, {m['cores']} cores, Python {m['python']}; load average "
              f"{' '.join(f'{x:.2f}' for x in result['load_average_1_5_15'])} (before), "
              f"{' '.join(f'{x:.2f}' for x in result['load_average_after'])} (after)")
        print(f"command: {' '.join(fwctl)}; {a.repeats} fresh processes each; target median <= "
              f"{TARGET_MEDIAN_S:g} s")
        width = max(len(n) for n in result["commands"])
        for name, r in result["commands"].items():
            flag = "" if r["median_s"] <= TARGET_MEDIAN_S else "  OVER TARGET"
            print(f"  {name:<{width}}  median {r['median_s'] * 1e3:6.0f} ms   p99 {r['p99_s'] * 1e3:6.0f} ms   "
                  f"(CPU median {r['cpu_median_s'] * 1e3:5.0f} ms){flag}")
    return 1 if slow else 0


if __name__ == "__main__":
    sys.exit(main())
