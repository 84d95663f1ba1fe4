#!/usr/bin/env bash
# Scoring a real PX4 (.ulg) or ArduPilot (.tlog / .bin) log.
#
#   LOG=my_flight.ulg [PLAN=plan.mcap] [ALIGN=time|nearest-path-point] ./run.sh
#       scores your log against PLAN (default: the log's own recorded setpoints);
#   ./run.sh
#       without LOG: makes a PX4 ULog from a simulated flight and scores it as a real log, then,
#       when the shared third-party logs are present ($(git rev-parse --show-toplevel)/../shared/data/logs,
#       or SHARED_LOGS=DIR), scores the ArduPlane QuadPlane SITL telemetry log against a route.
#
# Outputs go to ${OUT:-./out}; QUICK=1 makes the simulated log 20 s instead of 60 s.
set -euo pipefail

source "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/../common.sh"
if [[ "$QUICK" == "1" ]]; then DURATION=20; else DURATION=60; fi

# --- your own log ----------------------------------------------------------------------------
if [[ -n "${LOG:-}" ]]; then
    name="$(basename "$LOG")"; name="${name%.*}"
    if [[ -n "${PLAN:-}" ]]; then
        fwctl score "$LOG" --plan "$PLAN" --align "${ALIGN:-nearest-path-point}" \
            --plot "$OUT/$name" | tee "$OUT/$name.txt"
    else
        # Against the setpoints the log recorded (position/attitude setpoints). A log with none
        # is refused with exit code 2: give a PLAN then.
        fwctl score "$LOG" --plot "$OUT/$name" | tee "$OUT/$name.txt"
    fi
    exit 0
fi

# --- 1. a PX4 ULog made by the simulator, scored as a real log -------------------------------
fwctl plan --aircraft aerosonde --shape circle --radius 150 --airspeed 22 -o "$OUT/plan.mcap"
fwctl sim --plan "$OUT/plan.mcap" --wind 0,6,0 --turbulence light --duration "$DURATION" \
    --ulog "$OUT/sim_px4.ulg" -o "$OUT/sim_px4.mcap"
# Time alignment: plan t = 0 at the start of fixed-wing flight. The sim flew wind-aware
# sampling, whose time law differs from the plan's, so read cross_track_* (time-law free).
fwctl score "$OUT/sim_px4.ulg" --plan "$OUT/plan.mcap" --align time \
    --plot "$OUT/sim_px4_plots" | tee "$OUT/sim_px4_score.txt"
# The same log with nearest-path-point alignment: position error = cross-track error.
fwctl score "$OUT/sim_px4.ulg" --plan "$OUT/plan.mcap" --align nearest-path-point \
    --format markdown > "$OUT/sim_px4_score_nearest.md"

# --- 2. the shared third-party ArduPlane log, when present -----------------------------------
ROOT="$(git -C "$HERE" rev-parse --show-toplevel 2>/dev/null || true)"
SHARED_LOGS="${SHARED_LOGS:-${ROOT:+$ROOT/../shared/data/logs}}"
TLOG="${SHARED_LOGS:-/nonexistent}/fw_quadplane_sitl_ap310.tlog"
if [[ ! -f "$TLOG" ]]; then
    echo "shared logs not found (${SHARED_LOGS:-unset}); skipped the ArduPlane log" >&2
    exit 0
fi
# a) Without a plan: this telemetry log carries ArduPlane's airspeed target (NAV_CONTROLLER_OUTPUT)
#    but no position or attitude setpoints, so it is scored on airspeed and alpha only.
fwctl score "$TLOG" 2> /dev/null | tee "$OUT/ap310_no_plan.txt"
# b) Against a route (route.csv: NED from home, m) planned at 20 m/s: the log's transit from
#    its lower loiter to its upper one, scored by the nearest path point.
fwctl plan --aircraft aerosonde --waypoints "$HERE/route.csv" --open --airspeed 20 \
    -o "$OUT/ap310_route_plan.mcap"
fwctl score "$TLOG" --plan "$OUT/ap310_route_plan.mcap" --align nearest-path-point \
    --plot "$OUT/ap310_plots" 2> "$OUT/ap310_warnings.txt" | tee "$OUT/ap310_score.txt"
