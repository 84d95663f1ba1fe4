"""``fwctl fly`` against ``fwctl sitl`` over UDP loopback, in wall-clock time (two processes).

Short flights: a wrong signing key getting no setpoint accepted, then the offboard switch with
signed setpoints accepted and Ctrl-C handing back (one vehicle); a 1 s link outage that the
vehicle's failsafe answers while fly stops with one line. The 60 s comparison with ``fwctl sim``
(with and without latency and loss) is benchmarks/bench_fly.py.
"""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from fwctl.io import topics
from fwctl.io.flight_artifact import load_flight
from fwctl.io.mcap import read_artifact
from fwctl.score.metrics import compute_metrics

KEY = "a test passphrase for the link"


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Proc:
    """A background fwctl process whose stderr is collected to a file."""

    def __init__(self, args: list[str], env: dict, tmp: Path, name: str):
        self.err_path = tmp / f"{name}.err"
        self.out_path = tmp / f"{name}.out"
        # Ctrl-C reaches the child even when the tests run as a background job (which ignores SIGINT)
        self.p = subprocess.Popen(["fwctl", *args], env=env, stdout=open(self.out_path, "w"),
                                  stderr=open(self.err_path, "w"),
                                  preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))

    def err(self) -> str:
        return self.err_path.read_text()

    def out(self) -> str:
        return self.out_path.read_text()

    def wait_for(self, text: str, timeout_s: float) -> float:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if text in self.err():
                return time.monotonic()
            if self.p.poll() is not None:
                break
            time.sleep(0.05)
        raise AssertionError(f"{text!r} not seen; stderr:\n{self.err()[-2000:]}")

    def stop(self, timeout_s: float = 15.0) -> int:
        if self.p.poll() is None:
            self.p.send_signal(signal.SIGINT)
        return self.p.wait(timeout=timeout_s)


@pytest.fixture
def sitl(fwctl_env, tmp_path):
    procs = []

    def start(*extra: str, ready: bool = False) -> tuple[Proc, int]:
        """Start a vehicle (``ready``: and wait until it flies); fly, started at once, waits for
        its heartbeat (both processes start up in parallel)."""
        port = free_udp_port()
        proc = Proc(["sitl", "--listen", f"udpin:127.0.0.1:{port}", "--wind", "0,8,0", "--format", "json", *extra],
                    fwctl_env, tmp_path, f"sitl{len(procs)}")
        procs.append(proc)
        if ready:
            proc.wait_for("a test vehicle, not an autopilot", 60)
        return proc, port

    yield start
    for proc in procs:
        if proc.p.poll() is None:
            proc.p.kill()


def sitl_summary(proc: Proc) -> dict:
    assert proc.stop() == 0, proc.err()
    return json.loads(proc.out())


def test_wrong_key_refused_then_signed_offboard_and_ctrl_c_hands_back(sitl, fwctl_env, tmp_path):
    """One signed vehicle: a fly with the wrong key gets no setpoint through, then one with the
    right key takes over, flies and hands back on Ctrl-C."""
    vehicle, port = sitl("--signing-key", KEY, ready=True)
    wrong = subprocess.run(["fwctl", "fly", "--connect", f"udpout:127.0.0.1:{port}", "--takeover", "--signing-key",
                            "not the vehicle's key", "--connect-timeout", "3", "-o", str(tmp_path / "wrong.mcap")],
                           env=fwctl_env, capture_output=True, text=True, timeout=90)
    assert wrong.returncode == 2
    assert wrong.stderr.strip().splitlines()[-1].startswith("fwctl: error: no vehicle heartbeat")
    assert "signature" in wrong.stderr
    assert "setpoints arriving" not in vehicle.err() and "mode " not in vehicle.err()
    assert not (tmp_path / "wrong.mcap").exists()

    out = tmp_path / "flight.mcap"
    fly = Proc(["fly", "--connect", f"udpout:127.0.0.1:{port}", "--takeover", "--signing-key", KEY, "--connect-timeout",
                "60", "--latency-compensation", "-o", str(out)], fwctl_env, tmp_path, "fly")
    vehicle.wait_for("mode OFFBOARD", 60)
    time.sleep(1.5)
    fly.p.send_signal(signal.SIGINT)
    assert fly.p.wait(timeout=20) == 130, fly.err()
    summary = sitl_summary(vehicle)
    modes = [(m["mode"], m["cause"]) for m in summary["modes"]]
    assert modes == [("OFFBOARD", "requested by 255/191"), ("AUTO.LOITER", "requested by 255/191")]
    assert summary["setpoints_accepted"] >= 10 and summary["failsafes"] == 0
    assert summary["rejected_messages"] > 0  # the wrong key's messages, all of them refused
    assert summary["setpoints_received"] >= summary["setpoints_accepted"]

    art = read_artifact(out)
    assert art.kind == "fly" and not art.truncated
    for topic in (topics.STATE, topics.REFERENCE, topics.COMMAND, topics.SOLVER, topics.REALTIME,
                  topics.AIRCRAFT_POSE, topics.HORIZON):
        assert art.count(topic) > 0, topic
    summ = {k: json.loads(v) for k, v in art.metadata["fwctl.sim_summary"].items()}
    assert summ["ended_by"] == "interrupted"
    assert summ["handback"]["requested"] and summ["handback"]["requested_s"] < 0.01  # within one period
    assert summ["handback"]["mode"] == "AUTO.LOITER"
    assert "***" in art.metadata["fwctl.run"]["command_line"] and KEY not in art.metadata["fwctl.run"]["command_line"]
    rt = art.table(topics.REALTIME)
    assert np.nanmax(rt["offboard"]) == 1.0 and np.all(np.asarray(rt["streaming"]) == 1.0)
    # the vehicle answers TIMESYNC: a loopback round trip (its reply waits for the vehicle loop), and the
    # state is predicted over its age + that round trip + the solve time
    rtt = np.asarray(rt["round_trip_s"])
    assert np.all(np.isfinite(rtt[5:])) and 0.0 < np.nanmedian(rtt) < 0.05
    ahead = np.asarray(rt["prediction_s"])[1:]
    assert np.all(ahead >= np.asarray(rt["state_age_s"])[1:]) and np.all(ahead <= 0.2)
    flight = load_flight(out)  # what fwctl score reads
    metrics = compute_metrics(flight, skip_s=0.5)
    assert np.isfinite(metrics["position_rmse_m"].value) and metrics["position_rmse_m"].value < 10.0


