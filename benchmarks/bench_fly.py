"""fwctl fly against fwctl sitl over UDP loopback, in wall-clock time, compared with fwctl sim.

The built-in mission (Aerosonde, 150 m circle, 22 m/s) in 8 m/s wind towards east, 60 s:

1. ``fwctl sim --actuation rates`` (the same NMPC, rate loop and plant, simulated time);
2. ``fwctl fly --takeover`` against ``fwctl sitl`` with a clean link (fly's defaults);
3. the same with 20 ms one-way latency (each direction) and 2 % packet loss (each direction);
4. with ``--compensated-too``: case 3 again with ``--latency-compensation``.

``--max-solve-time MS`` passes fly its NMPC time budget (default fly's: 60 % of the period).

``--plant jsbsim:c172p --aircraft c172p`` flies all of them on a JSBSim aircraft instead (the sim
on the JSBSim plant, the vehicle ``fwctl sitl --plant jsbsim:c172p``) with the NMPC's model
``--aircraft`` and that aircraft's built-in mission.

Reports position RMSE after the first 10 s (and its ratio to the sim's; the target is <= 1.5),
missed deadlines at 100 Hz and the state-to-setpoint latency median / p99 (from receiving the
newest vehicle state to writing the setpoint; the link delay is not in it). The real-time numbers
depend on the machine and on what else runs on it: the machine is described in the output.

    python benchmarks/bench_fly.py [--duration 60] [--compensated-too] [--plant jsbsim:c172p --aircraft c172p]
                                   [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _machine import describe_machine

from fwctl.io.flight_artifact import load_flight
from fwctl.io.mcap import read_artifact
from fwctl.score.metrics import compute_metrics

FWCTL = str(Path(sys.executable).parent / "fwctl")


def _port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _rmse(path: Path, skip_s: float) -> float:
    return compute_metrics(load_flight(path), skip_s=skip_s)["position_rmse_m"].value


def sim_case(tmp: Path, duration: float, options: list[str]) -> dict:
    out = tmp / "sim.mcap"
    subprocess.run([FWCTL, "sim", "--actuation", "rates", "--wind", "0,8,0", "--duration", str(duration), "-o",
                    str(out), *options], check=True, capture_output=True)
    return {"position_rmse_m": _rmse(out, 10.0)}


def fly_case(tmp: Path, duration: float, latency_ms: float, loss: float, model: list[str], plant: list[str],
             compensate: bool = False, fly_options: tuple[str, ...] = ()) -> dict:
    """``model``: the ``--aircraft`` option of both sides; ``plant``: the vehicle's ``--plant``;
    ``fly_options``: more options of fly."""
    port = _port()
    out = tmp / f"fly_{latency_ms:g}_{loss:g}_{int(compensate)}.mcap"
    sitl = subprocess.Popen([FWCTL, "sitl", "--listen", f"udpin:127.0.0.1:{port}", "--wind", "0,8,0",
                             "--latency-ms", str(latency_ms), "--loss", str(loss), "--format", "json", *model, *plant],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    # SIGTERM ends it like Ctrl-C (and works where a background job ignores SIGINT)
    try:
        proc = subprocess.run([FWCTL, "fly", "--connect", f"udpout:127.0.0.1:{port}", "--takeover", "--duration",
                               str(duration), "--connect-timeout", "60", "--format", "json", "-o", str(out),
                               *model, *(["--latency-compensation"] if compensate else []), *fly_options],
                              capture_output=True, text=True, timeout=duration + 180)
    finally:
        sitl.send_signal(signal.SIGTERM)
        vehicle = json.loads(sitl.communicate(timeout=30)[0])
    if proc.returncode != 0:
        return {"error": proc.stderr.strip().splitlines()[-1:], "vehicle": vehicle}
    result = json.loads(proc.stdout)
    rt = result["realtime"]
    art = read_artifact(out)
    return {"position_rmse_m": _rmse(out, 10.0), "ended_by": result["ended_by"],
            "periods": rt["periods"], "missed_deadlines": rt["missed_deadlines"], "missed_pct": rt["missed_pct"],
            "state_to_setpoint_median_ms": rt.get("state_to_setpoint_median_ms"),
            "state_to_setpoint_p99_ms": rt.get("state_to_setpoint_p99_ms"),
            "solve_time_median_ms": result["solver"].get("solve_time_median_ms"),
            "solve_time_p99_ms": result["solver"].get("solve_time_p99_ms"),
            "sqp_iterations_mean": result["solver"].get("sqp_iterations_mean"),
            "not_converged": result["solver"].get("not_converged"),
            "setpoints_accepted": vehicle["setpoints_accepted"], "vehicle_overruns": vehicle["overruns"],
            "dropped_packets": vehicle["dropped_packets"], "steps": art.count("/fwctl/state")}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--compensated-too", action="store_true",
                    help="also fly the latency case with --latency-compensation")
    ap.add_argument("--aircraft", default=None, help="the NMPC's model (and the vehicle's rate loop and Hold)")
    ap.add_argument("--plant", default=None, help="the vehicle's plant, e.g. jsbsim:c172p (default: fwctl's)")
    ap.add_argument("--max-solve-time", type=float, default=None,
                    help="fly's --max-solve-time, ms (default: fly's own, a share of the control period)")
    args = ap.parse_args()
    fly_options = ("--max-solve-time", str(args.max_solve_time)) if args.max_solve_time is not None else ()
    model = ["--aircraft", args.aircraft] if args.aircraft else []
    plant = ["--plant", args.plant] if args.plant else []
    with open("/proc/loadavg") as fh:
        load_before = fh.read().split()[:3]
    report = {"machine": describe_machine(), "load_average_before": load_before, "duration_s": args.duration,
              "max_solve_time_ms": args.max_solve_time,
              "aircraft": args.aircraft or "default", "plant": args.plant or "builtin"}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        t0 = time.monotonic()
        report["sim_rates"] = sim_case(tmp, args.duration, model + plant)
        report["fly_clean"] = fly_case(tmp, args.duration, 0.0, 0.0, model, plant, fly_options=fly_options)
        report["fly_20ms_2pct"] = fly_case(tmp, args.duration, 20.0, 0.02, model, plant, fly_options=fly_options)
        if args.compensated_too:
            report["fly_20ms_2pct_compensated"] = fly_case(tmp, args.duration, 20.0, 0.02, model, plant, compensate=True,
                                                           fly_options=fly_options)
        report["wall_s"] = time.monotonic() - t0
    base = report["sim_rates"]["position_rmse_m"]
    for key in ("fly_clean", "fly_20ms_2pct", "fly_20ms_2pct_compensated"):
        if key not in report:
            continue
        if "position_rmse_m" in report[key]:
            report[key]["rmse_ratio_to_sim"] = report[key]["position_rmse_m"] / base
    with open("/proc/loadavg") as fh:
        report["load_average_after"] = fh.read().split()[:3]
    text = json.dumps(report, indent=2, default=float)
    print(text)
    if args.json:
        args.json.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
