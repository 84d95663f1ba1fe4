#!/usr/bin/env bash
# fwctl fly against the fwctl sitl test vehicle over UDP loopback, in wall-clock time: the NMPC
# takes the vehicle over in OFFBOARD on the default circle in 8 m/s wind, flies, hands it back,
# and the flight is scored like a simulated one. QUICK=1 flies 8 s instead of 30 s.
# PLANT=jsbsim:c172p AIRCRAFT=c172p: the vehicle is JSBSim's Cessna 172 (the NMPC's model and the
# vehicle's rate loop the converted c172p file) on that aircraft's built-in mission.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/../common.sh"
OUT="${OUT:-./out}"
if [[ "$QUICK" == "1" ]]; then DURATION=8; else DURATION=30; fi
PLANT="${PLANT:-builtin}"
MODEL=(); if [[ -n "${AIRCRAFT:-}" ]]; then MODEL=(--aircraft "$AIRCRAFT"); fi
PORT="${PORT:-$("$PYTHON" -c 'import socket; s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')}"

# 1. The test vehicle: fwctl's plant (or JSBSim's), airborne at the plan's start in Hold (not an autopilot).
fwctl sitl --listen "udpin:127.0.0.1:$PORT" --wind 0,8,0 --plant "$PLANT" "${MODEL[@]}" --format json > "$OUT/sitl.json" 2> "$OUT/sitl.log" &
SITL=$!
trap 'kill -TERM $SITL 2>/dev/null || true' EXIT

# 2. Take it over, fly the plan for DURATION s, hand it back (exit 0), record flight.mcap.
fwctl fly --connect "udpout:127.0.0.1:$PORT" "${MODEL[@]}" --takeover --duration "$DURATION" --connect-timeout 60 \
    -o "$OUT/flight.mcap" | tee "$OUT/fly.txt"

# 3. Stop the vehicle (SIGTERM ends it like Ctrl-C; a background job ignores SIGINT), show what it
#    saw, and score the flight like a sim flight.
kill -TERM $SITL; wait $SITL || true
trap - EXIT
cat "$OUT/sitl.json"; echo
fwctl score "$OUT/flight.mcap" | tee "$OUT/score.txt"
