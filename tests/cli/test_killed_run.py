"""A run killed without a chance to close its file (SIGKILL) leaves a ``.partial`` that every
reader recovers up to at most a second of flight before the kill (the recorder flushes its
chunks every second of flight time)."""

from __future__ import annotations

import json
import os
import re
import select
import signal
import subprocess
import time

from fwctl.io.flight_artifact import FLUSH_EVERY_S
from fwctl.sim.closed_loop import Scenario

DURATION_S = 20.0
KILL_AT_PERCENT = 40


def _fly_until(percent: int, out_file, fwctl_env) -> int:
    """Start ``fwctl sim`` with its stderr on a terminal (so it draws its progress bar), read the
    bar until it shows ``percent``, then SIGKILL the process; returns the last percentage seen."""
    import pty

    master, slave = pty.openpty()
    proc = subprocess.Popen(["fwctl", "sim", "--duration", str(DURATION_S), "-o", str(out_file)],
                            env=fwctl_env, stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    seen, text = -1, ""
    deadline = time.monotonic() + 120.0
    try:
        while seen < percent and time.monotonic() < deadline and proc.poll() is None:
            ready, _, _ = select.select([master], [], [], 0.5)
            if not ready:
                continue
            try:
                text += os.read(master, 65536).decode(errors="replace")
            except OSError:
                break
            found = re.findall(r"(\d+)%", text)
            if found:
                seen = int(found[-1])
        assert proc.poll() is None, f"fwctl sim ended before the kill: {text[-500:]}"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        os.close(master)
    assert proc.returncode == -signal.SIGKILL
    return seen


def test_sigkill_mid_flight_leaves_a_partial_that_score_reads_to_a_second_before_the_kill(
        tmp_path, fwctl_env):
    out_file = tmp_path / "killed.mcap"
    partial = tmp_path / "killed.mcap.partial"
    seen = _fly_until(KILL_AT_PERCENT, out_file, fwctl_env)
    assert seen >= KILL_AT_PERCENT
    assert not out_file.exists() and partial.exists()

    period = Scenario(duration_s=DURATION_S).control_period_s
    # the bar showed `seen` % after a step: the process had recorded at least up to this time
    flown_at_kill_s = seen / 100 * DURATION_S - period

    score = subprocess.run(["fwctl", "score", str(partial), "--format", "json"], env=fwctl_env,
                           capture_output=True, text=True, timeout=120)
    assert score.returncode == 0, score.stderr
    warned = score.stderr.splitlines()
    assert len(warned) == 1, score.stderr
    assert warned[0].startswith(f"fwctl: warning: {partial}: truncated or damaged MCAP file "
                                "(file ends before its MCAP footer); recovered the "), warned[0]
    recovered_s = json.loads(score.stdout)["flights"][0]["metrics"]["duration_s"]["value"]
    written = float(re.search(r"written up to t = ([0-9.]+) s", warned[0]).group(1))
    assert abs(written - recovered_s) <= period + 1e-6
    # the flight up to at most one flush interval (and the step that triggers it) before the kill
    assert flown_at_kill_s - FLUSH_EVERY_S - period <= recovered_s <= DURATION_S, \
        (seen, flown_at_kill_s, recovered_s)