def test_link_loss_failsafe_engages_and_fly_stops_in_one_line(sitl, fwctl_env, tmp_path):
    vehicle, port = sitl("--offboard-loss", "0.5", "--blackout", "1.0,1.0")
    out = tmp_path / "flight.mcap"
    proc = subprocess.run(["fwctl", "fly", "--connect", f"udpout:127.0.0.1:{port}", "--takeover", "--connect-timeout", "60",
                           "-o", str(out)],
                          env=fwctl_env, capture_output=True, text=True, timeout=90)
    assert proc.returncode == 4, proc.stderr
    stops = [line for line in proc.stderr.splitlines() if line.startswith("fwctl: fly: stopped:")]
    assert len(stops) == 1 and "no vehicle state" in stops[0] and "AUTO.LOITER" in stops[0], proc.stderr
    assert "Traceback" not in proc.stderr
    summary = sitl_summary(vehicle)
    assert summary["failsafes"] == 1
    assert [m["mode"] for m in summary["modes"]] == ["OFFBOARD", "AUTO.LOITER"]
    assert summary["modes"][1]["cause"].startswith("failsafe: offboard lost")
    art = read_artifact(out)
    assert art.kind == "fly" and not art.truncated and art.count(topics.STATE) > 10
    assert np.isfinite(compute_metrics(load_flight(out), skip_s=0.5)["position_rmse_m"].value)


def test_a_flight_stopped_at_once_says_why_not_that_it_cannot_be_scored(sitl, fwctl_env, tmp_path):
    """A plan 300 m above the vehicle: the corridor check stops fly in its first period; the one
    line says so (it said the flight was too short to score before), the vehicle is never taken."""
    high = tmp_path / "high.mcap"
    subprocess.run(["fwctl", "plan", "--shape", "circle", "--altitude", "400", "-o", str(high)], env=fwctl_env,
                   check=True, capture_output=True, timeout=120)
    vehicle, port = sitl(ready=True)
    out = tmp_path / "f.mcap"
    proc = subprocess.run(["fwctl", "fly", "--connect", f"udpout:127.0.0.1:{port}", "--plan", str(high), "--takeover",
                           "--connect-timeout", "60", "-o", str(out)], env=fwctl_env, capture_output=True, text=True,
                          timeout=180)
    assert proc.returncode == 4, proc.stderr
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("fwctl:") and "stopped" in ln or "error" in ln]
    assert len(errors) == 1 and "from the plan (> --max-deviation 50 m)" in errors[0], proc.stderr
    assert "scoring window" not in proc.stderr and "Traceback" not in proc.stderr
    assert "OFFBOARD" not in [m["mode"] for m in sitl_summary(vehicle)["modes"]]


@pytest.mark.slow
def test_fly_takes_over_a_jsbsim_vehicle_and_tracks_its_built_in_mission(sitl, fwctl_env, tmp_path):
    """The vehicle is JSBSim's Cessna 172 (``--plant jsbsim:c172p``), the NMPC's model the
    converted ``c172p`` TOML: fly takes it over from its Hold and tracks the built-in mission (a
    487 m circle at 52.5 m/s) in 8 m/s wind. Measured 2.9 m position RMSE over 60 s (``fwctl sim
    --actuation rates`` on the same JSBSim plant: 2.4 m); the built-in mission used to be a 150 m
    circle this aircraft cannot turn (62° of bank), and fly found it 77 m off at takeover and handed
    it back at once. The RMSE bound is loose on purpose: this is a real-time flight, and while the
    suite's other worker runs, the vehicle, fly's busy loop and that worker share two cores (one
    such run gave 6.0 m); the tracking figure on a quiet machine is benchmarks/bench_fly.py's.
    Before fly's solve budget a CI run under load lost the aircraft here (52 m off 5.6 s after
    takeover, 34 SQP iterations and 66 ms per solve when reproduced beside three busy processes);
    with it that reproduction flew 8.4 m RMSE."""
    pytest.importorskip("jsbsim")
    vehicle, port = sitl("--aircraft", "c172p", "--plant", "jsbsim:c172p", ready=True)
    out = tmp_path / "jsbsim.mcap"
    proc = subprocess.run(["fwctl", "fly", "--connect", f"udpout:127.0.0.1:{port}", "--aircraft", "c172p", "--takeover",
                           "--duration", "25", "--connect-timeout", "60", "--format", "json", "-o", str(out)],
                          env=fwctl_env, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert result["ended_by"] == "duration", result
    summary = sitl_summary(vehicle)
    assert [m["mode"] for m in summary["modes"]] == ["OFFBOARD", "AUTO.LOITER"] and summary["failsafes"] == 0
    metrics = compute_metrics(load_flight(out), skip_s=10.0)
    assert metrics["position_rmse_m"].value < 15.0, metrics["position_rmse_m"]  # the corridor is 50 m
    assert metrics["alpha_max_deg"].value < 10.0
